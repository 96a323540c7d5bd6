"""Step timing of the real image in the PIL twin, in exact cycles (never wall time)."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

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
