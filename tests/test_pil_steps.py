"""Step timing of the real image in the PIL twin, in exact cycles (never wall time)."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from avr_check import ROOT, image_flags  # tests/avr_check.py
from wristctl import pil

pytestmark = pytest.mark.skipif(
    shutil.which("avr-g++") is None or not Path("/usr/lib/x86_64-linux-gnu/libsimavr.a").exists(),
    reason="needs gcc-avr and libsimavr-dev")


@pytest.fixture(scope="module")
def sweep() -> dict:
    elf = pil.build_avr()
    pil.build_pil()
    return pil.run_pil(1500, elf=elf, pattern=1)


@pytest.fixture(scope="module")
def pingpong() -> dict:
    return pil.run_pil(900, elf=pil.build_avr(), pattern=2, level=1)  # 4 x 10,000 steps/s


def test_sweep_moves_all_motors_and_counts_every_planned_edge(sweep):
    assert all(n > 1000 for n in sweep["steps"])
    assert sweep["step_edges_unplanned"] == 0
    assert sweep["step_edges_measured"] == sweep["steps_total"]


def test_dm542_timing_never_violated(sweep, pingpong):
    for s in (sweep, pingpong):
        assert s["dm542_violations"] == 0, s["dm542"]
        assert s["step_high_min_cycles"] >= 40       # 2.5 us at 16 MHz
        assert s["step_low_min_cycles"] >= 40
        assert s["dir_setup_min_cycles"] >= 80       # 5 us
        assert s["dm542"]["steps_while_disabled"] == 0


def test_edges_land_on_the_planned_cycle(pingpong):
    """Hardware output compare: an edge that is not late is exactly on its planned cycle."""
    s = pingpong
    assert s["step_edges_measured"] > 10000
    # simavr dispatches the compare event after the instruction that crosses it: <= 4 cycles.
    assert s["step_edges_late"] == 0 and s["step_error_cycles_max"] <= 4


def test_budgets(pingpong):
    """Issue 5: step ISR <= 150 cycles, step error <= 16 cycles, 40,000 steps/s aggregate."""
    s = pingpong
    assert s["step_rate_mean"] > 20000
    assert s["step_isr_cycles_max"] <= 150, s
    assert s["step_error_cycles_max"] <= 16, s
    assert s["step_edges_late"] == 0, s


def test_one_interrupt_per_step_and_no_lost_steps(sweep, pingpong):
    """Both edges of a pulse come from the compare unit: one step interrupt per step; every
    motor of the ping-pong emits every step (an edge planned at count 0 is not lost)."""
    for s in (sweep, pingpong):
        # a rising edge in the run's last few cycles may still wait for its interrupt (one per motor)
        assert 0 <= s["steps_total"] - s["step_isrs"] <= len(s["steps"]), s
    assert len(set(pingpong["steps"])) == 1, pingpong["steps"]


def test_edge_cases_of_the_step_interrupt(tmp_path):
    """tests/native/step_wrap_check.cpp: the image's step interrupt with segments queued by hand:
    (1) an idle motor armed while the count passes its comparator's last value (an idle compare
    unit still matches its last falling edge once a wrap: before the fix, a match between
    connecting the toggle mode and loading the new edge raised STEP early or left it high, and
    the interrupt waited some 20,000 cycles for its fall with interrupts off); (2) falling
    edges at every count 0..7 just after the timers' wrap; (3) a late interrupt's fall (now +
    kFallLead) swept across the wrap. Every pulse on its plan, none lost or added."""
    elf = tmp_path / "step_wrap_check.elf"
    subprocess.run(["avr-g++", "-mmcu=atmega2560", "-DF_CPU=16000000UL", *image_flags(),
                    "-I", str(ROOT / "firmware" / "avr"), str(ROOT / "tests" / "native" / "step_wrap_check.cpp"),
                    str(ROOT / "firmware" / "avr" / "steps.cpp"), "-o", str(elf)], check=True)
    pil.build_pil()
    log = tmp_path / "events.csv"
    s = pil.run_pil(4000, elf=elf, log=log)
    # (1) swept the race: the new edge loaded from well before to well after the old count
    # (0x5038, the last fall), timer counts from the first rise (its compare shows at P + 1)
    first_plan, offset, loaded = {}, None, []
    for ln in log.read_text().splitlines()[1:]:
        cyc, ev, m, val = ln.split(",")
        cyc, m, val = int(cyc), int(m), int(val)
        if ev == "mark" and 0x10 <= m < 0x14:  # a rising edge planned for motor m - 0x10
            first_plan.setdefault(m - 0x10, val)
            if offset is not None and val == 0x5038 + 20000:
                loaded.append((cyc - offset) % 65536 - 0x5038)
        elif ev == "rise" and offset is None:
            offset = cyc - (first_plan[m] + 1 + val)
    assert len(loaded) == 240 and min(loaded) < -60 and max(loaded) > 60, loaded
    assert s["control_ticks"] == 240 + 16 + 160, s      # every trial completed
    assert s["steps"] == [184] * 4, s
    assert s["step_edges_unplanned"] == 0 and s["step_edges_late"] == 0, s
    assert s["step_error_cycles_max"] <= 4, s
    assert s["step_isr_cycles_max"] <= 150, s
    assert s["dm542_violations"] == 0, s
