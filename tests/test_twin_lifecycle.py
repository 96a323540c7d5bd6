"""The twins (`--port pil`: the simavr harness; `--port sim`: the virtual device) leave nothing
behind, however the process that started them ends: no twin process, no pose socket, no
temporary folder. Each twin runs with TMPDIR set to this test's own folder, so that what it
leaves there is this test's alone."""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from wristctl import pil
from processes import gone  # tests/processes.py  # noqa: E402

needs_simavr = pytest.mark.skipif(
    shutil.which("avr-g++") is None or not Path("/usr/lib/x86_64-linux-gnu/libsimavr.a").exists(),
    reason="needs gcc-avr and libsimavr-dev")


def _empty_within(folder: Path, within_s: float) -> list[str]:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline and any(folder.iterdir()):
        time.sleep(0.05)
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture
def own_tmp(tmp_path, monkeypatch):
    d = tmp_path / "t"
    d.mkdir()
    monkeypatch.setenv("TMPDIR", str(d))
    monkeypatch.setattr(tempfile, "tempdir", str(d))  # (this process's own temporary files too)
    return d


@pytest.fixture(scope="module")
def elf():
    e = pil.build_avr()
    pil.build_pil()
    return e


@needs_simavr
def test_a_host_killed_by_sigkill_leaves_no_pil_twin_and_no_pose_folder(elf, own_tmp):
    host = subprocess.Popen([sys.executable, "-c", "import time, wristctl.pil as p; h = p.start_pil(); "
                             "print(h.proc.pid, h.pose_socket, flush=True); time.sleep(60)"],
                            stdout=subprocess.PIPE, text=True)
    try:
        pid, sock = host.stdout.readline().split()
        assert Path(sock).parent.parent == own_tmp and Path(sock).exists()
        host.send_signal(signal.SIGKILL)
        host.wait(10)
        assert gone(int(pid), 10.0), "the PIL harness outlived the process that started it"
        assert _empty_within(own_tmp, 5.0) == [], "the harness left its pose socket's folder behind"
    finally:
        if host.poll() is None:
            host.kill()


@needs_simavr
def test_a_pil_twin_killed_by_its_handle_leaves_no_pose_folder(elf, own_tmp):
    p = pil.start_pil(elf)
    assert Path(p.pose_socket).exists()
    p.kill()  # (SIGKILL: the harness removes nothing itself; its handle does)
    assert not Path(p.pose_socket).parent.exists() and _empty_within(own_tmp, 1.0) == []


@needs_simavr
def test_a_pil_twin_interrupted_while_it_starts_is_stopped_and_leaves_nothing(elf, own_tmp, monkeypatch):
    started = []
    popen = subprocess.Popen

    def spy(*a, **kw):
        started.append(popen(*a, **kw))
        return started[-1]

    def interrupted(self, events, timeout):  # (Ctrl-C while waiting for the harness's ready line)
        time.sleep(0.3)  # (the harness has made its folder and socket by now)
        raise KeyboardInterrupt

    monkeypatch.setattr(subprocess, "Popen", spy)
    monkeypatch.setattr(pil.PilProcess, "_read_event", interrupted)
    with pytest.raises(KeyboardInterrupt):
        pil.start_pil(elf)
    assert started and started[0].poll() is not None, "the harness was left running"
    assert _empty_within(own_tmp, 1.0) == []


def test_a_virtual_device_killed_by_sigkill_leaves_no_pose_folder_once_stopped(own_tmp):
    from wristctl import vdev

    v = vdev.spawn()
    assert Path(v.pose_socket).parent.parent == own_tmp
    os.kill(v.process.pid, signal.SIGKILL)  # (the twin crashed: `run` then stops it, as here)
    v.process.wait(10)
    v.stop()
    assert _empty_within(own_tmp, 1.0) == []


