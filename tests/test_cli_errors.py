"""Input a user controls gets a one-line error naming what is wrong, never a traceback."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from wristctl.cli import main


@pytest.mark.parametrize("args, message", [
    (["sim", "--camera", "realistic", "--camera-rate", "0"], "camera rate 0.0 Hz is out of range"),
    (["sim", "--camera", "realistic", "--latency-ms", "80"], "camera latency 80 ms is out of range"),
    (["sim", "--camera", "realistic", "--noise-deg", "-1"], "camera noise -1.0 deg is out of range"),
    (["sim", "-c", "smc", "--gains", "phi=0"], "gain phi = 0.0 of controller smc is out of range 0.07"),
    (["sim", "-c", "smc-paper", "--gains", "p1=-5"], "gain p1 = -5.0 of controller smc-paper is out of range"),
    (["sim", "-t", "ramp:ramp_s=0"], "ramp_s = 0 must be > 0"),
    (["sim", "-t", "ulnar-30:amp_deg=inf"], "not a finite number"),
    (["run", "--port", "sim", "--speed", "0"], "0.01<=x<=5.0"),
    (["hello", "--port", "sim", "--config", "/nonexistent.toml"], "not found"),
    (["sim", "--name", "../elsewhere"], "is not a folder name"),
    (["run", "--port", "sim", "--name", "/tmp/abs"], "is not a folder name"),
    (["run", "--port", "sim", "--camera", "sim", "--calibration", "cam.json"], "--calibration is for a real camera"),
    (["run", "--port", "sim", "--home-tolerance", "-1"], "0.1<=x<=45.0"),
    (["sim", "--payload", "nan"], "is not a finite number"),
    (["run", "--port", "sim", "--speed", "nan"], "is not a finite number"),
    (["vdev", "--duration", "nan"], "is not a finite number"),
    (["sim", "--stiffness-scale", "1e6"], "the plant cannot be simulated with these settings"),
    (["sim", "-t", "ulnar-30:amp_deg=-90"], "reaches -90.0 deg, beyond the wrist's"),
    (["hello", "--port", "/dev/ttyNOPE"], "cannot open /dev/ttyNOPE: No such file or directory (wristctl ports lists"),
])
def test_bad_input_is_one_line(tmp_path, args, message):
    r = CliRunner().invoke(main, [*args, *(["--no-save"] if args[0] == "sim" and "--name" not in args else [])])
    assert r.exit_code in (1, 2) and message in r.output and "Traceback" not in r.output, r.output


@pytest.mark.parametrize("args, message", [
    (["-t", "ulnar30"], "Invalid value for '--trajectory': unknown trajectory 'ulnar30'"),
    (["-t", "sine:amp=3"], "Invalid value for '--trajectory': trajectory 'sine' has no parameter(s) amp"),
    (["--duration", "0"], "Invalid value for '--duration'"),
])
def test_run_refuses_a_bad_value_as_a_usage_error_before_it_opens_the_port(args, message):
    # (the port does not exist: a check after the open would fail on it, with exit 1)
    r = CliRunner().invoke(main, ["run", "--port", "/dev/ttyNOPE", *args, "--no-save"])
    assert r.exit_code == 2 and message in r.output and "ttyNOPE" not in r.output, r.output


def test_run_with_a_pose_socket_that_is_gone(tmp_path):
    r = CliRunner().invoke(main, ["run", "--port", "sim", "--pose-socket", str(tmp_path / "gone"), "--yes", "--no-save",
                                  "--no-progress"])
    assert r.exit_code == 1 and "cannot connect to the pose side channel" in r.output, r.output


def test_hello_reports_a_config_mismatch_rather_than_refusing(tmp_path):
    from wristctl.config import load_config

    src = load_config().source
    other = tmp_path / "other.toml"
    other.write_text(open(src).read().replace('name = "prisma-wrist"', 'name = "other-wrist"', 1))
    from wristctl import vdev

    with vdev.spawn() as v:  # (a device built from the default config; `--port sim` builds its own from --config)
        r = CliRunner().invoke(main, ["hello", "--port", v.port, "--config", str(other)])
        assert r.exit_code == 1 and f"DIFFERS from other-wrist ({other})" in r.output and "state idle" in r.output, r.output
        # a copy that keeps the built-in's name is told apart by its file
        same_name = tmp_path / "copy.toml"
        same_name.write_text(open(src).read().replace("stiffness", "stiffness", 1).replace("\n", "\n# a copy\n", 1))
        r = CliRunner().invoke(main, ["hello", "--port", v.port, "--config", str(same_name)])
        assert r.exit_code == 0 and f"matches prisma-wrist ({same_name})" in r.output, r.output
        r = CliRunner().invoke(main, ["hello", "--port", v.port])
        assert r.exit_code == 0 and "matches prisma-wrist)" in r.output, r.output
        r = CliRunner().invoke(main, ["hello", "--port", v.port, "--config", str(other), "--json"])
        info = json.loads(r.output.strip().splitlines()[-1])
        assert r.exit_code == 1 and info["config_matches"] is False and info["problems"]
        # both hashes spelled as run and sim record them: the firmware's is the default's prefix
        assert info["config_hash"] == load_config().hash[:8] and info["host_config_hash"] == load_config(other).hash
    r = CliRunner().invoke(main, ["hello", "--port", "sim", "--config", str(other)])
    assert r.exit_code == 0 and "matches other-wrist" in r.output, r.output
    r = CliRunner().invoke(main, ["hello", "--port", "sim", "--config", str(other), "--json"])
    info = json.loads(r.output.strip().splitlines()[-1])
    assert r.exit_code == 0 and info["host_config_hash"].startswith(info["config_hash"])


@pytest.mark.parametrize("args", [
    ["sim", "--out", "{f}/sub"],
    ["firmware", "tables", "--out", "{f}/t.h"],
    ["tune", "--particles", "2", "--iterations", "1", "--out", "{f}/x.json"],
])
def test_an_output_under_a_file_is_one_line(tmp_path, args):
    (tmp_path / "file").write_text("")
    r = CliRunner().invoke(main, [a.format(f=tmp_path / "file") for a in args])
    assert r.exit_code == 1 and r.output.startswith("Error: --out") and "Traceback" not in r.output, r.output


def test_params_set_checks_every_value_before_it_sends_one():
    r = CliRunner().invoke(main, ["params", "set", "--port", "sim", "smc.lam=25", "smc.ki=abc"])
    assert r.exit_code == 2 and "smc.ki = 'abc': not a number" in r.output and "smc.lam = 25" not in r.output, r.output
    r = CliRunner().invoke(main, ["params", "set", "--port", "sim", "smc.lam=25", "smc.nope=1"])
    assert r.exit_code == 2 and "smc.lam = 25" not in r.output, r.output


def test_params_get_with_a_typo_is_a_usage_error_before_the_port_opens():
    # (a port that cannot open: the name is refused before it is tried)
    r = CliRunner().invoke(main, ["params", "get", "--port", "/dev/ttyNOPE", "smc.lam", "smc.lamm"])
    assert r.exit_code == 2 and "unknown parameter 'smc.lamm'; did you mean smc.lam" in r.output, r.output
    assert "/dev/ttyNOPE" not in r.output


def test_compare_refuses_a_config_the_firmware_cannot_hold_before_running(tmp_path):
    from wristctl.config import load_config

    stiff = tmp_path / "stiff.toml"
    stiff.write_text(open(load_config().source).read().replace("stiffness_n_per_rad = 0.615", "stiffness_n_per_rad = 9.5", 1))
    assert "9.5" in stiff.read_text()
    r = CliRunner().invoke(main, ["compare", "-b", "ulnar-30", "-c", "smc", "--condition", "nominal", "--config", str(stiff)])
    assert r.exit_code == 1 and "s_k" in r.output and "stiffness_n_per_rad" in r.output, r.output


def test_tune_start_outside_the_bounds_and_zero_workers_are_refused():
    r = CliRunner().invoke(main, ["tune", "-c", "smc", "--start", "lam=500,ki=1,eta=1,phi=1"])
    assert r.exit_code == 2 and "lam = 500 not in [0, 127]" in r.output, r.output
    for cmd in (["tune"], ["compare"]):
        r = CliRunner().invoke(main, [*cmd, "--workers", "0"])
        assert r.exit_code == 2 and "--workers" in r.output, r.output


def test_ctrl_c_while_the_command_line_imports_exits_130_without_a_traceback():
    # (the installed `wristctl` script: a Ctrl-C in its first 0.3 s lands in these imports)
    import subprocess
    import sys

    code = ("import builtins, sys\n"
            "real = builtins.__import__\n"
            "def imp(name, *a, **k):\n"
            "    if name == 'cli' and a[3:4] == (1,):\n"
            "        raise KeyboardInterrupt\n"
            "    return real(name, *a, **k)\n"
            "builtins.__import__ = imp\n"
            "from wristctl.entry import main\n"
            "main()\n")
    res = subprocess.run([sys.executable, "-c", code, "--help"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 130 and "Traceback" not in res.stderr, res.stderr
    assert res.stderr.strip() == "wristctl: interrupted while starting: nothing was done"


def test_the_console_script_goes_through_the_guarded_entry_point():
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert project["project"]["scripts"]["wristctl"] == "wristctl.entry:main"


# ---- Ctrl-C in any command: exit 130, one line (click's own is "Aborted!", exit 1) ------------------
@pytest.fixture
def sigint_restored():
    import signal

    handler = signal.getsignal(signal.SIGINT)
    yield
    signal.signal(signal.SIGINT, handler)  # (the command ignores a second Ctrl-C from its first on)


def test_ctrl_c_in_a_command_without_its_own_handling_exits_130(monkeypatch, sigint_restored):
    from wristctl import cmd_bench

    def interrupted(name):
        raise KeyboardInterrupt

    monkeypatch.setattr(cmd_bench, "_run", interrupted)
    r = CliRunner().invoke(main, ["bench", "sil"])
    assert r.exit_code == 130 and "Aborted" not in r.output, r.output
    assert r.stderr.splitlines()[-1] == "wristctl bench: interrupted"


def test_ctrl_c_at_a_prompt_exits_130(sigint_restored):
    import click

    from wristctl.cli import WristctlGroup

    @click.command("ask")
    def ask():
        try:  # what click.prompt and click.confirm do with a Ctrl-C (CliRunner replaces their input)
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise click.Abort() from None

    r = CliRunner().invoke(WristctlGroup("wristctl", commands=[ask]), ["ask"])
    assert r.exit_code == 130 and "Aborted" not in r.output, r.output
    assert r.stderr.splitlines()[-1] == "wristctl ask: interrupted"


def test_bench_text_rounds_its_floats_and_aligns_every_key(monkeypatch):
    from wristctl import cmd_bench

    figures = {"bench": "sil", "realtime_factor": 5720.475162568387, "simulated_s": 60.001000000000005, "ticks": 60001,
               "link_load_at_1mbaud_1khz_telemetry_x": 0.59}
    monkeypatch.setattr(cmd_bench, "_run", lambda name: figures)
    r = CliRunner().invoke(main, ["bench", "sil"])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()[1:]
    assert [line.split() for line in lines] == [["realtime_factor", "5720.48"], ["simulated_s", "60.001"],
                                                ["ticks", "60001"], ["link_load_at_1mbaud_1khz_telemetry_x", "0.59"]]
    assert len({line.rindex(" ") for line in lines}) == 1  # (the figures start in one column)
    r = CliRunner().invoke(main, ["bench", "sil", "--json"])
    assert json.loads(r.stdout)["realtime_factor"] == 5720.475162568387


def test_bench_text_shows_nested_figures_as_key_value_not_python_reprs(monkeypatch):
    from wristctl import cmd_bench

    figures = {"bench": "avr", "estimate_cycles": {"min": 591, "median": 1269, "max": 1323.0},
               "step_rate_levels": [{"level": 0, "ok": True}, {"level": 1, "ok": False}], "dm542": {"step_high": 0}}
    monkeypatch.setattr(cmd_bench, "_run", lambda name: figures)
    r = CliRunner().invoke(main, ["bench", "avr"])
    assert r.exit_code == 0, r.output
    assert "{" not in r.stdout and "'" not in r.stdout, r.stdout
    lines = [" ".join(line.split()) for line in r.stdout.splitlines()]
    assert "estimate_cycles min 591, median 1269, max 1323" in lines
    assert lines[lines.index("step_rate_levels:") + 1:][:2] == ["level 0, ok True", "level 1, ok False"]
