"""Run folders: every run leaves `runs/<name>/` with its time series, metadata and metrics.

Layout:
  timeseries.csv  one row per control tick, appended while the run goes and flushed at least
                  every 100 ms of wall time (a background thread flushes every 50 ms, also
                  when the writer is blocked), so a crash, a kill or a pulled cable loses at
                  most the last 100 ms; each float as the shortest text that reads back
                  exactly, so metrics recomputed from the file are the run's own
  meta.json       config (values and hash), versions, command line, status ("running" until
                  the run closes it: a run killed with SIGKILL keeps "running"; "ok",
                  "interrupted: ...", "fault: ...", "link lost: ..." otherwise)
  metrics.json    the metrics, written when the run ends (also for a run that ended badly)
  *.png           the paper's figures

CSV plus JSON: readable by anything (pandas, a spreadsheet, numpy.genfromtxt) and appendable
row by row, which a binary format with a footer is not.
"""
from __future__ import annotations

import csv
import importlib.metadata
import datetime as _dt
import json
import math
import os
import platform
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from . import __version__

FLUSH_INTERVAL_S = 0.1  # the promise: rows reach the OS at most this long after append()
FLUSH_PERIOD_S = 0.05  # the background flusher's period (half the promise, for margin)


def default_run_name(prefix: str) -> str:
    return f"{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}-{prefix}"


def trajectory_slug(spec: str) -> str:
    """A trajectory spec as a folder-name part: its parameters kept, so that runs of one
    trajectory with different parameters are told apart (sine:freq_hz=1,amp_deg=10 ->
    sine-freq_hz1-amp_deg10)."""
    name, _, params = spec.partition(":")
    parts = [name] + [p.replace("=", "").strip() for p in params.split(",") if p.strip()]
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", "-".join(parts))[:80]


def check_run_name(_ctx, _param, name: str | None) -> str | None:
    """A click callback: --name is one folder inside --out, not a path that leaves it."""
    if name is not None and (not name.strip() or Path(name).name != name or name in (".", "..")):
        import click

        raise click.BadParameter(f"{name!r} is not a folder name (no '/', not '.' or '..'): the run folder goes "
                                 "inside --out")
    return name


def unique_folder(root: Path, name: str) -> Path:
    folder = root / name
    k = 1
    while folder.exists():
        k += 1
        folder = root / f"{name}-{k}"
    return folder


def git_revision() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def git_dirty() -> bool | None:
    """True when tracked files differ from the revision (the run used uncommitted code or config)."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                             text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return bool(out.stdout.strip()) if out.returncode == 0 else None


def versions() -> dict[str, str]:
    import scipy

    return {
        "wristctl": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "click": importlib.metadata.version("click"),
        "platform": platform.platform(),
        **{name: v for name, v in ((n, _dist_version(n)) for n in ("opencv-python-headless", "opencv-python", "pyserial",
                                                                 "matplotlib")) if v},
    }


def _dist_version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def jsonable(x: Any) -> Any:
    """x as JSON can hold it: numpy scalars as Python numbers, nan and inf as null (JSON has
    neither), mappings and sequences converted throughout. Every --json output and file uses it."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.floating, np.integer)):
        return jsonable(x.item())
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    return x


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def _cell(v) -> str:
    # the shortest text that reads back as the same float: metrics recomputed from the file are
    # the ones the run computed from its rows (wristctl report), not an approximation
    s = repr(float(v))
    return s[:-2] if s.endswith(".0") else s


class RecordError(OSError):
    """The run folder cannot be written (a full disk, a drive gone): what reached it stays."""


