"""`wristctl run` over the protocol on the virtual device: agrees with the lockstep firmware
engine; killing the host mid-run puts the device in its safe state within the host watchdog."""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from wristctl.link.client import Client

pytest.importorskip("serial")
vdev = pytest.importorskip("wristctl.vdev")
from wristctl.cmd_device import run  # noqa: E402
from wristctl.cmd_sim import sim  # noqa: E402

# Real time against a twin paced by the wall clock: a stall of this 2-core machine can trip the
# device's own watchdogs (the firmware doing its job); such a test gets one more try, never more.
pytestmark = pytest.mark.flaky(reruns=1, reruns_delay=1)


def test_run_matches_lockstep_sim(tmp_path):
    # real time: at --speed 2 a 100 ms stall of this (loaded, 2-core) machine already trips the
    # device's 200 ms camera watchdog, which is the firmware doing its job, not the link failing
    r = CliRunner().invoke(run, ["--port", "sim", "--trajectory", "ulnar-30", "--json", "--speed", "1",
                                 "--out", str(tmp_path)], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    dev = json.loads(r.output.strip().splitlines()[-1])
    # the virtual device is the Mega's twin: its motors move on the Mega's step timing
    s = CliRunner().invoke(sim, ["--engine", "firmware", "--timing", "mega", "--trajectory", "ulnar-30", "--json", "--no-save"])
    ref = json.loads(s.output.strip().splitlines()[-1])
    assert dev["controller"] == ref["controller"] and dev["theta_source"].startswith("plant")
    assert set(ref) <= set(dev), set(ref) - set(dev)  # (run --json: sim --json's keys and its own)
    assert dev["timing"] == "device" and dev["duration_override_s"] is None
    for key in ("rmse_rad", "settling_time_s", "peak_force_n"):
        assert dev[key] == pytest.approx(ref[key], rel=0.10), key
    # the small ones (about 0.01 deg, wall-clock link latency moves them run to run): within 0.05 deg
    for key in ("steady_state_error_rad", "overshoot_rad"):
        assert abs(dev[key] - ref[key]) <= math.radians(0.05), key
    assert dev["link"]["mcu_frames_lost"] <= 0.005 * dev["samples"]  # telemetry may drop; each is counted
    folder = dev["run_folder"]
    assert folder and os.path.exists(os.path.join(folder, "timeseries.csv"))
    assert json.load(open(os.path.join(folder, "metrics.json")))


def _pose_time(sock: socket.socket) -> tuple[int, float]:
    last = None
    sock.settimeout(1.0)
    while True:
        try:
            pkt = sock.recv(65536)
        except (socket.timeout, BlockingIOError):
            break
        recs = vdev.unpack_poses(pkt)
        if recs:
            last = recs[-1]
        sock.settimeout(0.0)
    return last[0], last[1]


def test_killing_the_host_mid_run_reaches_the_safe_state():
    v = vdev.spawn(speed=1.0, observer="ideal")
    try:
        host = subprocess.Popen([sys.executable, "-c", "from wristctl.cmd_device import run; run()", "--port", v.port,
                                 "--pose-socket", v.pose_socket, "--no-save", "--json", "--yes"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        watch = vdev.pose_client(v.pose_socket)
        t_end = time.monotonic() + 30
        while time.monotonic() < t_end:  # until the wrist moves
            t_us, theta = _pose_time(watch)
            if theta > math.radians(8):
                break
        else:
            pytest.fail("the run did not start")
        host.send_signal(signal.SIGKILL)
        host.wait()
        t_kill = _pose_time(watch)[0]
        while (_pose_time(watch)[0] - t_kill) & 0xFFFFFFFF < 1_200_000:  # 1.2 s of MCU time
            time.sleep(0.05)
        with Client.open(v.port) as c:
            assert c.hello_info["state"] == "fault"
            tel = c.telemetry(timeout=0.5)
            # the host ran the camera too: the feedback watchdog (200 ms) trips first, else the host one (500 ms)
            assert tel and tel[-1]["state"] == "fault" and tel[-1]["faults"] & 0b11
            assert tel[-1]["motor_steps"] == [0, 0, 0, 0]  # held, then relaxed to the pretensioned rest
            c.command("clear_fault", mask=0xFFFF)
    finally:
        v.stop()


def test_stopped_camera_trips_the_feedback_watchdog():
    with Client.open("sim", speed=1.0) as c:
        c.set_param("telemetry.divider", 10)
        c.command("arm")
        mcu = c.telemetry(timeout=1.0)[-1]["t_us"]
        c.command("targets", t0_us=(mcu + 50_000) & 0xFFFFFFFF, dt_us=50_000, points=[(0.0, 0.0)] * 13)
        c.command("start_trajectory", controller="smc")
        t_end = time.monotonic() + 5
        while time.monotonic() < t_end and not c.faults_seen:  # no camera at all
            c.ping()  # the host is alive
            time.sleep(0.02)
        f = c.faults_seen[0]
        assert f["fault"] == 0 and 0.19 < f["value"] < 0.25
        t_end = time.monotonic() + 2
        state = None
        while time.monotonic() < t_end and state != "fault":  # telemetry after the report (queued older ones say running)
            tel = c.telemetry(timeout=0.1)
            state = tel[-1]["state"] if tel else state
        assert state == "fault"


def test_a_sim_twin_is_built_from_the_runs_config(tmp_path):
    """`run --port sim --config X`: the virtual device has X's tables, parameters, hash and plant
    (a Mega flashed with X's tables), so the run is not refused and holds X's stiffness."""
    import csv

    from wristctl.config import load_config

    default = load_config()
    src = (Path(vdev.__file__).parent / "configs" / "prisma-wrist.toml").read_text()
    assert "stiffness_n_per_rad = 0.615" in src
    path = tmp_path / "stiffer.toml"
    path.write_text(src.replace("stiffness_n_per_rad = 0.615", "stiffness_n_per_rad = 0.9"))
    cfg = load_config(str(path))
    assert cfg.hash32 != default.hash32
    with vdev.spawn(config=str(path)) as v, Client.open(v.port, config=cfg) as c:  # (a mismatch would raise)
        assert c.hello_info["config_hash"] == cfg.hash32
    r = CliRunner().invoke(run, ["--port", "sim", "--config", str(path), "--json", "--out", str(tmp_path / "runs")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    out = json.loads(r.output.strip().splitlines()[-1])
    rows = list(csv.DictReader(open(Path(out["run_folder"]) / "timeseries.csv")))
    held = [float(x["u_u_n"]) / float(x["theta_u_rad"]) for x in rows if 4.0 <= float(x["t_s"]) <= 4.5]
    assert held and abs(float(np.median(held)) - 0.9) < 0.03, held[:5]  # (the default's 0.615 would not pass)
