"""`wristctl sim` end to end: the acceptance figures, the JSON keys, the run folder."""
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from wristctl.cli import main
from wristctl.metrics import PAPER_SMC_SIMULATION
from wristctl.runs import read_timeseries

KEYS = {"rmse_rad", "settling_time_s", "steady_state_error_rad", "overshoot_rad", "chattering", "peak_force_n"}


def _sim(*args):
    res = CliRunner().invoke(main, ["sim", *args], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res.output


def test_paper_smc_reproduces_the_paper_within_30_percent(tmp_path):
    out = json.loads(_sim("--trajectory", "ulnar-30", "--controller", "smc-paper", "--engine", "reference",
                          "--json", "--out", str(tmp_path), "--name", "r1"))
    assert KEYS <= set(out)
    for key, paper in PAPER_SMC_SIMULATION.items():
        assert out[key] == pytest.approx(paper, rel=0.30), key
    folder = tmp_path / "r1"
    for name in ("timeseries.csv", "meta.json", "metrics.json", "angle.png", "error_time.png", "error_angle.png", "force.png"):
        assert (folder / name).is_file(), name
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["status"] == "ok" and meta["config_hash"] == out["config_hash"]
    series = read_timeseries(folder)
    assert len(series["t_s"]) == 6001 and series["theta_u_rad"][-1] > 0.5


def test_table_output_and_pid(tmp_path):
    text = _sim("--engine", "reference", "--controller", "pid", "--out", str(tmp_path))
    assert "RMSE (rad)" in text and "paper SMC (sim)" in text and "run folder:" in text


def test_bad_input_is_a_clear_error(tmp_path):
    runner = CliRunner()
    # a refusal (the wrist's range, a missing config): 1; a bad value of an option: 2, as click's own checks
    res = runner.invoke(main, ["sim", "--engine", "reference", "--trajectory", "ulnar-30:amp_deg=70", "--no-save"])
    assert res.exit_code == 1 and "beyond the wrist's +-50 deg range" in res.output
    res = runner.invoke(main, ["sim", "--engine", "reference", "--config", str(tmp_path / "x.toml"), "--no-save"])
    assert res.exit_code == 1 and "not found" in res.output
    for args, message in ((["--gains", "p1"], "NAME=NUMBER"), (["--gains", "kp=3"], "has no gain"),
                          (["--gains", "lam=1e9"], "out of range"),
                          (["--trajectory", "ulnar30"], "'--trajectory': unknown trajectory 'ulnar30'"),
                          (["--trajectory", "sine:freq_hz=50"], "'--trajectory': trajectory 'sine': freq_hz"),
                          (["--trajectory", "ulnar-30:duration_s=-1"], "'--trajectory': duration -1.0 s"),
                          (["--duration", "-1"], "'--duration'")):
        res = runner.invoke(main, ["sim", "--engine", "reference", *args, "--no-save"])
        assert res.exit_code == 2 and message in res.output, (args, res.output)


def test_help_has_examples():
    res = CliRunner().invoke(main, ["sim", "--help"])
    assert "Examples:" in res.output and "--stiffness-scale" in res.output


def test_the_demo_command_writes_its_run_folder(tmp_path):
    """`make demo` is `wristctl sim` on its defaults: the firmware engine, saving a run folder."""
    text = _sim("--out", str(tmp_path), "--name", "demo")
    assert "engine firmware" in text and "run folder:" in text
    meta = json.loads((tmp_path / "demo" / "meta.json").read_text())
    assert meta["status"] == "ok" and meta["engine"] == "firmware" and meta["controller"] == "smc"
    assert (tmp_path / "demo" / "angle.png").is_file()


def test_a_run_beyond_the_angle_limit_says_so(tmp_path):
    """The SIL runs the controller without the device's safety: a run a device would fault on
    (2 kg at the tip: the wrist sags past 50 deg) is not reported "ok"."""
    r = CliRunner().invoke(main, ["sim", "--payload", "2", "--json", "--out", str(tmp_path), "--name", "heavy"])
    out = json.loads(r.stdout)  # (everything written and printed, then exit 1: the run failed, as `run`'s fault)
    assert r.exit_code == 1 and out["status"].startswith("beyond the angle limit"), r.output
    assert "wristctl sim: warning: beyond the angle limit" in r.stderr
    assert json.loads((tmp_path / "heavy" / "meta.json").read_text())["status"] == out["status"]
    r = CliRunner().invoke(main, ["sim", "--payload", "2", "--no-save"])
    assert r.exit_code == 1 and "RMSE (rad)" in r.stdout and "Traceback" not in r.output, r.output
    ok = json.loads(CliRunner().invoke(main, ["sim", "--json", "--no-save"]).output.strip().splitlines()[-1])
    assert ok["status"] == "ok"


@pytest.mark.parametrize("trajectory, axes", [("circle", {"ulnar/radial", "flexion/extension"}), ("ulnar-30", set())])
def test_the_figures_show_every_axis_the_reference_moves(tmp_path, monkeypatch, trajectory, axes):
    import matplotlib.axes

    labels = []
    plot = matplotlib.axes.Axes.plot

    def recording_plot(self, *args, **kw):
        labels.append(kw.get("label") or "")
        return plot(self, *args, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", recording_plot)
    res = CliRunner().invoke(main, ["sim", "-t", trajectory, "--out", str(tmp_path), "--name", "r"])
    assert res.exit_code == 0, res.output
    named = {n for n in ("ulnar/radial", "flexion/extension") if any(n in label for label in labels)}
    assert named == axes, labels  # (one axis: the paper's own labels, no axis names)
    assert ("desired (theta_b), flexion/extension" in labels) == bool(axes)


# ---- Ctrl-C: exit 130 and one line saying what was written -------------------------------------------
@pytest.fixture
def sigint_restored():
    import signal

    handler = signal.getsignal(signal.SIGINT)
    yield
    signal.signal(signal.SIGINT, handler)  # (the command ignores a second Ctrl-C from its first on)


def _interrupt_in(monkeypatch, module, name):
    def interrupted(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(module, name, interrupted)


def test_ctrl_c_during_the_simulation_says_nothing_was_written(tmp_path, monkeypatch, sigint_restored):
    from wristctl import cmd_sim

    _interrupt_in(monkeypatch, cmd_sim, "simulate")
    r = CliRunner().invoke(main, ["sim", "--out", str(tmp_path)])
    assert r.exit_code == 130 and "Aborted" not in r.output, r.output
    assert r.stderr.strip() == "wristctl sim: interrupted: nothing was written" and list(tmp_path.iterdir()) == []


def test_ctrl_c_while_the_run_folder_is_written_names_it(tmp_path, monkeypatch, sigint_restored):
    from wristctl import plots

    _interrupt_in(monkeypatch, plots, "paper_figures")  # (after the time series, before the figures)
    r = CliRunner().invoke(main, ["sim", "-t", "ulnar-30:duration_s=0.5", "--out", str(tmp_path), "--name", "cut"])
    assert r.exit_code == 130 and "Aborted" not in r.output, r.output
    assert r.stderr.strip() == f"wristctl sim: interrupted: {tmp_path / 'cut'} is incomplete (it was being written)"


def test_a_settling_time_that_is_a_tracking_figure_says_so():
    """`--duration 3` cuts ulnar-30 while its reference still rises: its settling time is the
    tracking band's (0.05 s here, against 1.96 s for the whole step), and the output says so."""
    cut = json.loads(_sim("--engine", "reference", "--duration", "3", "--json", "--no-save"))
    whole = json.loads(_sim("--engine", "reference", "--json", "--no-save"))
    assert (cut["settling_kind"], cut["steady_state_kind"]) == ("tracking", "tracking")
    assert (whole["settling_kind"], whole["steady_state_kind"]) == ("rest", "rest")
    assert list(cut).index("settling_kind") == list(cut).index("settling_time_s") + 1
    assert cut["chattering_sample_ms"] == whole["chattering_sample_ms"] == 1.0
    table = _sim("--engine", "reference", "--duration", "3", "--no-save")
    assert "settling time (tracking band) (s)" in table and "steady-state error (tracking, last 0.5 s) (rad)" in table
    assert "chattering at 1 ms (N/s)" in table
    table = _sim("--engine", "reference", "--no-save")
    assert "settling time (s)" in table and "tracking" not in table


def test_a_full_disk_is_one_line_not_an_ok_run(tmp_path, monkeypatch):
    import csv

    from wristctl import cmd_sim
    from wristctl.runs import RunRecorder

    class Full(RunRecorder):  # (the header fits, then the disk is full: said when the rows are flushed, at the end)
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._fh.close()
            self._fh = open("/dev/full", "w", newline="", buffering=1 << 22)
            self._csv = csv.writer(self._fh)

    monkeypatch.setattr(cmd_sim, "RunRecorder", Full)
    r = CliRunner().invoke(main, ["sim", "-t", "ulnar-30:duration_s=0.5", "--out", str(tmp_path), "--name", "s"])
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert f"--out {tmp_path}: cannot write the run folder {tmp_path / 's'}: No space left on device" in r.output


def test_the_first_line_names_a_copied_config_by_its_file(tmp_path):
    from wristctl.config import builtin_config_path

    mine = tmp_path / "my-wrist.toml"
    mine.write_text(builtin_config_path("prisma-wrist").read_text().replace("damping_n_s_per_rad = 0.105",
                                                                              "damping_n_s_per_rad = 0.2"))
    first = _sim("--engine", "reference", "--duration", "0.5", "--no-save", "--config", str(mine)).splitlines()[0]
    assert f"config prisma-wrist ({mine}), hash " in first
    assert "config prisma-wrist, hash " in _sim("--engine", "reference", "--duration", "0.5", "--no-save")


def test_the_first_line_gives_the_gains_that_override_the_configs():
    first = _sim("-c", "smc-paper", "--gains", "p1=60,p3=45", "--engine", "reference", "--duration", "0.5",
                 "--no-save").splitlines()[0]
    assert "controller smc-paper" in first and first.endswith(", gains p1 = 60, p3 = 45")
    assert "gains" not in _sim("--engine", "reference", "--duration", "0.5", "--no-save").splitlines()[0]


def test_a_run_that_never_settles_says_so_in_sim_and_report(tmp_path):
    text = _sim("--engine", "reference", "--payload", "0.5", "--duration", "2", "--out", str(tmp_path), "--name", "heavy")
    assert [line.split()[-1] for line in text.splitlines() if line.startswith("settling time")] == ["settled"]
    assert "not settled" in text
    res = CliRunner().invoke(main, ["report", str(tmp_path / "heavy")])
    assert res.exit_code == 0 and ", not settled, sse " in res.stdout, res.output
    assert "<td>not settled</td>" in (tmp_path / "heavy" / "report.html").read_text()


def test_json_names_the_camera_and_gives_its_model_in_one_shape(tmp_path):
    # "camera" is --camera's name whatever was changed; "camera_model" the camera the firmware engine ran
    runner = CliRunner()
    shapes = {}
    for args in ([], ["--camera", "realistic"], ["--camera", "realistic", "--camera-rate", "30"]):
        res = runner.invoke(main, ["sim", "-t", "ulnar-30:duration_s=0.3", *args, "--json", "--out", str(tmp_path)])
        assert res.exit_code == 0, res.output
        out = json.loads(res.stdout)
        meta = json.loads((Path(out["run_folder"]) / "meta.json").read_text())
        assert meta["camera"] == out["camera"] and meta["camera_model"] == out["camera_model"]
        shapes[tuple(args)] = (out["camera"], out["camera_model"])
    assert shapes[()][0] == "ideal" and shapes[()][1]["kind"] == "ideal" and shapes[()][1]["latency_s"] == 0
    assert shapes[("--camera", "realistic")][0] == "realistic" and shapes[("--camera", "realistic")][1]["rate_hz"] == 60
    assert shapes[("--camera", "realistic")][1]["kind"] == "realistic"
    assert shapes[("--camera", "realistic", "--camera-rate", "30")] == ("realistic", {**shapes[("--camera", "realistic")][1],
                                                                                       "rate_hz": 30.0})


def test_gains_tuned_on_another_config_are_a_warning(tmp_path):
    from wristctl.config import load_config

    own = load_config(None).hash
    runner = CliRunner()
    for tuned_on, warned in (("0" * 64, True), (own, False)):
        f = tmp_path / "tune-smc.json"
        f.write_text(json.dumps({"controller": "smc", "gains": {"lam": 28.0},
                                 "settings": {"config_hash": tuned_on, "config": "/lab/other-wrist.toml"}}))
        res = runner.invoke(main, ["sim", "-t", "ulnar-30:duration_s=0.2", "--gains", str(f), "--no-save"])
        assert res.exit_code == 0, res.output
        said = f"{f} was tuned on /lab/other-wrist.toml (hash 00000000), not on prisma-wrist" in res.stderr
        assert said == warned, res.stderr
        res = runner.invoke(main, ["compare", "-c", "smc", "-b", "ulnar-30:duration_s=0.2", "--condition", "nominal",
                                   "--workers", "1", "--gains", str(f), "--json", "--quiet"])
        assert res.exit_code == 0, res.output
        assert ("was tuned on /lab/other-wrist.toml" in res.stderr) == warned, res.stderr
