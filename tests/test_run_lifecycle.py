"""`wristctl run` and the virtual device it starts: the run records the gains the device holds,
a run refused before it arms is a one-line error that leaves no device behind, and a host that
dies however it dies takes its virtual device with it."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

pytest.importorskip("serial")
vdev = pytest.importorskip("wristctl.vdev")
from wristctl.cmd_device import gains_run, run  # noqa: E402
from wristctl.link.client import Client  # noqa: E402
from processes import gone  # tests/processes.py  # noqa: E402

pytestmark = pytest.mark.flaky(reruns=1, reruns_delay=1)  # real time against a twin (test_run_device)


def test_the_run_records_the_gains_the_device_holds(tmp_path):
    with vdev.spawn() as v:
        c = Client.open(v.port)
        try:
            c.set_param("smc.lam", 5.0)
        finally:
            c.close()
        r = CliRunner().invoke(run, ["--port", v.port, "--pose-socket", v.pose_socket, "--yes", "--json", "--duration", "1",
                                     "--no-progress", "--out", str(tmp_path)], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    out = json.loads(r.output.strip().splitlines()[-1])
    assert out["gains"]["lam"] == 5.0 and out["gains"]["ki"] == 225.0
    assert "smc.lam = 5 on the device (the config says 30)" in r.output  # (stderr is mixed in)
    meta = json.loads((Path(out["run_folder"]) / "meta.json").read_text())
    assert meta["gains"]["lam"] == 5.0 and meta["device_params"]["smc.lam"] == 5.0


def test_gains_within_the_firmware_s_resolution_are_the_config_s():
    cfg_gains = {"kp": 22.6, "ki": 38.16, "kd": 0.2504}
    held = {"pid.kp": 22.6015625, "pid.ki": 38.16015625, "pid.kd": 0.25}
    assert gains_run("pid", cfg_gains, held) == (cfg_gains, [])
    gains, notes = gains_run("pid", cfg_gains, {**held, "pid.kd": 0.5})
    assert gains == {**cfg_gains, "kd": 0.5} and notes == ["pid.kd = 0.5 on the device (the config says 0.2504)"]


def test_a_run_refused_before_arming_is_one_line_and_leaves_no_device(tmp_path, monkeypatch):
    started = []
    spawn = vdev.spawn

    def spy(*a, **kw):
        started.append(spawn(*a, **kw))
        return started[-1]

    monkeypatch.setattr(vdev, "spawn", spy)
    (tmp_path / "file").write_text("")
    r = CliRunner().invoke(run, ["--port", "sim", "--no-progress", "--out", str(tmp_path / "file" / "sub")])
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert "cannot write the run folder" in r.output and "nothing was armed" in r.output
    assert started and gone(started[0].process.pid, 5.0)


def test_a_killed_host_takes_its_virtual_device_with_it(tmp_path):
    host = subprocess.Popen([sys.executable, "-c", "import time, wristctl.vdev as v; d = v.spawn(); "
                             "print(d.process.pid, flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        child = int(host.stdout.readline())
        assert not gone(child, 0.5)
        host.send_signal(signal.SIGKILL)
        host.wait(10)
        assert gone(child, 10.0), "the virtual device outlived the process that started it"
    finally:
        if host.poll() is None:
            host.kill()


def test_one_program_at_a_time_on_a_port_but_estop_gets_through(tmp_path):
    from wristctl.link.transport import PortBusy

    with vdev.spawn() as v:
        first = Client.open(v.port)
        try:
            with pytest.raises(PortBusy, match="in use by another program"):
                Client.open(v.port)
            r = CliRunner().invoke(run, ["--port", v.port, "--pose-socket", v.pose_socket, "--yes", "--no-save"])
            assert r.exit_code == 1 and "in use by another program" in r.output, r.output
            from wristctl.cmd_device import estop

            r = CliRunner().invoke(estop, ["--port", v.port, "--clear"])  # (not an emergency: refused)
            assert r.exit_code == 1 and "in use by another program" in r.output, r.output
            r = CliRunner().invoke(estop, ["--port", v.port])
            # (the reply may go to the first client's reader: then it is said as not confirmed)
            assert r.exit_code == 0 and ("latched estop" in r.output or "not confirmed here" in r.output), r.output
            assert first.device_state() == ("fault", 1 << 6)  # (the first client still talks to it)
        finally:
            first.close()
        from wristctl.cmd_device import hello

        r = CliRunner().invoke(hello, ["--port", v.port])  # a host that comes later learns which fault
        assert r.exit_code == 0 and "state fault (latched: estop)" in r.output, r.output
        r = CliRunner().invoke(run, ["--port", v.port, "--pose-socket", v.pose_socket, "--yes", "--out", str(tmp_path)])
        assert r.exit_code == 1 and "fault state (latched: estop)" in r.output, r.output
        # (refused from the hello, before a run folder is made)
        assert "recording to" not in r.output and list(tmp_path.iterdir()) == [], r.output


def test_ctrl_c_before_arming_exits_130_and_leaves_nothing(tmp_path, monkeypatch):
    from wristctl import cmd_device

    def interrupted(*a, **kw):  # (Ctrl-C after the run folder is made, before the run's own signal handling)
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd_device, "Progress", interrupted)
    r = CliRunner().invoke(run, ["--port", "sim", "--no-progress", "--out", str(tmp_path)])
    assert r.exit_code == 130 and "Aborted" not in r.output, r.output
    assert "interrupted before arming: nothing was armed" in r.output and list(tmp_path.iterdir()) == []


def test_a_twin_that_cannot_start_is_one_line(tmp_path):
    from wristctl.config import load_config

    bad = tmp_path / "m64.toml"  # (the loader takes it; the firmware's fixed-point formats do not)
    text = open(load_config().source).read()
    assert "microsteps = 16" in text
    bad.write_text(text.replace("microsteps = 16", "microsteps = 64"))
    r = CliRunner().invoke(run, ["--port", "sim", "--config", str(bad), "--no-save", "--no-progress"])
    assert r.exit_code == 1 and "Traceback" not in r.output and "the virtual device did not start" in r.output, r.output


def test_a_pose_socket_of_another_virtual_device_is_refused_before_arming(tmp_path):
    with vdev.spawn() as a:
        time.sleep(0.5)  # (started later: its clock half a second behind)
        with vdev.spawn() as b:
            r = CliRunner().invoke(run, ["--port", a.port, "--pose-socket", b.pose_socket, "--yes", "--out", str(tmp_path)])
            assert r.exit_code == 1 and "belongs to another virtual device" in r.output, r.output
            assert "armed: drivers enabled" not in r.output, r.output
            from wristctl.link.client import Client as C

            with C.open(a.port) as c:  # never armed: nothing latched
                assert c.device_state() == ("idle", 0)


@pytest.mark.parametrize("port", ["sim", "pil"])
def test_estop_refuses_a_twin_port_that_would_stop_only_itself(port):
    from wristctl.cmd_device import estop

    for args in (["--port", port], ["--port", port, "--clear"]):
        r = CliRunner().invoke(estop, args)
        assert r.exit_code == 2 and "estop would stop that one, not the device you mean" in r.output, r.output
        assert "/dev/ttyACM0" in r.output and "WRISTCTL_PORT" in r.output


def test_run_refuses_before_arming_a_trajectory_beyond_the_devices_own_angle_limit(tmp_path):
    with vdev.spawn() as v:
        with Client.open(v.port) as c:
            c.set_param("limit.angle_max", 0.3)  # 17.2 deg; the config's is 50
        r = CliRunner().invoke(run, ["--port", v.port, "--pose-socket", v.pose_socket, "--yes", "--out", str(tmp_path)])
        assert r.exit_code == 1, r.output
        assert "reaches +30.0 deg, beyond this device's angle limit (limit.angle_max = 17.2 deg)" in r.output, r.output
        assert "nothing armed" in r.output and "armed:" not in r.output and list(tmp_path.iterdir()) == []
        with Client.open(v.port) as c:
            assert c.device_state() == ("idle", 0)


def test_a_twin_ports_note_says_what_was_started_and_what_stays(capsys):
    from types import SimpleNamespace

    from wristctl.cli import main
    from wristctl.cmd_params import _throwaway_note

    r = CliRunner().invoke(main, ["params", "set", "--port", "sim", "smc.lam=25"])
    assert r.exit_code == 0 and "note: --port sim started a virtual device for this command only" in r.output, r.output
    assert "start one with `wristctl vdev`" in r.output
    r = CliRunner().invoke(main, ["params", "load", "--port", "sim", "--defaults", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["throwaway"] is True, r.output
    assert "note: --port sim started a virtual device for this command only" in r.stderr
    _throwaway_note(SimpleNamespace(twin=object()), "pil")  # (the note alone: no simavr run needed)
    err = capsys.readouterr().err
    assert "--port pil started a simavr twin of the AVR image" in err and "or a flashed Mega" in err


def test_wristctl_port_sets_the_default_port(monkeypatch):
    from wristctl.cmd_device import estop

    monkeypatch.setenv("WRISTCTL_PORT", "pil")
    r = CliRunner().invoke(estop, [])  # (pil is a twin port: refused, which shows the default was read)
    assert r.exit_code == 2 and "--port pil starts a new simavr twin" in r.output, r.output
    assert "WRISTCTL_PORT" in CliRunner().invoke(estop, ["--help"]).output


def test_device_commands_speak_json_for_scripts():
    from wristctl.cli import main

    with vdev.spawn() as v:
        def call(*args):
            r = CliRunner().invoke(main, [*args, "--port", v.port, "--json"])
            assert r.exit_code == 0, r.output
            return json.loads(r.stdout.strip().splitlines()[-1])

        out = call("params", "set", "smc.lam=25", "limit.angle_max=0.7")
        assert out["set"] == pytest.approx({"smc.lam": 25.0, "limit.angle_max": 0.7}, rel=1e-3) and not out["throwaway"]
        assert out["saved"] is False
        assert call("params", "save") == {"port": v.port, "saved": True, "throwaway": False}
        assert call("params", "load", "--defaults") == {"port": v.port, "loaded": "defaults", "saved": False,
                                                        "throwaway": False}
        assert call("estop") == {"port": v.port, "estop": "sent", "confirmed": True}
        assert call("estop", "--clear") == {"port": v.port, "cleared": True, "state_before": "fault",
                                            "faults_before": ["estop"]}
        assert call("estop", "--clear")["cleared"] is False  # (nothing latched the second time)


def test_params_set_save_keeps_them_over_a_reset_in_one_connection():
    """A Mega resets when a command opens its port: set and save in one command keep the values
    (here the reset is a load from EEPROM, which is what the firmware does at boot)."""
    from wristctl.cli import main

    with vdev.spawn() as v:
        r = CliRunner().invoke(main, ["params", "set", "--port", v.port, "smc.lam=21", "--save", "--json"])
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout) == {"port": v.port, "set": {"smc.lam": 21.0}, "saved": True, "throwaway": False}
        with Client.open(v.port) as c:
            c.command("param_load", source="eeprom")
            assert c.get_param("smc.lam") == 21.0
        r = CliRunner().invoke(main, ["params", "load", "--port", v.port, "--defaults", "--save"])
        assert r.exit_code == 0 and r.output.startswith("loaded defaults, saved"), r.output
        with Client.open(v.port) as c:
            c.command("param_load", source="eeprom")
            assert c.get_param("smc.lam") == 30.0  # (the built-in default, kept)


def test_estop_to_a_device_that_does_not_answer_the_hello_still_sends_it_and_says_to_cut_the_power():
    """In an emergency the hello is no precondition: a device that does not answer it (busy
    booting, a garbled link) may still act on the estop, and a user who gets no ack must be
    told to switch the motor supply off, with a failure exit code."""
    import pty
    import tty

    from wristctl.cmd_device import estop
    from wristctl.link import frame, messages

    master, slave = pty.openpty()
    tty.setraw(slave)
    port = os.ttyname(slave)
    try:
        r = CliRunner().invoke(estop, ["--port", port, "--json"])
        assert r.exit_code == 1, r.output
        assert json.loads(r.stdout) == {"port": port, "estop": "sent", "confirmed": False, "sent": 10}
        assert f"estop NOT confirmed on {port}: no hello from {port} after 2 s" in r.stderr
        assert "Switch the motor supply off" in r.stderr
        os.set_blocking(master, False)
        heard = frame.FrameDecoder().feed(os.read(master, 1 << 16))
        names = [messages.decode_frame(f).name for f in heard]
        assert names.count("estop") == 10, names
    finally:
        os.close(master)
        os.close(slave)
    r = CliRunner().invoke(estop, ["--port", "/dev/ttyNOPE"])
    assert r.exit_code == 1 and "estop NOT confirmed on /dev/ttyNOPE: cannot open /dev/ttyNOPE" in r.output, r.output


def test_a_stop_signal_during_the_home_check_arms_nothing():
    from wristctl.device_run import RunInterrupted, StopSignals, prepare
    from wristctl.device_camera import CameraSample

    class AtRest:  # (a live camera that sees both markers at the rest pose: a new frame each look)
        has_truth, error, last_ok, history = False, None, None, ()

        @property
        def last(self):
            return CameraSample(0, True, 0.0, 0.0)

    stop = StopSignals()
    stop.signame = "SIGINT"
    stop.event.set()  # (Ctrl-C while the camera was being checked)
    with vdev.spawn() as v, Client.open(v.port) as c:
        with pytest.raises(RunInterrupted, match="SIGINT"):
            prepare(c, AtRest(), wait_s=0.1, stop=stop)
        assert c.device_state() == ("idle", 0) and c.telemetry(timeout=0.3) == []  # never armed


def test_the_home_check_wants_a_new_frame_not_the_last_one_of_a_stalled_camera():
    from wristctl.device_run import prepare
    from wristctl.device_camera import CameraSample
    from wristctl.link.client import DeviceError

    class Stalled:  # (its last frame showed the wrist at rest; nothing since)
        has_truth, error = False, "camera 0 stopped delivering frames after 40: unplugged, or taken by another program?"
        last = last_ok = CameraSample(0, True, 0.0, 0.0)

    with vdev.spawn() as v, Client.open(v.port) as c:
        with pytest.raises(DeviceError, match=r"home before arming: no new camera frame in 0.2 s \(camera 0 stopped"):
            prepare(c, Stalled(), wait_s=0.2)
        assert c.device_state() == ("idle", 0)  # (not armed)
