"""`wristctl report` of `wristctl run` folders (the virtual device): the recompute reproduces the
run's metrics, a cut series is flagged, and a run folder gets wristctl sim's plots."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from wristctl.cli import main
from wristctl.plots import FIGURES
from wristctl.report import series_metrics, write_run_plots
from wristctl.runs import read_timeseries

pytest.importorskip("serial")
from wristctl.device_run import COLUMNS, DeviceRun, run_metrics  # noqa: E402

# Real time against a twin paced by the wall clock (see tests/test_run_device.py)
pytestmark = pytest.mark.flaky(reruns=1, reruns_delay=1)


@pytest.fixture(scope="module")
def device_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    r = CliRunner().invoke(main, ["run", "--port", "sim", "--duration", "2", "--yes", "--no-progress", "--json",
                                  "--out", str(root), "--name", "dev"])
    assert r.exit_code == 0, r.output
    return root / "dev"


def _copy(folder, tmp_path, name):
    return shutil.copytree(folder, tmp_path / name)


def _report_json(folder):
    res = CliRunner().invoke(main, ["report", str(folder), "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout.splitlines()[0])


def test_recomputing_a_device_run_reproduces_its_metrics(device_run, tmp_path):
    a = _copy(device_run, tmp_path, "a")
    written = json.loads((a / "metrics.json").read_text())
    (a / "metrics.json").unlink()
    out = _report_json(a)
    assert out["recomputed"] is True and "computed_from_partial_run" not in out
    for key, v in written.items():  # (settling_kind, steady_state_kind: words)
        assert out[key] == (v if isinstance(v, str) else pytest.approx(v, rel=1e-12, nan_ok=True)), key


def test_series_metrics_are_run_metrics(device_run):
    """The shared function gives what wristctl run computes, also with the true angle missing in
    a few rows (interpolated) or in most (the estimate)."""
    s = read_timeseries(device_run)
    rows = np.column_stack([s[c] for c in COLUMNS])
    for missing in (0.02, 0.5):
        r = rows.copy()
        r[np.random.default_rng(1).random(len(r)) < missing, COLUMNS.index("theta_u_rad")] = np.nan
        m, info = run_metrics(DeviceRun(rows=r.tolist()), 2.0)
        assert series_metrics(dict(zip(COLUMNS, r.T)), 2.0) == (m, info)


def test_a_device_run_cut_short_is_flagged(device_run, tmp_path):
    a = _copy(device_run, tmp_path, "cut")
    lines = (a / "timeseries.csv").read_text().splitlines()
    keep = [line for line in lines[1:] if float(line.split(",")[0]) <= 0.94]
    (a / "timeseries.csv").write_text("\n".join([lines[0], *keep]) + "\n")
    out = _report_json(a)
    assert out["status"] == "ok" and out["data_truncated"] is True
    assert "data truncated" in (a / "report.html").read_text()


def test_write_run_plots_gives_a_run_folder_the_sim_plots(device_run, tmp_path):
    a = _copy(device_run, tmp_path, "plots")
    for f in FIGURES:
        (a / f).unlink(missing_ok=True)
    paths = write_run_plots(a)
    assert sorted(p.name for p in paths) == sorted(FIGURES)
    assert all((a / f).stat().st_size > 1000 for f in FIGURES)
    assert not (a / "report.html").exists()  # the plots only: the page is wristctl report's


def test_a_device_runs_metrics_say_what_they_are(device_run):
    """A 2 s cut of ulnar-30 ends with its reference still rising: a tracking figure; the
    chattering at the 1 kHz the virtual device's telemetry runs at by default."""
    m = json.loads((device_run / "metrics.json").read_text())
    assert m["settling_kind"] == "tracking" and m["steady_state_kind"] == "tracking"
    assert m["chattering_sample_ms"] == 1.0


def test_a_run_with_a_telemetry_divider_says_its_chattering_interval(tmp_path):
    r = CliRunner().invoke(main, ["run", "--port", "sim", "--duration", "1", "--telemetry-divider", "2", "--yes",
                                  "--no-progress", "--out", str(tmp_path), "--name", "div2"])
    assert r.exit_code == 0, r.output
    assert "chattering at 2 ms (N/s)" in r.output and "settling time (tracking band) (s)" in r.output
    assert json.loads((tmp_path / "div2" / "metrics.json").read_text())["chattering_sample_ms"] == 2.0
