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


def _sim(tmp_path, name, *args, duration="2"):
    cut = ["--duration", duration] if duration else []  # (None: the trajectory's own, the paper's benchmark as it is)
    res = CliRunner().invoke(main, ["sim", "--engine", "reference", *cut, "--out", str(tmp_path), "--name", name, *args])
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
    return _sim(tmp_path, "a", duration=None), _sim(tmp_path, "b", "--controller", "pid", duration=None)


def test_report_two_runs_gives_pages_and_a_comparison(two_runs, tmp_path):
    a, b = two_runs
    res = CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert (a / "report.html").is_file() and (b / "report.html").is_file()
    page = (tmp_path / "cmp" / "comparison.html").read_text()
    assert "GVSC (paper)" in page and a.name in page and b.name in page
    assert page.count("data:image/png;base64,") == 3  # overlays embedded: no server, no side files
    # the links to the runs' pages are relative: they still work after the folders move together
    moved = tmp_path.parent / (tmp_path.name + "-moved")
    shutil.copytree(tmp_path, moved)
    hrefs = re.findall(r"<a href='([^']+)'", (moved / "cmp" / "comparison.html").read_text())
    assert hrefs == ["../a/report.html", "../b/report.html"]
    assert all((moved / "cmp" / h).resolve().is_file() for h in hrefs)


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
    out = json.loads(res.stdout.splitlines()[0])
    assert out["status"] == "running" and out["computed_from_partial_run"] is True
    assert "did not finish (status running: the process was killed or crashed)" in (a / "report.html").read_text()
    res = CliRunner().invoke(main, ["report", str(a)])
    assert "did not finish (status running: the process was killed or crashed)" in res.stdout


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
    out = json.loads(res.stdout.splitlines()[0])
    s = read_timeseries(a)

    def rmse(keep):
        pair = lambda base, unit: np.column_stack([s[f"{base}_u_{unit}"], s[f"{base}_f_{unit}"]])[keep]  # noqa: E731
        return metrics_mod.compute(s["t_s"][keep], pair("theta", "rad"), pair("ref", "rad"), pair("u", "n"))["rmse_rad"]

    assert out["rmse_rad"] == pytest.approx(rmse(s["t_s"] <= 1.0 + 1e-9), rel=1e-12)
    assert out["rmse_rad"] != pytest.approx(rmse(s["t_s"] <= 2.0), rel=1e-3)  # (the whole run's differs)


# ---- QA: recomputing, truncated series, bad folders, mixed trajectories -----------------------
def _json_lines(res):
    return [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]


def test_a_complete_run_recomputed_reproduces_its_metrics_and_is_not_called_partial(tmp_path):
    a = _sim(tmp_path, "full")
    written = json.loads((a / "metrics.json").read_text())
    (a / "metrics.json").unlink()
    res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert res.exit_code == 0, res.output
    out = _json_lines(res)[0]
    assert out["recomputed"] is True and "computed_from_partial_run" not in out
    for key, v in written.items():  # (settling_kind, steady_state_kind: words)
        assert out[key] == (v if isinstance(v, str) else pytest.approx(v, rel=1e-12, nan_ok=True)), key


def test_a_truncated_series_with_its_metrics_is_flagged(tmp_path):
    a = _sim(tmp_path, "trunc")
    written = json.loads((a / "metrics.json").read_text())
    lines = (a / "timeseries.csv").read_text().splitlines()
    (a / "timeseries.csv").write_text("\n".join(lines[:942]) + "\n")  # cut at 0.94 s, metrics.json kept
    res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert res.exit_code == 0, res.output
    out = _json_lines(res)[0]
    assert out["status"] == "ok" and out["data_truncated"] is True and "truncated" in out["warnings"][0]
    assert "truncated" in res.stderr
    assert "data truncated" in (a / "report.html").read_text()
    assert out["warnings"][0].endswith("the plots show only that part (the metrics are the run's own, from its "
                                       "metrics.json)") and out["rmse_rad"] == written["rmse_rad"]
    (a / "metrics.json").unlink()
    out = _json_lines(CliRunner().invoke(main, ["report", str(a), "--json"]))[0]
    assert out["recomputed"] is True and out["warnings"][0].endswith("the metrics and plots are over that part only")
    (a / "metrics.json").write_text(json.dumps(written))
    # a device run's meta also gives its duration: the series must reach it
    meta = json.loads((a / "meta.json").read_text())
    del meta["samples"]
    meta["duration_s"] = 2.0
    (a / "meta.json").write_text(json.dumps(meta))
    out = _json_lines(CliRunner().invoke(main, ["report", str(a), "--json"]))[0]
    assert out["data_truncated"] is True and "before the run's duration 2 s" in out["warnings"][0]


