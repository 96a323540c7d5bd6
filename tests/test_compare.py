"""`wristctl compare`: the Table 2 layout with the paper's rows, JSON, Monte Carlo, chart."""
import json
import math

import pytest
from click.testing import CliRunner

from wristctl.cli import main
from wristctl.sweep import Sweeper


def test_compare_json_has_our_rows_beside_the_papers(tmp_path):
    chart = tmp_path / "new" / "c.png"  # its folder is made
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "smc-paper", "-c", "pid",
                                    "-b", "ulnar-30:duration_s=2", "--condition", "nominal",
                                    "--condition", "springs 30% softer", "--workers", "1", "--json",
                                    "--chart", str(chart)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert {"GVSC (paper)", "PID (paper)", "SMC (paper, simulation)"} <= set(out["paper_table_2"])
    rows = {(r["condition"], r["controller"]): r for r in out["rows"]}
    assert set(rows) == {("nominal", "smc-paper"), ("nominal", "pid"), ("springs 30% softer", "smc-paper"),
                         ("springs 30% softer", "pid")}
    from wristctl.metrics import KEYS

    for r in rows.values():
        assert 0 < r["rmse_rad"] < 0.1 and r["failed_runs"] == 0
        assert set(KEYS) <= set(r), set(KEYS) - set(r)  # (every metric of sim --json, overshoot too)
    # the paper's SMC law leaves an offset proportional to the spring force: softer springs, less offset
    assert rows[("springs 30% softer", "smc-paper")]["steady_state_error_rad"] < rows[("nominal", "smc-paper")]["steady_state_error_rad"]
    assert chart.stat().st_size > 1000


def test_monte_carlo_reports_mean_and_p95():
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "smc-paper", "-b", "ulnar-30:duration_s=1",
                                    "--condition", "nominal", "--monte-carlo", "3", "--workers", "1", "--json"])
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)["rows"][0]
    assert row["draws"] == 3 and row["p95"]["rmse_rad"] >= row["rmse_rad"] * 0.999


def test_table_output():
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "pid", "-b", "ulnar-30:duration_s=1",
                                    "--condition", "nominal", "--workers", "1"])
    assert res.exit_code == 0, res.output
    # (the paper's rows only beside its benchmark as it is: this is a 1 s cut of it)
    assert "SMC (paper, simulation)" not in res.output and "RMSE (rad)" in res.output
    res = CliRunner().invoke(main, ["compare", "-c", "pid", "-b", "ulnar-30", "--condition", "nominal", "--workers", "1"])
    assert res.exit_code == 0 and "SMC (paper, simulation)" in res.output, res.output


def test_compare_off_a_terminal_reports_its_progress_in_tenths():
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "pid", "-c", "smc",
                                    "-b", "ulnar-30:duration_s=0.3", "--condition", "nominal", "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "compare: 1/2 runs" in res.output and "compare: 2/2 runs" in res.output


@pytest.mark.parametrize("workers", [1, 2])
def test_sweeper_reports_progress_up_to_every_run(cfg, workers):
    from wristctl.sweep import Job

    jobs = [Job("ulnar-30", "pid", {}, engine="reference", duration_s=0.2) for _ in range(5)]
    seen = []
    with Sweeper(cfg, workers=workers) as sw:
        out = sw.run(jobs, lambda done, total: seen.append((done, total)))
    assert len(out) == 5 and seen[-1] == (5, 5) and seen == sorted(seen) and all(t == 5 for _, t in seen)


@pytest.mark.parametrize("spec, code, message", [  # (a bad spec is a usage error; the wrist's refusal a failure)
    ("ulnar30", 2, "unknown trajectory 'ulnar30'; known: ulnar-30"),
    ("sine:freq_hz=x", 2, "is not a number"),
    ("ulnar-30:amp_deg=80", 1, "beyond the wrist's"),
])
def test_a_bad_benchmark_is_refused_before_anything_runs(spec, code, message):
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "pid", "-b", "ulnar-30:duration_s=1",
                                    "-b", spec, "--condition", "nominal", "--workers", "1"])
    assert res.exit_code == code, res.output
    assert message in res.output and "runs" not in res.output and "RMSE" not in res.output


def test_json_is_strict_and_na_by_design_is_not_a_failure():
    # mpc is host-only: it has no camera model, so its camera rows are n/a (it is not run)
    res = CliRunner().invoke(main, ["compare", "-c", "mpc", "-b", "ulnar-30:duration_s=1", "--condition", "nominal",
                                    "--condition", "camera 30 Hz, 60 ms", "--workers", "1", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    rows = {r["condition"]: r for r in out["rows"]}
    assert rows["nominal"]["rmse_rad"] > 0 and "not_applicable" not in rows["nominal"]
    cam = rows["camera 30 Hz, 60 ms"]
    assert cam["rmse_rad"] is None and cam["failed_runs"] == 0 and "no camera model" in cam["not_applicable"]


def test_a_gains_file_that_is_not_a_tune_result_is_a_clear_error(tmp_path):
    for text, message in (('{"rmse_rad": 0.01}', "not a tune result"), ("rmse 0.01", "not a JSON file"),
                          ('{"controller": "pid", "gains": {"zz": 1}}', "has no gain(s) zz")):
        f = tmp_path / "metrics.json"
        f.write_text(text)
        res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "pid", "-b", "ulnar-30:duration_s=1",
                                        "--condition", "nominal", "--workers", "1", "--gains", str(f)])
        assert res.exit_code == 2, res.output
        assert message in res.output and isinstance(res.exception, SystemExit)