class RunRecorder:
    """Appends rows to timeseries.csv and keeps meta.json current.

    Rows written by append() reach the operating system (and are fsync'ed) within
    FLUSH_INTERVAL_S: append() flushes when the last flush is that old, and a daemon thread
    flushes pending rows every FLUSH_PERIOD_S, so rows appended just before the writer stops
    appending (a blocked loop, a kill) are not left in the buffer.

    A write that fails sets `error` (the first one's reason); append() then raises RecordError,
    and finish() writes what it still can without raising."""

    def __init__(self, folder: Path, columns: Sequence[str], meta: Mapping[str, Any], background_flush: bool = True):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=False)
        self.columns = list(columns)
        self.meta = dict(meta)
        self.meta.setdefault("started", _dt.datetime.now().isoformat(timespec="seconds"))
        self.meta.setdefault("command_line", sys.argv)
        self.meta.setdefault("versions", versions())
        self.meta.setdefault("git_revision", git_revision())
        self.meta.setdefault("git_dirty", git_dirty())
        self.meta.setdefault("pid", os.getpid())
        self.meta["status"] = "running"
        write_json(self.folder / "meta.json", self.meta)
        self._lock = threading.Lock()
        self._fh = open(self.folder / "timeseries.csv", "w", newline="")
        self._csv = csv.writer(self._fh)
        self._csv.writerow(self.columns)
        self._fh.flush()
        self._last_flush = time.monotonic()
        self._dirty = False
        self.rows = 0
        self._halt = threading.Event()
        self.error: str | None = None
        self._flusher = None
        if background_flush:
            self._flusher = threading.Thread(target=self._flush_loop, name="wristctl-run-flush", daemon=True)
            self._flusher.start()

    def _flush_loop(self) -> None:
        while not self._halt.wait(FLUSH_PERIOD_S):
            if self._dirty:
                self.flush()

    def _failed(self, exc: OSError) -> RecordError:
        if self.error is None:
            self.error = f"cannot write the run folder {self.folder}: {exc.strerror or exc}"
        return RecordError(self.error)

    def append(self, rows: Iterable[Sequence[float]]) -> None:
        with self._lock:
            if self._fh.closed:
                raise ValueError("the run is finished: no more rows")
            if self.error:
                raise RecordError(self.error)
            try:
                for row in rows:
                    self._csv.writerow([_cell(v) for v in row])
                    self.rows += 1
                    self._dirty = True
            except OSError as exc:
                raise self._failed(exc) from None
            due = time.monotonic() - self._last_flush >= FLUSH_INTERVAL_S
        if due:
            self.flush()
        if self.error:
            raise RecordError(self.error)

    def append_columns(self, cols: Mapping[str, np.ndarray]) -> None:
        data = np.column_stack([np.asarray(cols[c], dtype=float) for c in self.columns])
        self.append(data.tolist())

    def flush(self) -> None:
        with self._lock:
            if self._fh.closed or self.error:
                return
            try:
                self._fh.flush()
            except OSError as exc:
                self._failed(exc)
                return
            self._dirty = False
            self._last_flush = time.monotonic()
            fd = self._fh.fileno()
        try:
            os.fsync(fd)  # for a power cut; a killed process only needs the flush above
        except OSError:
            pass

    def update_meta(self, **extra: Any) -> None:
        """Add to meta.json while the run goes (e.g. the firmware's hello once known)."""
        self.meta.update(extra)
        write_json(self.folder / "meta.json", self.meta)

    def finish(self, status: str, metrics: Mapping[str, Any] | None = None, **extra: Any) -> None:
        """Close the series; write metrics and the final status ("ok", "interrupted", "fault: ...")."""
        self._halt.set()
        if self._flusher is not None and self._flusher is not threading.current_thread():
            self._flusher.join(1.0)
        with self._lock:
            if not self._fh.closed:
                try:
                    self._fh.flush()
                except OSError as exc:
                    self._failed(exc)
                else:
                    try:
                        os.fsync(self._fh.fileno())
                    except OSError:
                        pass
                try:
                    self._fh.close()
                except OSError:  # (the rows a failed write left in the buffer: gone with it)
                    pass
        self.meta.update(extra)
        self.meta["status"] = status
        self.meta["samples"] = self.rows
        self.meta["ended"] = _dt.datetime.now().isoformat(timespec="seconds")
        if self.error:
            self.meta["record_error"] = self.error
        for name, data in (("meta.json", self.meta), ("metrics.json", metrics)):
            if data is None:
                continue
            try:
                write_json(self.folder / name, data)
            except OSError as exc:
                self._failed(exc)


def read_timeseries(folder: Path) -> dict[str, np.ndarray]:
    """Read a run's CSV back; a last line cut by a crash is dropped, never guessed (see
    read_timeseries_checked, which also says which lines it could not read)."""
    return read_timeseries_checked(folder)[0]


def _row_values(row: list[str], header: list[str]) -> list[float]:
    """A CSV row's numbers; ValueError naming what is wrong with it."""
    if len(row) != len(header):
        raise ValueError(f"{len(row)} of {len(header)} columns")
    out = []
    for name, v in zip(header, row):
        try:
            out.append(float(v))
        except ValueError:
            raise ValueError(f"column {name}: {v!r}") from None
    return out


def read_timeseries_checked(folder: Path) -> tuple[dict[str, np.ndarray], int, list[str]]:
    """A run's CSV: its columns, how many lines were unreadable, and one warning about them.

    An unreadable line in the file (a value that is not a number, a row of the wrong length)
    is skipped and the rest read; only the last line, when the file ends inside it (a crash
    cut the write), is dropped without a warning: the run's meta then says how many rows
    were written (wristctl report's "data truncated")."""
    path = Path(folder) / "timeseries.csv"
    with open(path, newline="") as fh:
        text = fh.read()
    lines = text.splitlines()
    if not lines:
        raise ValueError(f"{path} is empty")
    header = next(csv.reader([lines[0]]))
    ends_cut = not text.endswith(("\n", "\r"))
    rows, bad = [], []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():  # (a blank line, e.g. an editor's at the end: no row)
            continue
        try:
            rows.append(_row_values(next(csv.reader([line]), []), header))
        except ValueError as exc:
            if number == len(lines) and ends_cut:
                break  # the line a crash cut: dropped, never guessed
            bad.append((number, str(exc)))
    warnings = []
    if bad:
        first, why = bad[0]
        k = len(bad) - 1
        more = f" (and {k} more unreadable line{'s' if k > 1 else ''}, skipped too)" if k else ""
        warnings.append(f"{path.name} line {first} unreadable ({why}): skipped{more}")
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}, len(bad), warnings
