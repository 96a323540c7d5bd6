"""Acceptance of issue 5: `wristctl run --port pil --trajectory ulnar-30` on the real AVR image
agrees with `--port sim` within 10 %. Open until the core's AVR cost fits the 1 ms tick."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(
    shutil.which("avr-g++") is None or not Path("/usr/lib/x86_64-linux-gnu/libsimavr.a").exists(),
    reason="needs gcc-avr and libsimavr-dev")

SLOW_CORE = ("open: at the run's defaults (telemetry every tick, the ideal camera's feedback about every tick) the "
             "running tick alone is ~17,000 cycles on the AVR (Controller::tick ~10,200: the SMC law 2 x ~2,000, "
             "act_steps ~2,700, camera corrections 2 x ~1,080; Device::tick's own part ~3,700 with reference_at "
             "~2,000 per tick and ~13,000 at a target segment's start (its 64-bit divisions); the four planners and "
             "step queues ~3,000), and the telemetry frame (~3,600) and ~14 % interrupt load come on top of the "
             "16,000-cycle period: tick_overrun latches while arming (issue 5 report)")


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
