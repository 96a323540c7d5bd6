"""PSO on functions with known minima, its resumability, and the sweep runners."""
import json

import numpy as np
import pytest
from click.testing import CliRunner

from wristctl.cli import main
from wristctl.sweep import Job, Sweeper
from wristctl.tuning import pso


def rosenbrock(x):
    x = np.atleast_2d(x)
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=1)


def test_pso_finds_the_rosenbrock_minimum():
    st = pso.minimize(rosenbrock, [-2, -2], [2, 2], n_particles=30, iterations=150, seed=1)
    assert np.allclose(st.gbest_x, [1, 1], atol=2e-2)
    assert st.gbest_f < 1e-3
    assert all(b <= a for a, b in zip(st.history, st.history[1:]))  # the best never gets worse


def test_pso_respects_bounds_and_handles_failures():
    def f(x):
        out = np.sum((x - 5.0) ** 2, axis=1)  # minimum outside the box
        out[0] = np.nan  # a failed evaluation is never the best
        return out
    st = pso.minimize(f, [0, 0], [1, 1], n_particles=8, iterations=30, seed=0)
    assert np.all(st.x >= 0) and np.all(st.x <= 1)
    assert np.allclose(st.gbest_x, [1, 1], atol=1e-6)


def test_resume_is_identical_to_an_uninterrupted_run():
    full = pso.minimize(rosenbrock, [-2, -2], [2, 2], 10, 12, seed=7)
    half = pso.minimize(rosenbrock, [-2, -2], [2, 2], 10, 6, seed=7)
    restored = pso.SwarmState.from_json(json.loads(json.dumps(half.to_json())))
    resumed = pso.minimize(rosenbrock, [-2, -2], [2, 2], 10, 12, seed=7, state=restored)
    assert np.array_equal(full.gbest_x, resumed.gbest_x) and full.history == resumed.history


def _jobs():
    return [Job("ulnar-30", "smc-paper", {"p1": p1}, engine="reference", duration_s=0.5) for p1 in (20.0, 50.0, 80.0)]


def test_local_pool_equals_serial(cfg):
    serial = Sweeper(cfg, workers=1).run(_jobs())
    with Sweeper(cfg, workers=2) as sw:
        parallel = sw.run(_jobs())
    assert [r["rmse_rad"] for r in serial] == [r["rmse_rad"] for r in parallel]


def test_dask_path_with_a_local_cluster(cfg):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            got = Sweeper(cfg, scheduler=client).run(_jobs())
    serial = Sweeper(cfg, workers=1).run(_jobs())
    assert [r["rmse_rad"] for r in got] == [r["rmse_rad"] for r in serial]


def test_tune_cli_writes_a_result_that_sim_accepts(tmp_path):
    out = tmp_path / "r.json"
    res = CliRunner().invoke(main, ["tune", "--engine", "reference", "--particles", "3", "--iterations", "1",
                                    "--start", "50,1,40", "--workers", "1", "-t", "ulnar-30:duration_s=1",
                                    "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    result = json.loads(out.read_text())
    assert set(result["gains"]) == {"p1", "p2", "p3"} and result["finished"]
    res = CliRunner().invoke(main, ["sim", "--engine", "reference", "--gains", str(out), "--duration", "1",
                                    "--no-save", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["gains"]["p1"] == pytest.approx(result["gains"]["p1"])
    res = CliRunner().invoke(main, ["tune", "--bounds", "p9=0:1", "--engine", "reference"])
    assert res.exit_code != 0 and "NAME=LO:HI" in res.output


def test_tune_off_a_terminal_reports_each_generation_on_a_line(tmp_path):
    # (CliRunner's stderr is not a terminal: what a log or CI sees, where a bar shows its label only)
    res = CliRunner().invoke(main, ["tune", "--engine", "reference", "--particles", "2", "--iterations", "2",
                                    "--workers", "1", "-t", "ulnar-30:duration_s=0.3", "--out", str(tmp_path / "r.json")])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert "pso" not in lines
    for g, evaluations in ((1, 4), (2, 6)):  # (generation 0, the swarm's first look, is not a generation)
        assert any(ln.startswith(f"pso generation {g}/2: best cost ") and ln.endswith(f", {evaluations} evaluations")
                   for ln in lines), res.output


def test_tune_json_keeps_the_progress_on_stderr_and_quiet_turns_it_off(tmp_path):
    args = ["tune", "--engine", "reference", "--particles", "2", "--iterations", "1", "--workers", "1",
            "-t", "ulnar-30:duration_s=0.3", "--json"]
    res = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "a.json")])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["finished"]
    assert "tuning smc-paper" in res.stderr and "pso generation 1/1: best cost" in res.stderr, res.stderr
    res = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "b.json"), "--quiet"])
    assert res.exit_code == 0 and json.loads(res.stdout)["finished"] and res.stderr == "", res.stderr


