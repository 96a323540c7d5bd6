"""The controller figures of `wristctl bench avr`: the real image's controller running in the
PIL twin, timed by program counter (cycle counts, never wall-clock)."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from wristctl import pil

pytestmark = [
    pytest.mark.skipif(shutil.which("avr-g++") is None or not Path("/usr/lib/x86_64-linux-gnu/libsimavr.a").exists(),
                       reason="needs gcc-avr and libsimavr-dev"),
    # real time against the simavr twin paced by the wall clock: one more try, never more
    pytest.mark.flaky(reruns=1, reruns_delay=1),
]


def test_every_measured_function_has_a_symbol_in_the_image():
    """A renamed or inlined function would silently drop out of the bench's breakdown."""
    found = pil.function_addresses(pil.build_avr())
    for key in ("controller_tick", "smc_law", "smc_law2", "est_tick", "smc_paper", "pid_law", "device_tick",
                "act_steps", "tendon_dl", "reference_at", "telemetry", "on_feedback", "rx_bytes", "plan_moving"):
        assert key in found, (key, sorted(found))


@pytest.mark.parametrize("controller,law", [("smc", "smc_law"), ("smc-paper", "smc_paper")])
def test_the_started_controller_is_the_one_timed(controller, law):
    s = pil.bench_controller(hold_s=0.3, controller=controller)["armed"]
    f = s["functions"]
    # both axes every tick: the law runs twice per controller tick once the trajectory started
    # (the armed ticks before it run the device's default law, the paper's)
    ticks = f["controller_tick"]["calls"]
    assert ticks > 100 and f[law]["calls"] > ticks, f
    assert 0 < f[law]["min"] <= f[law]["max"] < f["controller_tick"]["min"]
    assert s["control_tick_cycles_max"] >= f["controller_tick"]["max"]


def _summary(**figures):
    """A harness summary: 0 for every figure but `figures` (what bench_avr reads of it)."""
    from collections import defaultdict

    return defaultdict(int, {"functions": {}, **figures})


@pytest.mark.parametrize("controller", [True, False])
def test_bench_avr_takes_the_serial_interrupts_from_a_phase_with_traffic_or_says_none(monkeypatch, controller):
    """The step phases have no serial traffic (the harness gives 0 cycles for an interrupt never
    taken): the figures come from the controller run, which streams, or are None, never 0."""
    quiet = _summary(uart_rx_isr_cycles_max=0, uart_rx_isr_cycles_total=0,
                     uart_udre_isr_cycles_max=0, uart_udre_isr_cycles_total=0)
    streaming = _summary(uart_rx_isr_cycles_max=39, uart_rx_isr_cycles_total=132_132,
                         uart_udre_isr_cycles_max=41, uart_udre_isr_cycles_total=279_793)
    monkeypatch.setattr(pil, "build_avr", lambda: "fake.elf")
    monkeypatch.setattr(pil, "build_pil", lambda: None)
    monkeypatch.setattr(pil, "avr_size", lambda elf: {"flash_bytes": 1})
    monkeypatch.setattr(pil, "run_pil", lambda ms, **kw: quiet)
    monkeypatch.setattr(pil, "_running_step_rate", lambda elf, camera: (0, []))
    monkeypatch.setattr(pil, "bench_controller_run", lambda elf: {"running": streaming})
    monkeypatch.setattr(pil, "bench_controller", lambda elf, **kw: {"armed": streaming})
    out = pil.bench_avr(controller=controller)
    if controller:
        assert (out["uart_rx_isr_cycles_max"], out["uart_udre_isr_cycles_max"]) == (39, 41)
        assert "controller run" in out["uart_isr_phase"]
    else:
        assert out["uart_rx_isr_cycles_max"] is None and out["uart_udre_isr_cycles_max"] is None
        assert "not measured" in out["uart_isr_phase"]


def test_the_controller_run_has_serial_traffic_and_the_step_sweep_none():
    """What the above relies on, in the real image: the step sweep takes no serial interrupt, the
    controller (telemetry out, camera feedback in) takes both."""
    sweep = pil.run_pil(100, pattern=1)
    assert sweep["uart_rx_isr_cycles_total"] == 0 and sweep["uart_udre_isr_cycles_total"] == 0
    s = pil.bench_controller(hold_s=0.2)["armed"]
    for name in ("uart_rx_isr", "uart_udre_isr"):
        assert s[f"{name}_cycles_total"] > 0 and 0 < s[f"{name}_cycles_max"] < 200, name
