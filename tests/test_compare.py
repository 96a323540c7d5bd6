"""`wristctl compare`: the Table 2 layout with the paper's rows, JSON, Monte Carlo, chart."""
import json

from click.testing import CliRunner

from wristctl.cli import main


def test_compare_json_has_our_rows_beside_the_papers(tmp_path):
    chart = tmp_path / "c.png"
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "smc-paper", "-c", "pid",
                                    "-b", "ulnar-30:duration_s=2", "--condition", "nominal",
                                    "--condition", "springs 30% softer", "--workers", "1", "--json",
                                    "--chart", str(chart)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert {"GVSC (paper)", "PID (paper)", "SMC (paper, simulation)"} <= set(out["paper_table_2"])
    rows = {(r["condition"], r["controller"]): r for r in out["rows"]}
    assert set(rows) == {("nominal", "smc-paper"), ("nominal", "pid"), ("springs 30% softer", "smc-paper"),
                         ("springs 30% softer", "pid")}
    for r in rows.values():
        assert 0 < r["rmse_rad"] < 0.1 and r["failed_runs"] == 0
    # the paper's SMC law leaves an offset proportional to the spring force: softer springs, less offset
    assert rows[("springs 30% softer", "smc-paper")]["steady_state_error_rad"] < rows[("nominal", "smc-paper")]["steady_state_error_rad"]
    assert chart.stat().st_size > 1000


def test_monte_carlo_reports_mean_and_p95():
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "smc-paper", "-b", "ulnar-30:duration_s=1",
                                    "--condition", "nominal", "--monte-carlo", "3", "--workers", "1", "--json"])
    assert res.exit_code == 0, res.output
    row = json.loads(res.output)["rows"][0]
    assert row["draws"] == 3 and row["p95"]["rmse_rad"] >= row["rmse_rad"] * 0.999


def test_table_output():
    res = CliRunner().invoke(main, ["compare", "--engine", "reference", "-c", "pid", "-b", "ulnar-30:duration_s=1",
                                    "--condition", "nominal", "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "SMC (paper, simulation)" in res.output and "RMSE (rad)" in res.output
