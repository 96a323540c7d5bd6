"""Ctrl-C on `wristctl tune` and `wristctl compare`: SIGINT to the whole process group (as a terminal
sends it) stops the workers too, without their tracebacks, and says what was kept."""
import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import wristctl

pytest.importorskip("wristctl.sil")


def _start(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(Path(wristctl.__file__).parents[1])}
    return subprocess.Popen([sys.executable, "-m", "wristctl.cli", *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def _interrupt(proc, again_after_s=None):
    try:
        os.killpg(proc.pid, signal.SIGINT)
        if again_after_s is not None:  # (an impatient second Ctrl-C, while the workers are stopped)
            time.sleep(again_after_s)
            os.killpg(proc.pid, signal.SIGINT)
        return proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()


def _tune_under_way(out, cwd):
    proc = _start(["tune", "--particles", "30", "--iterations", "100000", "-t", "circle", "-t", "sine",
                   "--workers", "2", "--out", str(out)], cwd)
    deadline = time.monotonic() + 120
    while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)  # the first generation is on disk
    assert out.exists(), proc.stderr.read() if proc.poll() is not None else "no result file"
    time.sleep(0.5)
    return proc


def test_ctrl_c_on_tune_keeps_the_swarm_and_says_how_to_resume(tmp_path):
    out = tmp_path / "t.json"
    proc = _tune_under_way(out, tmp_path)
    _, err = _interrupt(proc)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    generation = json.loads(out.read_text())["state"]["iteration"]
    assert f"{out} holds the swarm after generation {generation} of 100000" in err
    assert f"wristctl tune --resume {out} --iterations 100000" in err


def test_a_second_ctrl_c_while_tune_stops_its_workers_changes_nothing(tmp_path):
    out = tmp_path / "t.json"
    proc = _tune_under_way(out, tmp_path)
    _, err = _interrupt(proc, again_after_s=0.03)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert f"{out} holds the swarm after generation" in err


def test_ctrl_c_on_compare_stops_at_once_and_writes_nothing(tmp_path):
    chart = tmp_path / "c.png"
    proc = _start(["compare", "--workers", "2", "--chart", str(chart)], tmp_path)
    assert "runs" in proc.stderr.readline()  # "compare: ... = 180 runs": the sweep has started
    time.sleep(1.0)
    out, err = _interrupt(proc)
    assert proc.returncode == 130, err
    assert "compare interrupted" in err and "of 180 runs done; nothing written" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert out == "" and not chart.exists()


def test_tune_killed_outright_leaves_no_worker_holding_its_pipes(tmp_path):
    out = tmp_path / "t.json"
    proc = _tune_under_way(out, tmp_path)
    try:
        proc.kill()  # SIGKILL to the parent alone: it cannot stop its workers itself
        _, err = proc.communicate(timeout=60)  # (returns once every writer of its pipes is gone)
        assert proc.returncode == -signal.SIGKILL, err
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the workers, should any have survived
        proc.communicate()
