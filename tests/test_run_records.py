"""`wristctl run` as a lab runs it: records that survive a kill, Ctrl-C and a vanished device
bring the wrist to its safe state, the loop closed through rendered markers and the real
detector, and no arming without confirmation.

The device is a twin started here (the virtual device, or the AVR binary in simavr when the
PIL twin can run a trajectory) and given to `wristctl run` by its pty path, as a real board
would be: so the run takes the hardware path (confirmation, pretension and home checks,
safe state), and the test can watch the device's true pose on its side channel and its
state after the host is gone."""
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
from wristctl.runs import read_timeseries

pytest.importorskip("serial")
vdev = pytest.importorskip("wristctl.vdev")
from wristctl.cmd_device import run  # noqa: E402
from wristctl.cmd_report import report  # noqa: E402

# Real time against a twin paced by the wall clock: a stall of this 2-core machine can trip the
# device's own watchdogs (the firmware doing its job); such a test gets one more try, never more.
pytestmark = pytest.mark.flaky(reruns=1, reruns_delay=1)

HOST = [sys.executable, "-c", "from wristctl.cli import main; main()"]


# ---- twins -------------------------------------------------------------------------------------
class Twin:
    def __init__(self, kind: str):
        self.kind = kind
        if kind == "sim":
            self.h = vdev.spawn(speed=1.0, observer="realistic")  # estimator gains for a 60 Hz camera
            self.port, self.pose_socket = self.h.port, self.h.pose_socket
            self.pid = self.h.process.pid
        else:
            from wristctl import pil

            self.h = pil.start_pil()
            self.port, self.pose_socket = self.h.port, self.h.pose_socket
            self.pid = self.h.proc.pid if hasattr(self.h, "proc") else None

    def stop(self):
        if self.kind == "sim":
            self.h.stop()
        else:
            self.h.kill() if hasattr(self.h, "kill") else self.h.close()


_PIL_REASON: list = []


def _pil_problem() -> str | None:
    """None when the PIL twin can run the controller for a while (else why not, once per session)."""
    if _PIL_REASON:
        return _PIL_REASON[0]
    why = None
    try:
        from wristctl import pil  # noqa: F401
        from wristctl.link.client import fault_names

        with Client.open("pil") as c:
            # the load of the tests below: the run's own telemetry rate on this device, the motors moving
            from wristctl.cmd_device import telemetry_divider_for

            c.set_param("telemetry.divider", telemetry_divider_for(c.hello_info))
            c.command("arm")
            tel = c.telemetry(timeout=1.0)
            if tel and tel[-1]["state"] == "armed":
                mcu = tel[-1]["t_us"]
                ramp = [(0.02 * i, 0.0) for i in range(13)]
                c.command("targets", t0_us=(mcu + 50_000) & 0xFFFFFFFF, dt_us=50_000, points=ramp)
                c.command("start_trajectory", controller="smc")
                t_end = time.monotonic() + 0.6
                while time.monotonic() < t_end:  # running, with camera feedback of the rest pose
                    tel = c.telemetry(timeout=0.02) or tel
                    c.stream("feedback", capture_us=tel[-1]["t_us"], ulnar_radial=0.0, flexion_extension=0.0, quality=1.0)
            if not tel or tel[-1]["state"] not in ("armed", "running"):
                why = ("the PIL twin (simavr) cannot run the controller: "
                       + (f"state {tel[-1]['state']}, faults {','.join(fault_names(tel[-1]['faults']))}" if tel else "no telemetry")
                       + " (issue 5: the AVR's running tick does not fit 1 ms yet; these switch on by themselves)")
            else:
                c.command("disarm")
    except Exception as exc:  # noqa: BLE001 - any reason is a reason to skip, stated
        why = f"the PIL twin cannot run these tests (issue 5: the AVR's tick does not fit 1 ms yet): {exc}"
    _PIL_REASON.append(why)
    return why


@pytest.fixture(params=["sim", "pil"])
def twin(request):
    if request.param == "pil":
        why = _pil_problem()
        if why:
            pytest.skip(why)
    t = Twin(request.param)
    yield t
    t.stop()