def test_an_unreachable_scheduler_is_a_clear_error(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(Sweeper, "CONNECT_TIMEOUT_S", 1)
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "pid", "-b", "ulnar-30:duration_s=1",
                                    "--condition", "nominal", "--scheduler", "tcp://127.0.0.1:1"])
    assert res.exit_code == 1, res.output
    assert "cannot reach the Dask scheduler tcp://127.0.0.1:1" in res.output and isinstance(res.exception, SystemExit)


def test_monte_carlo_prints_the_95th_percentile_too():
    r = CliRunner().invoke(main, ["compare", "-b", "ulnar-30", "-c", "smc", "--condition", "nominal", "--monte-carlo", "2"])
    assert r.exit_code == 0 and "(mean over draws)" in r.output and "(95th percentile over draws)" in r.output, r.output
    r = CliRunner().invoke(main, ["compare", "-b", "ulnar-30", "-c", "smc", "--condition", "nominal", "--monte-carlo", "2",
                                  "--json"])
    row = json.loads(r.stdout)["rows"][0]
    assert "failed_runs" in row and "failed_runs" not in row["p95"] and row["draws"] == 2


def test_json_keeps_the_progress_on_stderr_and_quiet_turns_it_off():
    # (CliRunner's stderr is not a terminal: progress comes as lines)
    args = ["compare", "--engine", "reference", "-c", "pid", "-b", "ulnar-30:duration_s=0.5", "--condition", "nominal",
            "--workers", "1", "--json"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["rows"][0]["controller"] == "pid"
    assert "= 1 runs" in res.stderr and "compare: 1/1 runs" in res.stderr, res.stderr
    res = CliRunner().invoke(main, [*args, "--quiet"])
    assert res.exit_code == 0 and json.loads(res.stdout)["rows"] and res.stderr == "", res.stderr


def test_gains_for_a_controller_not_compared_are_warned_about(tmp_path):
    f = tmp_path / "tune-pid.json"
    f.write_text(json.dumps({"controller": "pid", "gains": {"kp": 20.0}}))
    args = ["compare", "--engine", "reference", "-b", "ulnar-30:duration_s=0.5", "--condition", "nominal",
            "--workers", "1", "--json", "--quiet", "--gains", str(f)]
    res = CliRunner().invoke(main, [*args, "-c", "smc-paper"])
    assert res.exit_code == 0, res.output
    assert res.stderr == f"wristctl compare: warning: --gains {f} is for pid, which this comparison does not run " \
                         "(add -c pid): not used\n"
    res = CliRunner().invoke(main, [*args, "-c", "pid"])
    assert res.exit_code == 0 and res.stderr == "", res.stderr


def test_rows_say_what_their_figures_are_and_mixed_chattering_intervals_are_warned(monkeypatch):
    from wristctl import sweep

    args = ["compare", "--engine", "reference", "-c", "pid", "-c", "smc", "-b", "ulnar-30:duration_s=3",
            "-b", "ulnar-30", "--condition", "nominal", "--workers", "1"]
    res = CliRunner().invoke(main, [*args, "--json"])
    assert res.exit_code == 0, res.output
    rows = {(r["controller"], r["benchmark"]): r for r in json.loads(res.stdout)["rows"]}
    for c in ("pid", "smc"):
        assert rows[(c, "ulnar-30:duration_s=3")]["settling_kind"] == "tracking"
        assert rows[(c, "ulnar-30")]["settling_kind"] == "rest"
        assert rows[(c, "ulnar-30")]["chattering_sample_ms"] == 1.0
    table = CliRunner().invoke(main, args)
    assert table.exit_code == 0 and "* tracking: the reference still moves at the end" in table.output
    assert "chatter and chat>50Hz taken at 1 ms samples" in table.output and "warning" not in table.output

    real = sweep.run_job

    def coarse_smc(cfg, job):  # as if smc's runs had been recorded every 2nd tick
        r = real(cfg, job)
        return {**r, "chattering_sample_ms": 2.0} if job.controller == "smc" else r

    monkeypatch.setattr(sweep, "run_job", coarse_smc)
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    assert "compare: warning: the runs' chattering was taken at different sample intervals (1, 2 ms)" in res.output


def test_the_table_tells_a_run_that_never_settled_from_a_row_not_run_and_gives_every_unit():
    from wristctl.cmd_compare import COLUMNS, _table

    ran = {"rmse_rad": 0.0124, "settling_time_s": math.nan, "steady_state_error_rad": 0.0077, "chattering": 201.0,
           "chattering_hf": 190.0, "peak_force_n": 3.5}
    not_run = {c: math.nan for c in COLUMNS}
    head, _, never, na = _table([("smc-sgn", ran), ("mpc (host-only)", not_run)]).splitlines()[:4]
    assert "chat>50Hz (N/s)" in head
    assert never.split()[1:3] == ["0.0124", "not"] and "not settled" in never
    assert na.split()[2:] == ["n/a"] * len(COLUMNS)


def test_a_monte_carlo_chart_says_its_bars_are_means_over_the_draws(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    titles = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **kw: titles.append(fig._suptitle.get_text()))
    for draws in ("3", "0"):
        res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "smc-paper", "-b",
                                        "ulnar-30:duration_s=1", "--condition", "nominal", "--monte-carlo", draws,
                                        "--workers", "1", "-q", "--chart", str(tmp_path / "c.png")])
        assert res.exit_code == 0, res.output
    assert "ulnar-30:duration_s=1, mean over 3 plant draws (lower" in titles[0]
    assert "mean" not in titles[1]
