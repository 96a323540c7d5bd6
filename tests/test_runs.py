import json

import numpy as np

from wristctl.runs import RunRecorder, read_timeseries


def test_recorder_appends_and_a_cut_line_is_dropped(tmp_path):
    rec = RunRecorder(tmp_path / "r", ["t_s", "x"], {"what": "test"})
    rec.append([[0.0, 1.0], [0.001, 2.0]])
    rec.flush()
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"] == "running"  # a crash now leaves a run marked as not finished
    with open(tmp_path / "r" / "timeseries.csv", "a") as fh:
        fh.write("0.002,3")  # what a kill mid-write leaves: no newline... then garbage
        fh.write("\n0.003\n")
    data = read_timeseries(tmp_path / "r")
    assert np.allclose(data["x"], [1.0, 2.0, 3.0])


def test_finish_writes_status_and_metrics(tmp_path):
    rec = RunRecorder(tmp_path / "r", ["t_s"], {})
    rec.append([[0.0]])
    rec.finish("interrupted", {"rmse_rad": float("nan")})
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["samples"] == 1
    assert json.loads((tmp_path / "r" / "metrics.json").read_text()) == {"rmse_rad": None}


def test_a_run_folders_name_keeps_the_trajectorys_parameters():
    from wristctl.runs import trajectory_slug

    assert trajectory_slug("ulnar-30") == "ulnar-30"
    assert trajectory_slug("sine:freq_hz=1,amp_deg=10") == "sine-freq_hz1-amp_deg10"
    assert trajectory_slug("ulnar-30:amp_deg=-10") == "ulnar-30-amp_deg-10"
    assert "/" not in trajectory_slug("ramp:final_rad=0.6/..") and len(trajectory_slug("x:" + "a=1," * 50)) <= 80


def test_an_unreadable_line_inside_the_file_is_skipped_and_counted(tmp_path):
    from wristctl.runs import read_timeseries_checked

    rec = RunRecorder(tmp_path / "r", ["t_s", "x"], {})
    rec.append([[0.0, 1.0], [0.001, 2.0]])
    rec.flush()
    with open(tmp_path / "r" / "timeseries.csv", "a") as fh:
        fh.write("0.002,abc\n0.003,4\n0.004\n\n0.005,6\n0.006,7")  # (the last line: complete, no newline)
    data, unreadable, warnings = read_timeseries_checked(tmp_path / "r")
    assert np.allclose(data["x"], [1.0, 2.0, 4.0, 6.0, 7.0]) and unreadable == 2
    assert warnings == ["timeseries.csv line 4 unreadable (column x: 'abc'): skipped (and 1 more unreadable line, skipped too)"]
    with open(tmp_path / "r" / "timeseries.csv", "a") as fh:
        fh.write("\n0.00")  # a row cut by a crash: dropped, no warning
    data, unreadable, warnings = read_timeseries_checked(tmp_path / "r")
    assert len(data["x"]) == 5 and unreadable == 2 and len(warnings) == 1


def _disk_full_after(rec, rows_ok):
    """From now on the CSV's writes fail as on a full disk (ENOSPC), after rows_ok rows fit."""
    import csv

    rec.append([[0.0, 1.0]] * rows_ok)
    rec.flush()
    rec._fh = open("/dev/full", "w", newline="")
    rec._csv = csv.writer(rec._fh)


def test_a_full_disk_is_one_error_and_finish_still_writes_what_it_can(tmp_path):
    import pytest

    from wristctl.runs import RecordError

    rec = RunRecorder(tmp_path / "r", ["t_s", "x"], {"trajectory": "t"}, background_flush=False)
    _disk_full_after(rec, 3)
    rec.append([[1.0, 2.0]])  # (buffered: the OS is asked only at the flush)
    rec.flush()
    assert rec.error and "No space left on device" in rec.error and str(tmp_path / "r") in rec.error
    with pytest.raises(RecordError, match="No space left on device"):
        rec.append([[2.0, 3.0]])
    rec.finish("error: disk full", {"rmse_rad": 0.1})  # (no exception: meta and metrics are on another disk here)
    meta = json.loads((tmp_path / "r" / "meta.json").read_text())
    assert meta["status"] == "error: disk full" and "No space left" in meta["record_error"]
    assert len(read_timeseries(tmp_path / "r")["t_s"]) == 3  # what reached the disk is kept