def test_pso_from_ones_beats_the_papers_gains_on_the_firmware_engine(cfg):
    """Issue 8's acceptance at a CI-sized swarm: from (1, 1, 1) the swarm finds gains whose cost on
    ulnar-30 (fixed-point firmware logic in SIL) is no worse than the paper's (50, 1, 40)."""
    pytest.importorskip("wristctl.sil")
    from wristctl.tuning.objective import Objective, Scenario
    obj = Objective(cfg, "smc-paper", ["p1", "p2", "p3"], [Scenario("ulnar-30")], engine="firmware")
    paper = float(obj(np.array([[50.0, 1.0, 40.0]]))[0])
    st = pso.minimize(obj, [0.1, 0.1, 0.1], [200, 10, 200], n_particles=10, iterations=10, seed=0,
                      start=np.array([1.0, 1.0, 1.0]))
    assert st.gbest_f <= paper


def test_differential_evolution_method(tmp_path):
    pytest.importorskip("wristctl.sil")
    out = tmp_path / "de.json"
    res = CliRunner().invoke(main, ["tune", "--method", "de", "--particles", "6", "--iterations", "2", "--workers", "1",
                                    "--seed", "1", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    result = json.loads(out.read_text())
    assert result["method"] == "de" and result["finished"] and np.isfinite(result["cost"])
    assert 0.1 <= result["gains"]["p1"] <= 200


# ---- settings checked before anything runs; a tune that never succeeds is an error ---------------
@pytest.mark.parametrize("args, code, message", [
    (["-t", "ulnar30"], 2, "unknown trajectory 'ulnar30'; known: ulnar-30"),
    (["-t", "ulnar-30:amp_deg=80"], 1, "beyond the wrist's"),
    (["--stiffness-scale", "0"], 2, "--stiffness-scale"),
    (["--stiffness-scale", "nan"], 2, "not a finite number"),
    (["--payload", "-1"], 2, "--payload"),
    (["--chatter-weight", "-1"], 2, "--chatter-weight"),
    (["--bounds", "p1=-5:5"], 2, "smc-paper takes p1 in [0, "),
    (["--bounds", "p2=0:1"], 2, "smc-paper takes p2 in [1e-06, "),
])
def test_tune_refuses_bad_settings_before_running(tmp_path, args, code, message):
    out = tmp_path / "r.json"
    res = CliRunner().invoke(main, ["tune", "--engine", "reference", "--particles", "3", "--iterations", "1",
                                    "--workers", "1", "--out", str(out), *args])
    assert res.exit_code == code, res.output
    assert message in res.output and "result:" not in res.output
    assert not out.exists()


def test_tune_whose_every_evaluation_fails_is_an_error(tmp_path):
    pytest.importorskip("wristctl.sil")
    out = tmp_path / "r.json"
    # p2 below 0.125 does not fit the firmware's K<10> format: every run is refused
    args = ["tune", "--particles", "3", "--iterations", "1", "--workers", "1", "--bounds", "p2=0.01:0.1"]
    res = CliRunner().invoke(main, [*args, "--out", str(out)])
    assert res.exit_code == 1, res.output
    assert "every evaluation failed" in res.output and "fewer than 8 significant bits" in res.output
    assert f"{out} holds no usable gains" in res.output and "result:" not in res.output
    result = json.loads(out.read_text())  # the state is kept (it resumes) but offers no gains
    assert result["gains"] is None and result["cost"] is None
    res = CliRunner().invoke(main, ["tune", "--resume", str(out), "--iterations", "2", "--workers", "1", "--json"])
    assert res.exit_code == 1 and "every evaluation failed" in res.output, res.output


def _small_result(tmp_path):
    out = tmp_path / "r.json"
    res = CliRunner().invoke(main, ["tune", "--engine", "reference", "--particles", "3", "--iterations", "1",
                                    "--workers", "1", "-t", "ulnar-30:duration_s=0.5", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    return out


def test_resume_refuses_options_that_differ_from_its_file(tmp_path):
    out = _small_result(tmp_path)
    for args, flag in ((["-c", "pid"], "--controller"), (["--method", "de"], "--method"),
                       (["--engine", "firmware"], "--engine"), (["--bounds", "p1=1:2"], "--bounds")):
        res = CliRunner().invoke(main, ["tune", "--resume", str(out), *args])
        assert res.exit_code == 2, res.output
        assert flag in res.output and "differ" in res.output
    # the same settings again are no conflict
    first = json.loads(out.read_text())
    res = CliRunner().invoke(main, ["tune", "--resume", str(out), "-c", "smc-paper", "--engine", "reference",
                                    "--iterations", "2", "--workers", "1", "--json"])
    assert res.exit_code == 0, res.output
    again = json.loads(res.stdout)
    assert again["settings"]["iterations"] == 2
    # the counts carry on: one more generation of 3 particles on top of the first session's
    assert again["evaluations"] == first["evaluations"] + 3 and again["elapsed_s"] > first["elapsed_s"]


@pytest.mark.parametrize("text", ["not json\n", "[1, 2]", '{"controller": "smc-paper", "gains": {"p1": 1}}'])
def test_resume_of_a_file_that_is_not_a_result_is_a_clear_error(tmp_path, text):
    f = tmp_path / "regular.txt"
    f.write_text(text)
    res = CliRunner().invoke(main, ["tune", "--resume", str(f)])
    assert res.exit_code == 1 and isinstance(res.exception, SystemExit), res.output
    assert str(f) in res.output and "Traceback" not in res.output


@pytest.mark.parametrize("result, why", [
    ({"method": "de", "controller": "smc-paper", "gains": {"p1": 1}, "settings": {}},
     "(a --method de result: differential evolution does not resume; tune again, with --overwrite to replace it)"),
    ({"method": "pso", "controller": "smc-paper", "gains": {"p1": 1}, "settings": {}},
     "(it has gains but no swarm: tune --json's output, not its --out file?)"),
])
def test_resume_of_a_result_it_cannot_carry_on_says_why(tmp_path, result, why):
    f = tmp_path / "result.json"
    f.write_text(json.dumps(result))
    res = CliRunner().invoke(main, ["tune", "--resume", str(f)])
    assert res.exit_code == 1 and res.output == f"Error: {f}: not a resumable PSO result {why}\n", res.output



def test_resume_carries_on_with_the_files_config_and_refuses_what_cannot_carry_on(tmp_path):
    from wristctl.config import load_config

    src = open(load_config().source).read()
    other = tmp_path / "stiffer.toml"
    other.write_text(src.replace("stiffness_n_per_rad = 0.615", "stiffness_n_per_rad = 0.9"))
    out = tmp_path / "c.json"
    args = ["tune", "--engine", "reference", "--particles", "3", "--workers", "1", "-t", "ulnar-30:duration_s=0.5"]
    assert CliRunner().invoke(main, [*args, "--iterations", "1", "--config", str(other), "--out", str(out)]).exit_code == 0
    copy = tmp_path / "copy.json"
    copy.write_text(out.read_text())
    # without --config: the file's own config (the swarm has only seen that plant), the same as with it
    a = CliRunner().invoke(main, ["tune", "--resume", str(out), "--iterations", "2", "--workers", "1", "--json"])
    b = CliRunner().invoke(main, ["tune", "--resume", str(copy), "--iterations", "2", "--workers", "1", "--json",
                                  "--config", str(other)])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    ra, rb = (json.loads(r.stdout) for r in (a, b))
    assert ra["cost"] == rb["cost"] and ra["gains"] == rb["gains"]
    # another config, fewer generations than done, a damaged swarm: refused before anything runs
    r = CliRunner().invoke(main, ["tune", "--resume", str(out), "--iterations", "3", "--config", "prisma-wrist"])
    assert r.exit_code == 2 and "--config (the file was tuned with config hash" in r.output, r.output
    r = CliRunner().invoke(main, ["tune", "--resume", str(out), "--iterations", "2"])
    assert r.exit_code == 2 and "is at generation 2 already" in r.output, r.output
    other.write_text(src)  # (the recorded config changed since)
    r = CliRunner().invoke(main, ["tune", "--resume", str(out), "--iterations", "3"])
    assert r.exit_code == 1 and "pass the config it was tuned with" in r.output, r.output
    bad = json.loads(copy.read_text())
    bad["state"]["x"] = bad["state"]["x"][:2]
    copy.write_text(json.dumps(bad))
    r = CliRunner().invoke(main, ["tune", "--resume", str(copy), "--iterations", "5", "--config", "prisma-wrist"])
    assert r.exit_code != 0 and "Traceback" not in r.output
    r = CliRunner().invoke(main, ["tune", "--resume", str(copy), "--iterations", "5"])
    assert r.exit_code == 1 and "does not match its settings" in r.output, r.output


def test_tune_refuses_to_replace_an_earlier_result_unless_told(tmp_path):
    out = _small_result(tmp_path)
    before = out.read_text()
    args = ["tune", "--engine", "reference", "--particles", "2", "--iterations", "1", "--workers", "1",
            "-t", "ulnar-30:duration_s=0.3", "--out", str(out)]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2, res.output
    assert str(out) in res.output and "--resume" in res.output and "--overwrite" in res.output
    assert out.read_text() == before and "Traceback" not in res.output
    res = CliRunner().invoke(main, [*args, "--overwrite", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(out.read_text())["settings"]["particles"] == 2
