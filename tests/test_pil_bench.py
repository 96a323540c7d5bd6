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
    for key in ("controller_tick", "smc_law", "smc_paper", "pid_law", "device_tick", "act_steps", "tendon_dl",
                "reference_at", "telemetry", "on_feedback", "rx_bytes", "plan_moving"):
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
