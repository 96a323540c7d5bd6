"""Acceptance of issue 5: `wristctl run --port pil --trajectory ulnar-30` on the real AVR image
agrees with `--port sim` within 10 %. Open until the core's AVR cost fits the 1 ms tick."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(
    shutil.which("avr-g++") is None or not Path("/usr/lib/x86_64-linux-gnu/libsimavr.a").exists(),
    reason="needs gcc-avr and libsimavr-dev")

SLOW_CORE = ("open: the running tick does not fit the AVR's 1 ms (16,000 cycles): over ulnar-30 the board tick is "
             "11,900 cycles median, 27,600 max (Controller::tick 9,000 median: the SMC law 2 x ~1,340, the actuation "
             "~3,000, both estimators and the tick's own work ~3,300; the step planners ~1,200 per moving motor; the "
             "command layer ~660), with a "
             "telemetry frame (~2,200) and a camera frame (~1,500) per ms on top: the firmware latches tick_overrun "
             "and refuses to run late (wristctl bench avr --json; README, 'The firmware on the Mega')")


@pytest.mark.xfail(reason=SLOW_CORE, strict=False)
def test_ulnar30_pil_agrees_with_sim():
    import json

    from click.testing import CliRunner

    from wristctl.cmd_device import run

    res = {}
    for port in ("sim", "pil"):
        r = CliRunner().invoke(run, ["--port", port, "--trajectory", "ulnar-30", "--json", "--no-save"])
        assert r.exit_code == 0, r.output
        res[port] = json.loads(r.output.strip().splitlines()[-1])
    for k in ("rmse_rad", "settling_time_s", "steady_state_error_rad", "peak_force_n"):
        assert abs(res["pil"][k] - res["sim"][k]) <= 0.10 * abs(res["sim"][k]), (k, res)


# Real time against the simavr twin paced by the wall clock: one more try, never more.
pytestmark = [*(pytestmark if isinstance(pytestmark, list) else [pytestmark]), pytest.mark.flaky(reruns=1, reruns_delay=1)]