def _latest_pose(sock: socket.socket, wait_s: float = 0.0) -> tuple[int, float] | None:
    """The newest (MCU time us, theta_ulnar) on the side channel (drains it)."""
    last = None
    sock.settimeout(wait_s if wait_s > 0 else 0.0)
    while True:
        try:
            pkt = sock.recv(65536)
        except (socket.timeout, BlockingIOError):
            break
        recs = vdev.unpack_poses(pkt)
        if recs:
            last = recs[-1][:2]
        sock.settimeout(0.0)
    return last


def _start_host(twin: Twin, out: Path, *extra: str, stdin=subprocess.DEVNULL) -> subprocess.Popen:
    return subprocess.Popen([*HOST, "run", "--port", twin.port, "--pose-socket", twin.pose_socket, "--out", str(out),
                             "--name", "r", *extra], stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_moving(watch: socket.socket, host: subprocess.Popen, deg: float = 8.0, timeout_s: float = 30.0) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        p = _latest_pose(watch, 0.2)
        if p and p[1] > math.radians(deg):
            return
        if host.poll() is not None:
            pytest.fail(f"the run ended before moving: {host.stderr.read()}")
    pytest.fail("the run did not start moving")


def _state_after(port: str) -> tuple[str, int]:
    with Client.open(port, force=True) as c:
        state = c.hello_info["state"]
        tel = c.telemetry(timeout=0.1)
        return state, (tel[-1]["faults"] if tel else 0)


def _device_tx_dropped(port: str) -> int:
    """Frames the device could not queue (its TX ring full), counted by the device itself."""
    with Client.open(port, force=True) as c:
        return int(c.counters()["tx_dropped"])


# ---- SIGKILL: the record survives ---------------------------------------------------------------
def test_sigkill_keeps_every_sample_up_to_100ms_before_the_kill(twin, tmp_path):
    watch = vdev.pose_client(twin.pose_socket)
    cam = "sim" if twin.kind == "pil" else "ideal"  # the pil + rendered camera; the cheap camera on the vdev
    host = _start_host(twin, tmp_path, "--yes", "--camera", cam, "--no-progress")
    _wait_moving(watch, host)
    time.sleep(0.3)  # well into the run
    host.send_signal(signal.SIGKILL)
    host.wait()
    t_kill = _latest_pose(watch, 0.05)[0]  # MCU time at (just after) the kill
    folder = tmp_path / "r"
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == "running"  # nobody closed the run: it says it did not finish
    ts = read_timeseries(folder)
    t_us = ts["t_us"].astype(np.int64)
    # signed, wrap-aware: the pose read after the kill can be a packet older than the last recorded
    # sample (the side channel is read, not the device's clock); negative means nothing is missing
    gap_ms = ((((t_kill - int(t_us[-1])) + (1 << 31)) & 0xFFFFFFFF) - (1 << 31)) / 1000.0
    print(f"\n{twin.kind}: {len(t_us)} samples on disk, the last {gap_ms:.1f} ms before the kill")
    assert gap_ms <= 100.0
    # every sample up to the last one: one per telemetry period (the run's divider of the 1 ms tick);
    # none missing but those the device itself counted as not sent (on the Mega up to about seven
    # at the start of a run, when the targets' burst and its replies fill its TX ring: a burst, not
    # a steady loss)
    period = 1000 * meta["telemetry_divider"]
    d = np.diff(t_us)
    assert np.all(d % period == 0) and np.all(d > 0)
    missing = int(np.sum(d // period - 1))
    assert missing <= 16, missing
    assert ts["t_s"][-1] > 0.3
    # and wristctl report reports them (metrics computed from the partial run)
    r = CliRunner().invoke(report, [str(folder), "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output.strip().splitlines()[-1])
    assert out["status"] == "running" and out["computed_from_partial_run"] is True
    assert math.isfinite(out["rmse_rad"]) and (folder / "report.html").is_file() and (folder / "angle.png").is_file()
    # the device, left alone, trips its watchdog and relaxes (the firmware's safe state)
    time.sleep(0.8)
    state, faults = _state_after(twin.port)
    assert state == "fault" and faults & 0b11
    assert missing <= _device_tx_dropped(twin.port), missing  # (read last: a client resets the host watchdog)


# ---- SIGINT: safe state first, then exit --------------------------------------------------------
def test_sigint_mid_run_reaches_the_safe_state_before_exit(twin, tmp_path):
    watch = vdev.pose_client(twin.pose_socket)
    host = _start_host(twin, tmp_path, "--yes", "--camera", "sim", "--json")  # the full vision path, as with a camera
    _wait_moving(watch, host)
    time.sleep(0.3)
    host.send_signal(signal.SIGINT)
    out, err = host.communicate(timeout=20)
    assert host.returncode == 130, err
    assert "SIGINT: stopping, bringing the wrist to its safe state" in err
    assert "the wrist is in its safe state" in err and f"run folder: {tmp_path / 'r'}" in err
    # the device reported idle to the host before it exited (recorded in meta.json) ...
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"] == "interrupted: SIGINT"
    assert meta["safe_state"]["confirmed"] and meta["safe_state"]["state"] == "idle"
    # ... and it is idle with no fault latched: disarmed by the host, not tripped by a watchdog
    state, faults = _state_after(twin.port)
    assert state == "idle" and faults == 0  # a host that died without disarming leaves it armed, then faulted
    # what was recorded is reported
    res = json.loads(out.strip().splitlines()[-1])
    # over 0.3 s recorded (samples at the run's telemetry rate: every tick here, every 2nd on the Mega)
    assert res["status"] == "interrupted: SIGINT" and res["recorded_s"] > 0.3 and math.isfinite(res["rmse_rad"])
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["rmse_rad"] == pytest.approx(res["rmse_rad"])


@pytest.mark.parametrize("port", ["sim", "pil"])
def test_ctrl_c_at_the_terminal_reaches_the_host_and_not_the_twin_it_started(port, tmp_path):
    """A terminal's Ctrl-C goes to its whole process group: the twin that `run --port sim|pil`
    starts must not get it, or the safe state the host then asks for is never confirmed."""
    if port == "pil" and _pil_problem():
        pytest.skip(_pil_problem())
    host = subprocess.Popen([*HOST, "run", "--port", port, "--out", str(tmp_path), "--name", "r", "--json",
                             "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # (its own group, as a terminal's foreground job)
    ts = tmp_path / "r" / "timeseries.csv"
    t_end = time.monotonic() + 40.0
    while time.monotonic() < t_end and host.poll() is None:
        if ts.exists() and ts.read_text().count("\n") > 300:
            break
        time.sleep(0.1)
    assert host.poll() is None, host.communicate()[1]
    os.killpg(host.pid, signal.SIGINT)  # the host and every process of its group
    out, err = host.communicate(timeout=30)
    assert host.returncode == 130, err
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"] == "interrupted: SIGINT"
    assert meta["safe_state"]["confirmed"] and meta["safe_state"]["state"] == "idle", meta["safe_state"]


# ---- the device disappears mid-run ------------------------------------------------------------
def test_device_vanishing_mid_run_is_a_clear_error_and_keeps_the_samples(twin, tmp_path):
    t = twin
    watch = vdev.pose_client(t.pose_socket)
    cam = "sim" if t.kind == "pil" else "ideal"
    host = _start_host(t, tmp_path, "--yes", "--camera", cam, "--no-progress")
    _wait_moving(watch, host)
    os.kill(t.pid, signal.SIGKILL)  # the board is gone (pulled cable, dead USB)
    (t.h.process if t.kind == "sim" else t.h.proc).wait()
    _, err = host.communicate(timeout=30)
    assert host.returncode == 1
    assert "mid-run" in err and t.port in err, err
    assert "safe state NOT confirmed" in err and "host watchdog" in err
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"].startswith("link lost:") and t.port in meta["status"]
    assert meta["safe_state"]["confirmed"] is False
    ts = read_timeseries(tmp_path / "r")
    assert len(ts["t_s"]) == meta["samples"] and ts["t_s"][-1] - ts["t_s"][0] > 0.3  # (from the lead before t = 0)
    m = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert m["rmse_rad"] is not None


class _PortRelay:
    """A pty in front of a device's port, relaying both ways until cut(): then the port the host
    holds is gone (a USB serial adapter unplugged) while the device behind it lives on."""

    def __init__(self, device_port: str):
        import pty
        import threading
        import tty

        self._master, slave = pty.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        os.close(slave)  # (the host opens it by name)
        self._device = os.open(device_port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self._device)
        self._stop = False
        self._thread = threading.Thread(target=self._relay, daemon=True)
        self._thread.start()

    def _relay(self):
        import select

        ends = {self._master: self._device, self._device: self._master}
        while not self._stop:
            ready, _, _ = select.select(list(ends), [], [], 0.01)
            for fd in ready:
                try:
                    os.write(ends[fd], os.read(fd, 4096))
                except OSError:
                    pass  # (the host has not opened its end yet)

    def cut(self):
        self._stop = True
        self._thread.join(2.0)
        os.close(self._master)
        os.close(self._device)


def test_a_port_that_vanishes_while_the_device_lives_leaves_it_safe_and_says_how_to_check(tmp_path):
    from wristctl.link.client import fault_names

    t = Twin("sim")
    try:
        relay = _PortRelay(t.port)
        watch = vdev.pose_client(t.pose_socket)
        host = subprocess.Popen([*HOST, "run", "--port", relay.port, "--pose-socket", t.pose_socket, "--out", str(tmp_path),
                                 "--name", "r", "--yes", "--no-progress"], stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_moving(watch, host)
        relay.cut()
        _, err = host.communicate(timeout=30)
        assert host.returncode == 1 and "went silent mid-run" in err, err
        assert "the feedback watchdog within 200 ms (watchdog.feedback_ms) while it runs" in err, err
        assert f"wristctl hello --port {relay.port} shows the fault it latched" in err, err
        with Client.open(t.port, force=True) as c:  # the device stopped on its own, and relaxed
            assert c.hello_info["state"] == "fault" and "feedback_watchdog" in fault_names(c.hello_info["faults"])
            deadline = time.monotonic() + 3.0
            steps = None
            while time.monotonic() < deadline and steps != [0, 0, 0, 0]:
                tel = c.telemetry(timeout=0.1)
                steps = list(tel[-1]["motor_steps"]) if tel else steps
            assert steps == [0, 0, 0, 0]
        meta = json.loads((tmp_path / "r" / "meta.json").read_text())
        assert meta["status"].startswith("link lost:") and meta["samples"] == len(read_timeseries(tmp_path / "r")["t_s"])
        assert meta["link"]["feedback_send_errors"] >= 0  # (camera samples the vanished port could not take: counted)
    finally:
        t.stop()


def test_an_estop_mid_run_ends_it_in_the_devices_safe_state_and_says_how_to_clear(tmp_path):
    from wristctl.cmd_device import estop

    t = Twin("sim")
    try:
        watch = vdev.pose_client(t.pose_socket)
        host = _start_host(t, tmp_path, "--yes", "--no-progress")
        _wait_moving(watch, host)
        r = CliRunner().invoke(estop, ["--port", t.port])  # (from another terminal: the run holds the port)
        assert r.exit_code == 0, r.output
        _, err = host.communicate(timeout=30)
        assert host.returncode == 1, err
        assert "safe state: the device reports fault (estop: relaxed to pretension, then drivers disabled)" in err, err
        assert err.rstrip().endswith(f"the device holds the fault: see docs/real-wrist.md (Faults), then wristctl estop "
                                     f"--clear --port {t.port}"), err
        meta = json.loads((tmp_path / "r" / "meta.json").read_text())
        assert meta["status"] == "fault: the device faulted during the run: estop"
        assert meta["samples"] == len(read_timeseries(tmp_path / "r")["t_s"]) > 0
    finally:
        t.stop()


def test_a_disk_that_fills_up_mid_run_stops_it_in_the_safe_state_with_one_line(tmp_path, monkeypatch):
    import csv

    from wristctl import cmd_device
    from wristctl.runs import RunRecorder

    class FillsUp(RunRecorder):  # (the disk is full once 300 rows are on it)
        def append(self, rows):
            super().append(rows)
            if self.rows >= 300 and self._fh.name != "/dev/full":
                self.flush()
                self._fh.close()
                self._fh = open("/dev/full", "w", newline="")
                self._csv = csv.writer(self._fh)

    monkeypatch.setattr(cmd_device, "RunRecorder", FillsUp)
    r = CliRunner().invoke(run, ["--port", "sim", "--out", str(tmp_path), "--name", "r", "--no-progress"])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit) and "Traceback" not in r.output, r.output
    assert f"cannot write the run folder {tmp_path / 'r'}: No space left on device: the run was stopped" in r.output
    assert "safe state: the device reports idle" in r.output
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"].startswith("error: cannot write the run folder") and "No space" in meta["record_error"]
    assert len(read_timeseries(tmp_path / "r")["t_s"]) >= 300  # (what reached the disk is kept)


# ---- confirmation ---------------------------------------------------------------------------------
def test_no_tty_and_no_yes_refuses_to_arm(tmp_path):
    t = Twin("sim")
    try:
        host = _start_host(t, tmp_path, "--camera", "ideal")
        _, err = host.communicate(timeout=30)
        assert host.returncode == 1
        assert "refusing to arm the wrist" in err and "stdin is not a terminal" in err and "--yes" in err
        assert not (tmp_path / "r").exists()  # nothing ran, nothing recorded
        with Client.open(t.port) as c:
            assert c.hello_info["state"] == "idle"
            assert c.telemetry(timeout=0.2) == []  # never armed
    finally:
        t.stop()


def test_real_camera_needs_a_good_calibration(tmp_path):
    r = CliRunner().invoke(run, ["--port", "loop://", "--camera", "0"])
    assert r.exit_code != 0 and "needs its calibration, --calibration FILE" in r.output
    bad = tmp_path / "cal.json"
    bad.write_text('{"format": "something else"}')
    r = CliRunner().invoke(run, ["--port", "loop://", "--camera", "0", "--calibration", str(bad)])
    assert r.exit_code != 0 and "not a wristctl camera calibration" in r.output
    from wristctl.vision.calibration import Calibration, default_calibration

    c = default_calibration()
    Calibration(c.camera_matrix, c.dist_coeffs, c.image_size, 2.5, 10, "test").save(bad)
    r = CliRunner().invoke(run, ["--port", "loop://", "--camera", "0", "--calibration", str(bad)])
    assert r.exit_code != 0 and "above 1 px" in r.output
    r = CliRunner().invoke(run, ["--port", "loop://", "--camera", "webcam"])
    assert r.exit_code != 0 and "not ideal, realistic, sim, a camera index" in r.output


# ---- a fault mid-run ---------------------------------------------------------------------------------
def test_fault_mid_run_is_recorded_and_the_device_relaxes(tmp_path, monkeypatch):
    from wristctl import device_camera

    orig = device_camera.PoseCamera._send
    t_first = []

    def camera_dies(self, s):  # the camera stops after 1 s of MCU time: the feedback watchdog trips
        if self.enabled.is_set():
            t_first.append(s.capture_us) if not t_first else None
            if ((s.capture_us - t_first[0]) & 0xFFFFFFFF) > 1_000_000:
                return
        orig(self, s)

    monkeypatch.setattr(device_camera.PoseCamera, "_send", camera_dies)
    r = CliRunner().invoke(run, ["--port", "sim", "--camera", "ideal", "--json", "--out", str(tmp_path), "--name", "f",
                                 "--speed", "2", "--no-progress"])
    assert r.exit_code == 1
    assert "the device faulted during the run: feedback_watchdog" in r.output
    meta = json.loads((tmp_path / "f" / "meta.json").read_text())
    assert meta["status"].startswith("fault: the device faulted during the run: feedback_watchdog")
    assert meta["safe_state"] == {"state": "fault", "confirmed": True, "faults": ["feedback_watchdog"],
                                  "how": "the firmware's fault state: held, then relaxed to pretension"}
    assert meta["faults_reported"][0]["fault"] == 0
    ts = read_timeseries(tmp_path / "f")
    assert ts["faults"][-1] == 1 and ts["state"][-1] == 3  # the fault is in the series too
    assert 0.5 < ts["t_s"][-1] < 1.6  # MCU time: the camera stopped 1 s after its first sample, +200 ms watchdog


# ---- --camera sim: closed through rendered images and the real detector -------------------------
def test_camera_sim_closes_the_loop_through_the_detector(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = CliRunner().invoke(run, ["--port", "sim", "--camera", "sim", "--trajectory", "ulnar-30", "--json", "--live",
                                 "--out", str(tmp_path), "--name", "c"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert "--live: no live plot window: no display" in r.output  # said why, and ran anyway
    assert "t  5." in r.output and "camera" in r.output  # the progress line (stderr, not a tty: one per second)
    res = json.loads([ln for ln in r.output.splitlines() if ln.startswith("{")][-1])
    print("\n--camera sim ulnar-30:", json.dumps({k: res[k] for k in ("rmse_rad", "settling_time_s", "steady_state_error_rad",
                                                                        "overshoot_rad", "peak_force_n", "link")}))
    assert res["status"] == "ok" and res["camera"] == "sim" and res["theta_source"].startswith("plant")
    assert res["rmse_rad"] < 0.02
    assert res["settling_time_s"] < 3.0
    assert res["steady_state_error_rad"] < math.radians(0.5)
    # ~60 Hz for 6 s through the detector on an idle machine (about 360); rendering and detecting
    # share the CPU with the rest of the suite, and with both cores busy it was 230-254: the loop
    # still closes (status ok above), so the bound is what proves it went through the camera
    assert res["link"]["feedback_sent"] > 150
    assert res["link"]["camera_frames_lost"] <= 3
    meta = json.loads((tmp_path / "c" / "meta.json").read_text())
    assert meta["camera_feed"]["kind"] == "sim" and meta["camera_feed"]["source"].endswith("Tracker")
    assert meta["hello"]["config_hash"] and meta["config_matches_firmware"] is True
    assert meta["git_revision"] is not None and meta["command_line"]
    ts = read_timeseries(tmp_path / "c")
    cam = np.isfinite(ts["camera_u_rad"])
    # the camera angle the firmware got: within 0.5 deg of the true one (age-corrected comparison would be tighter)
    late = ts["t_s"] > 3.0
    assert np.median(np.abs(ts["camera_u_rad"][cam & late] - ts["theta_u_rad"][cam & late])) < math.radians(0.5)
    assert np.all(ts["camera_age_ms"][cam] >= 0)  # capture times are MCU times of poses already rendered


def test_config_hash_mismatch_refuses_before_arming(tmp_path):
    from importlib import resources

    src = (resources.files("wristctl") / "configs" / "prisma-wrist.toml").read_text()
    other = tmp_path / "other.toml"
    other.write_text(src.replace("pretension_n = 1.0", "pretension_n = 1.5"))
    t = Twin("sim")
    try:
        host = _start_host(t, tmp_path, "--yes", "--config", str(other))
        _, err = host.communicate(timeout=30)
        assert host.returncode == 1
        assert "refusing to run against" in err and "wrist config hash" in err and "--force" in err
        assert not (tmp_path / "r").exists()
        with Client.open(t.port) as c:
            assert c.hello_info["state"] == "idle" and c.telemetry(timeout=0.2) == []
    finally:
        t.stop()


def test_confirmation_on_a_terminal(tmp_path):
    import pty

    t = Twin("sim")
    try:
        for answer, out in (("n", tmp_path / "no"), ("y", tmp_path / "yes")):
            master, slave = pty.openpty()
            host = _start_host(t, out, "--camera", "ideal", "--duration", "0.5", "--no-progress", stdin=slave)
            os.close(slave)
            os.write(master, answer.encode() + b"\n")  # typed ahead: the terminal keeps it until the prompt reads it
            _, err = host.communicate(timeout=30)
            os.close(master)
            assert "Arm the wrist on " + t.port in err
            if answer == "n":
                assert host.returncode == 1 and "not confirmed: the wrist was not armed" in err
                assert not (out / "r").exists()
            else:
                assert host.returncode == 0, err
                assert json.loads((out / "r" / "meta.json").read_text())["status"] == "ok"
    finally:
        t.stop()


def test_a_fault_on_a_twin_port_does_not_send_the_user_to_clear_a_twin_that_is_gone(tmp_path):
    # (--port sim starts a virtual device for the run and stops it after: no estop --clear to give)
    from wristctl.config import builtin_config_path

    cfg = tmp_path / "narrow.toml"
    cfg.write_text(builtin_config_path().read_text().replace("angle_max_deg = 50.0", "angle_max_deg = 10.1"))
    r = CliRunner().invoke(run, ["--port", "sim", "--config", str(cfg), "-c", "pid", "-t", "ulnar-30:amp_deg=10,tau_s=0.05",
                                 "--yes", "--no-save", "--no-progress"])
    assert r.exit_code == 1, r.output
    assert r.output.rstrip().endswith("angle_limit; the virtual device that held the fault is gone with the run (what "
                                      "it means: docs/real-wrist.md, Faults)"), r.output
    assert "estop --clear" not in r.output