def test_an_untruncated_run_is_not_flagged(tmp_path):
    out = _json_lines(CliRunner().invoke(main, ["report", str(_sim(tmp_path, "whole")), "--json"]))[0]
    assert out["data_truncated"] is False and "warnings" not in out


def test_the_default_comparison_stays_out_of_the_runs_folder_and_a_comparison_is_skipped(tmp_path, monkeypatch):
    mix = tmp_path / "mix"
    a, b = _sim(mix, "a"), _sim(mix, "b", "--controller", "pid")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(main, ["report", str(a), str(b)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "comparisons" / "comparison-a" / "comparison.html").is_file()
    assert sorted(p.name for p in mix.iterdir()) == ["a", "b"]
    # a comparison folder globbed with the runs (as `report mix/*` would, had one been put there)
    res = CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(mix / "comparison-a")])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["report", *sorted(str(p) for p in mix.iterdir())])
    assert res.exit_code == 0, res.output
    assert "comparison-a: a comparison (wristctl report's), not a run: skipped" in res.stderr


def test_a_bad_folder_among_several_is_skipped_and_the_others_reported(tmp_path):
    a, b = _sim(tmp_path, "a"), _sim(tmp_path, "b")
    (tmp_path / "nots").mkdir()
    res = CliRunner().invoke(main, ["report", str(a), str(tmp_path / "nots"), str(b), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 1
    assert "nots: not a run folder (no timeseries.csv)" in res.stderr and "Traceback" not in res.output
    assert (a / "report.html").is_file() and (b / "report.html").is_file()
    page = (tmp_path / "cmp" / "comparison.html").read_text()
    assert "nots: not a run folder" in page


def test_mixed_trajectories_are_warned_and_each_reference_drawn(tmp_path, monkeypatch):
    import matplotlib.axes

    a, b = _sim(tmp_path, "circ", "-t", "circle", duration=None), _sim(tmp_path, "ulnar", duration=None)
    labels = []
    plot = matplotlib.axes.Axes.plot

    def recording_plot(self, *args, **kw):
        labels.append(kw.get("label"))
        return plot(self, *args, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", recording_plot)
    res = CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert "different trajectories (circle, ulnar-30)" in res.stderr
    page = (tmp_path / "cmp" / "comparison.html").read_text()
    assert "different trajectories (circle, ulnar-30)" in page and "GVSC (paper)" not in page
    assert "reference (ulnar-30)" in labels  # (and the circle's on both of its axes)
    assert {"reference (circle), ulnar/radial", "reference (circle), flexion/extension"} <= set(labels)
    assert "GVSC (paper)" not in (a / "report.html").read_text()  # the paper measured ulnar-30 only
    assert "GVSC (paper)" in (b / "report.html").read_text()


def test_files_from_another_tool_give_clear_errors_or_are_tolerated(tmp_path):
    a = _sim(tmp_path, "cols")
    lines = (a / "timeseries.csv").read_text().splitlines()
    (a / "timeseries.csv").write_text("\n".join([lines[0].replace("theta_u_rad", "angle")] + lines[1:]) + "\n")
    res = CliRunner().invoke(main, ["report", str(a)])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert f"{a}: timeseries.csv has no column theta_u_rad (a file from another tool?)" in res.stderr

    b = _sim(tmp_path, "strmetric")
    m = json.loads((b / "metrics.json").read_text())
    m["settling_time_s"] = "soon"
    (b / "metrics.json").write_text(json.dumps(m))
    res = CliRunner().invoke(main, ["report", str(b), "--json"])
    assert res.exit_code == 0, res.output
    out = _json_lines(res)[0]
    assert "settling_time_s" not in out and out["rmse_rad"] == m["rmse_rad"]
    assert "settling_time_s is not a number ('soon'): ignored" in res.stderr

    c = _sim(tmp_path, "listmeta")
    (c / "meta.json").write_text("[1, 2]")
    res = CliRunner().invoke(main, ["report", str(c)])
    assert res.exit_code == 0, res.output
    assert "meta.json is not a JSON object" in res.stderr and (c / "report.html").is_file()


def test_out_parents_are_created_and_an_unwritable_out_is_a_clear_error(two_runs, tmp_path):
    a, b = two_runs
    res = CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(tmp_path / "x" / "y" / "z")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "x" / "y" / "z" / "comparison.html").is_file()
    (tmp_path / "afile").write_text("")
    res = CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(tmp_path / "afile" / "cmp")])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert f"--out {tmp_path / 'afile' / 'cmp'}: cannot write the comparison there" in res.output


def test_write_run_plots_skips_a_run_with_nothing_to_plot(tmp_path):
    from wristctl.report import REQUIRED_COLUMNS, write_run_plots
    from wristctl.runs import RunRecorder

    rec = RunRecorder(tmp_path / "one", REQUIRED_COLUMNS, {})
    rec.append([[0.0] * len(REQUIRED_COLUMNS)])
    rec.finish("fault: at once")
    assert write_run_plots(tmp_path / "one") == [] and not list((tmp_path / "one").glob("*.png"))