def test_a_host_killed_by_sigkill_leaves_no_virtual_device_and_no_pose_folder(own_tmp):
    host = subprocess.Popen([sys.executable, "-c", "import time, wristctl.vdev as v; d = v.spawn(); "
                             "print(d.process.pid, flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        pid = int(host.stdout.readline())
        host.send_signal(signal.SIGKILL)
        host.wait(10)
        assert gone(pid, 10.0), "the virtual device outlived the process that started it"
        assert _empty_within(own_tmp, 5.0) == []
    finally:
        if host.poll() is None:
            host.kill()


# ---- `wristctl run` stopped before it arms ---------------------------------------------------------
@pytest.mark.parametrize("port", ["sim", pytest.param("pil", marks=needs_simavr)])
def test_sigterm_before_arming_exits_143_and_leaves_no_run_folder_and_no_twin(port, tmp_path, own_tmp):
    # (SIGTERM where the home check runs: after the run folder is made, before the run's own stop
    # handling; the default action killed the process there, leaving a folder saying 'running')
    code = ("import os, signal, time\n"
            "from wristctl import cmd_device\n"
            "def terminated(*a, **kw):\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    time.sleep(5)\n"
            "cmd_device.Progress = terminated\n"
            "from wristctl.cli import main\n"
            f"main(['run', '--port', '{port}', '--yes', '--no-progress', '--out', {str(tmp_path / 'runs')!r}])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 143, r.stderr
    assert r.stderr.strip().splitlines()[-1] == "wristctl run: interrupted by SIGTERM before arming: nothing was armed"
    assert "Traceback" not in r.stderr
    assert list((tmp_path / "runs").iterdir()) == []
    assert _empty_within(own_tmp, 5.0) == []  # (the twin stopped, its pose socket's folder gone)


def test_ctrl_c_while_the_run_folder_is_made_leaves_no_folder(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from wristctl import cmd_device

    def interrupted(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd_device, "RunRecorder", interrupted)
    r = CliRunner().invoke(cmd_device.run, ["--port", "sim", "--no-progress", "--out", str(tmp_path)])
    assert r.exit_code == 130 and "interrupted before arming: nothing was armed" in r.output, r.output
    assert list(tmp_path.iterdir()) == []


# ---- a twin that crashes mid-run ----------------------------------------------------------------
@pytest.mark.parametrize("port", ["sim", pytest.param("pil", marks=needs_simavr)])
def test_a_twin_killed_mid_run_is_one_error_line_and_its_run_folder_is_kept(port, tmp_path, own_tmp):
    import json

    from wristctl.runs import read_timeseries

    host = subprocess.Popen([sys.executable, "-m", "wristctl.cli", "run", "--port", port, "--yes", "--no-progress",
                             "--out", str(tmp_path), "--name", "r"], stderr=subprocess.PIPE, text=True)
    try:
        for line in host.stderr:
            if "armed:" in line:
                break
        time.sleep(1.0)
        name = "wristctl-pil" if port == "pil" else "wristctl.vdev"
        kids = subprocess.run(["pgrep", "-P", str(host.pid), "-f", name], capture_output=True, text=True)
        os.kill(int(kids.stdout.split()[0]), signal.SIGKILL)
        err = host.stderr.read()
        host.wait(30)
    finally:
        if host.poll() is None:
            host.kill()
    assert host.returncode == 1, err
    said = [ln for ln in err.splitlines() if ln.strip()]
    assert said[-1] == (f"Error: the {port} twin's process ended during the run (killed by SIGKILL); its port "
                        f"{said[-1].split('its port ')[1].split(' ')[0]} went with it, nothing is left running; "
                        f"run folder: {tmp_path / 'r'}"), err
    assert not any("went silent" in ln or "NOT confirmed" in ln or "Traceback" in ln or "host watchdog stops the wrist" in ln
                   for ln in said), err
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"].startswith(f"link lost: the {port} twin's process ended during the run (killed by SIGKILL)")
    assert meta["samples"] > 100 and len(read_timeseries(tmp_path / "r")["t_s"]) == meta["samples"]
    assert _empty_within(own_tmp, 5.0) == []


# ---- a twin that cannot start ------------------------------------------------------------------
def test_a_build_that_fails_is_one_line_naming_its_cause(tmp_path, monkeypatch):
    mk = tmp_path / "Makefile"
    mk.write_text("all:\n\tnocc-xyz -c harness.c\n")  # (a compiler not on PATH)
    with pytest.raises(pil.PilError) as e:
        pil._make(str(mk), "the PIL harness")
    msg = str(e.value)
    # (make[1]: when the suite itself runs under make, as `make test` does)
    assert "\n" not in msg and re.match(r"building the PIL harness failed: make(\[\d+\])?: nocc-xyz: No such file", msg), msg
    assert pil.make_error("avr-objcopy:build/avr/wristctl.elf: File format not recognized\n"
                          "make: *** [firmware/avr/Makefile:50: build/avr/wristctl.hex] Error 1\n") == \
        "avr-objcopy:build/avr/wristctl.elf: File format not recognized"
    monkeypatch.setenv("PATH", str(tmp_path))  # (no make at all)
    with pytest.raises(pil.PilError, match="^building the PIL harness needs make, which is not on PATH"):
        pil._make(str(mk), "the PIL harness")


@needs_simavr
def test_a_damaged_avr_image_is_one_line_and_starts_no_twin(elf, tmp_path, own_tmp, monkeypatch):
    from click.testing import CliRunner

    from wristctl.cli import main

    bad = tmp_path / "wristctl.elf"
    bad.write_bytes(Path(elf).read_bytes()[:5000])  # (simavr loads it, and its firmware crashes at once)
    with pytest.raises(pil.PilError, match=f"^the AVR image {bad} cannot be read: File truncated$"):
        pil.start_pil(bad)
    with pytest.raises(pil.PilError, match="cannot be read: File format not recognized"):
        pil.avr_size(bad)  # (bench avr: a traceback)
    monkeypatch.setattr(pil, "build_avr", lambda: bad)
    r = CliRunner().invoke(main, ["hello", "--port", "pil"])
    assert r.exit_code == 1 and r.output.strip() == f"Error: the AVR image {bad} cannot be read: File truncated", r.output
    assert _empty_within(own_tmp, 1.0) == []
