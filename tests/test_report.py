"""`wristctl report`: pages per run, the comparison, partial runs, and a headless-browser check
that the plots actually render."""
import json
import re
import shutil
import subprocess

import pytest
from click.testing import CliRunner

from wristctl.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _sim(tmp_path, name, *args):
    res = CliRunner().invoke(main, ["sim", "--engine", "reference", "--duration", "2", "--out", str(tmp_path), "--name", name, *args])
    assert res.exit_code == 0, res.output
    return tmp_path / name


def _rendered_plots(page, tmp_path):
    out = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'chromium-profile'}", "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120)
    m = re.search(r'data-plots-rendered="(\d+)"', out.stdout)
    assert m, f"the page's load script did not run: {out.stderr[-500:]}"
    return int(m.group(1))


@pytest.fixture
def two_runs(tmp_path):
    return _sim(tmp_path, "a"), _sim(tmp_path, "b", "--controller", "pid")


def test_report_two_runs_gives_pages_and_a_comparison(two_runs, tmp_path):
    a, b = two_runs
    res = CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert (a / "report.html").is_file() and (b / "report.html").is_file()
    page = (tmp_path / "cmp" / "comparison.html").read_text()
    assert "GVSC (paper)" in page and a.name in page and b.name in page
    assert page.count("data:image/png;base64,") == 3  # overlays embedded: no server, no side files


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (scripts/setup.sh installs it)")
def test_pages_render_in_headless_chromium(two_runs, tmp_path):
    a, b = two_runs
    CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(tmp_path / "cmp")])
    assert _rendered_plots(a / "report.html", tmp_path) == 4
    assert _rendered_plots(tmp_path / "cmp" / "comparison.html", tmp_path) == 3


def test_a_run_cut_short_is_reported_from_what_it_has(tmp_path):
    a = _sim(tmp_path, "cut")
    (a / "metrics.json").unlink()
    meta = json.loads((a / "meta.json").read_text())
    meta["status"] = "running"  # what a killed run leaves behind
    (a / "meta.json").write_text(json.dumps(meta))
    lines = (a / "timeseries.csv").read_text().splitlines()
    (a / "timeseries.csv").write_text("\n".join(lines[:1001]) + "\n" + lines[1001][:7])  # 1 s and a torn line
    res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.splitlines()[0])
    assert out["status"] == "running" and out["computed_from_partial_run"] is True
    assert "did not end normally" in (a / "report.html").read_text()


def test_not_a_run_folder(tmp_path):
    res = CliRunner().invoke(main, ["report", str(tmp_path)])
    assert res.exit_code != 0 and "not a run folder" in res.output


def test_a_cut_run_is_measured_over_its_trajectory_duration(tmp_path):
    """A device run also records its stop after the trajectory's end (meta duration_s): a run cut
    short before its metrics were written is measured over [0, duration] as the finished run is."""
    import numpy as np

    from wristctl import metrics as metrics_mod
    from wristctl.runs import read_timeseries

    a = _sim(tmp_path, "cut")
    (a / "metrics.json").unlink()
    meta = json.loads((a / "meta.json").read_text())
    meta["duration_s"] = 1.0
    (a / "meta.json").write_text(json.dumps(meta))
    res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.splitlines()[0])
    s = read_timeseries(a)

    def rmse(keep):
        pair = lambda base, unit: np.column_stack([s[f"{base}_u_{unit}"], s[f"{base}_f_{unit}"]])[keep]  # noqa: E731
        return metrics_mod.compute(s["t_s"][keep], pair("theta", "rad"), pair("ref", "rad"), pair("u", "n"))["rmse_rad"]

    assert out["rmse_rad"] == pytest.approx(rmse(s["t_s"] <= 1.0 + 1e-9), rel=1e-12)
    assert out["rmse_rad"] != pytest.approx(rmse(s["t_s"] <= 2.0), rel=1e-3)  # (the whole run's differs)