def test_the_json_has_no_nan(tmp_path):
    a = _sim(tmp_path, "nan")
    m = json.loads((a / "metrics.json").read_text())
    (a / "metrics.json").write_text(json.dumps({**m, "settling_time_s": float("nan")}))
    res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert "NaN" not in res.stdout and _json_lines(res)[0]["settling_time_s"] is None


def test_a_cut_run_is_not_the_papers_benchmark(tmp_path):
    cut, full = _sim(tmp_path, "cut", "--controller", "pid", duration="1"), _sim(tmp_path, "full", duration=None)
    res = CliRunner().invoke(main, ["report", str(cut), str(full), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert "different trajectories (ulnar-30, ulnar-30 (1 s))" in res.stderr
    assert "GVSC (paper)" not in (cut / "report.html").read_text() and "GVSC (paper)" in (full / "report.html").read_text()


# ---- what the figures are (settling_kind, chattering_sample_ms) and old metrics.json files ----
def test_a_cut_runs_settling_time_is_labelled_a_tracking_figure(tmp_path):
    cut, full = _sim(tmp_path, "cut", duration="3"), _sim(tmp_path, "full", duration=None)
    res = CliRunner().invoke(main, ["report", str(cut), str(full), "--json", "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    a, b = _json_lines(res)
    assert (a["settling_kind"], a["steady_state_kind"]) == ("tracking", "tracking")
    assert (b["settling_kind"], b["steady_state_kind"]) == ("rest", "rest")
    assert a["chattering_sample_ms"] == b["chattering_sample_ms"] == 1.0
    text = CliRunner().invoke(main, ["report", str(cut)]).stdout
    assert "settling (tracking band) " in text and "sse (tracking, last 0.5 s) " in text and " N/s at 1 ms" in text
    assert "settling (tracking band)" not in CliRunner().invoke(main, ["report", str(full)]).stdout
    page = (cut / "report.html").read_text()
    assert "(tracking band)</td>" in page and " at 1 ms</td>" in page
    assert "<th>chattering, &gt;50 Hz (N/s)</th>" in page and page.count(" at 1 ms</td>") == 2  # (both chattering figures)


def test_an_old_metrics_json_without_the_new_keys_still_loads_and_gets_them_from_its_series(tmp_path):
    old_keys = ("rmse_rad", "settling_time_s", "steady_state_error_rad", "overshoot_rad", "chattering",
                "chattering_hf", "peak_force_n")
    runs = []
    for name, d in (("old-cut", "3"), ("old-full", None)):
        a = _sim(tmp_path, name, duration=d)
        m = json.loads((a / "metrics.json").read_text())
        (a / "metrics.json").write_text(json.dumps({k: m[k] for k in old_keys}))
        runs.append((a, m))
    res = CliRunner().invoke(main, ["report", *(str(a) for a, _ in runs), "--json", "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert "not a number" not in res.stderr and "Traceback" not in res.output
    for out, (_, written) in zip(_json_lines(res), runs):
        assert "recomputed" not in out  # (its own figures, and what they are from its series)
        for k in ("settling_kind", "steady_state_kind", "chattering_sample_ms"):
            assert out[k] == written[k], k
    # a word that is not a kind is ignored with a note, as a metric that is not a number is
    a = runs[0][0]
    (a / "metrics.json").write_text(json.dumps({**runs[0][1], "settling_kind": "soon"}))
    res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert "settling_kind is neither 'rest' nor 'tracking' ('soon'): ignored" in res.stderr


def _decimated(folder, k):
    """A run folder as a recorder taking every k-th tick leaves it (its metrics recomputed)."""
    lines = (folder / "timeseries.csv").read_text().splitlines()
    (folder / "timeseries.csv").write_text("\n".join(lines[:1] + lines[1::k]) + "\n")
    meta = json.loads((folder / "meta.json").read_text())
    meta["samples"] = len(lines[1::k])
    (folder / "meta.json").write_text(json.dumps(meta))
    (folder / "metrics.json").unlink()
    return folder


def test_runs_whose_chattering_was_taken_at_different_intervals_are_warned_about(tmp_path):
    a, b = _sim(tmp_path, "a"), _decimated(_sim(tmp_path, "b"), 2)
    res = CliRunner().invoke(main, ["report", str(a), str(b), "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    assert " N/s at 1 ms" in res.stdout and " N/s at 2 ms" in res.stdout
    assert "different sample intervals (1, 2 ms): their chattering figures are not comparable" in res.stderr
    assert "different sample intervals (1, 2 ms)" in (tmp_path / "cmp" / "comparison.html").read_text()
    res = CliRunner().invoke(main, ["report", str(a), str(_decimated(_sim(tmp_path, "c"), 1)), "--out", str(tmp_path / "cmp2")])
    assert res.exit_code == 0 and "sample intervals" not in res.stderr, res.output


# ---- unreadable lines and non-finite values in timeseries.csv ---------------------------------
def _edit_rows(folder, edits):
    """Set {file line number (the header is line 1): {column: text}} in timeseries.csv."""
    lines = (folder / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    for number, cells in edits.items():
        row = lines[number - 1].split(",")
        for col, text in cells.items():
            row[header.index(col)] = text
        lines[number - 1] = ",".join(row)
    (folder / "timeseries.csv").write_text("\n".join(lines) + "\n")


def test_an_unreadable_line_is_skipped_with_one_warning_and_the_rest_is_read(tmp_path):
    a = _sim(tmp_path, "bad", duration=None)
    written = json.loads((a / "metrics.json").read_text())
    _edit_rows(a, {601: {"u_u_n": "1.2.3"}})
    (a / "metrics.json").unlink()
    res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert res.exit_code == 0, res.output
    out = _json_lines(res)[0]
    assert out["data_truncated"] is False
    assert out["warnings"] == ["timeseries.csv line 601 unreadable (column u_u_n: '1.2.3'): skipped"]
    # the 6000 other samples: the figures of the whole run, not of its first 0.6 s
    assert out["rmse_rad"] == pytest.approx(written["rmse_rad"], rel=1e-3)
    assert out["settling_time_s"] == pytest.approx(written["settling_time_s"], abs=2e-3)
    # several: counted, the first named
    _edit_rows(a, {900: {"t_s": ""}, 1200: {"theta_f_rad": "x"}})
    out = _json_lines(CliRunner().invoke(main, ["report", str(a), "--json"]))[0]
    assert out["warnings"] == ["timeseries.csv line 601 unreadable (column u_u_n: '1.2.3'): skipped "
                               "(and 2 more unreadable lines, skipped too)"]
    assert out["data_truncated"] is False


def test_a_line_cut_at_the_end_is_still_data_truncated(tmp_path):
    a = _sim(tmp_path, "cutend")
    text = (a / "timeseries.csv").read_text()
    (a / "timeseries.csv").write_text(text[:-40])  # a crash in the middle of the last row
    out = _json_lines(CliRunner().invoke(main, ["report", str(a), "--json"]))[0]
    assert out["data_truncated"] is True and len(out["warnings"]) == 1
    assert out["warnings"][0].startswith("data truncated: timeseries.csv has 2000 of the 2001 samples")


def test_non_finite_values_are_skipped_in_the_metrics_with_a_warning(tmp_path):
    import warnings

    a = _sim(tmp_path, "inf", duration=None)
    written = json.loads((a / "metrics.json").read_text())
    _edit_rows(a, {1001: {"u_u_n": "inf"}, 1002: {"u_u_n": "-inf"}, 3001: {"u_f_n": "nan"}})
    (a / "metrics.json").unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # (a raw numpy RuntimeWarning fails the test)
        res = CliRunner().invoke(main, ["report", str(a), "--json"])
    assert res.exit_code == 0, res.output
    out = _json_lines(res)[0]
    assert out["warnings"] == [
        "timeseries.csv: 2 non-finite values in column u_u_n (the first inf): those rows skipped in the metrics",
        "timeseries.csv: 1 non-finite value in column u_f_n (nan): that row skipped in the metrics"]
    assert "RuntimeWarning" not in res.output
    for k in ("chattering", "peak_force_n", "rmse_rad"):
        assert out[k] == pytest.approx(written[k], rel=0.05), k


@pytest.mark.parametrize("meta_text", [None, "{}"], ids=["no meta.json", "meta.json without a status"])
def test_a_run_without_a_status_is_not_said_to_have_ended_badly(tmp_path, meta_text):
    a = _sim(tmp_path, "nostatus")
    if meta_text is None:
        (a / "meta.json").unlink()
    else:
        (a / "meta.json").write_text(meta_text)
    res = CliRunner().invoke(main, ["report", str(a)])
    assert res.exit_code == 0, res.output
    page = (a / "report.html").read_text()
    for text in (res.stdout, page):
        assert "whether it ended normally is not known" in text and "did not end normally" not in text


def test_the_plots_of_a_run_without_meta_json_are_titled_by_its_folder(tmp_path, monkeypatch):
    from wristctl import plots, report

    a = _sim(tmp_path, "nometa-plots")
    (a / "meta.json").unlink()
    titles = []
    monkeypatch.setattr(plots, "paper_figures", lambda *args, title="", **kw: titles.append(title) or [])
    report.run_plots(report.load_run(a))
    assert titles == ["nometa-plots"]
