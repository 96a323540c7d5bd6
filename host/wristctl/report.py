"""Reports of run folders: metrics, the paper's figures, one self-contained HTML page per run,
and for several runs overlays and a comparison table (comparison.html).

The pages embed their plots as PNG data URLs, so they open from disk with no server. A run
that ended badly (status other than "ok", or no metrics.json) is reported from what it has.
"""
from __future__ import annotations

import base64
import html
import json
import math
import os
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics as metrics_mod
from .config import ConfigError, WristConfig, load_config, parse_config
from .runs import read_timeseries, read_timeseries_checked


class ReportError(ValueError):
    pass


class NotARun(ReportError):
    """A folder that is known not to be a run (a comparison): skipped, not an error."""


# the columns a report needs (wristctl sim's and wristctl run's folders both have them)
REQUIRED_COLUMNS = ("t_s", "ref_u_rad", "ref_f_rad", "theta_u_rad", "theta_f_rad", "u_u_n", "u_f_n")
PAPER_TRAJECTORY = "ulnar-30"  # the paper's Table 2 is for this step


def _pair(series, base: str, unit: str = "rad") -> np.ndarray:
    return np.column_stack([series[f"{base}_u_{unit}"], series[f"{base}_f_{unit}"]])


def measured_angle(series, keep=slice(None)) -> tuple[np.ndarray, str]:
    """The output angle of the rows `keep`: the true one where the record has it (a twin's side
    channel, a sim's plant: more than 95 % of the rows, the few missing interpolated), else the
    firmware's estimate. Returns the angles and which they are."""
    t = np.asarray(series["t_s"], dtype=float)[keep]
    theta = _pair(series, "theta")[keep]
    ok = np.isfinite(theta).all(axis=1)
    if not ok.mean() > 0.95:
        if "estimate_u_rad" not in series:
            raise ReportError("timeseries.csv has the true angle in too few rows and no column estimate_u_rad")
        return _pair(series, "estimate")[keep], "firmware estimate"
    if not ok.all():
        for j in range(2):
            okj = np.isfinite(theta[:, j])
            theta[:, j] = np.interp(t, t[okj], theta[okj, j])
    return theta, "plant (side channel)"


# the columns whose every value the metrics need (a NaN angle is a row without the true one:
# measured_angle fills it in; an infinite one is not a reading either)
FINITE_COLUMNS = ("t_s", "ref_u_rad", "ref_f_rad", "u_u_n", "u_f_n")
ANGLE_COLUMNS = ("theta_u_rad", "theta_f_rad", "estimate_u_rad", "estimate_f_rad")


def _metric_rows(series, duration_s: float) -> tuple[np.ndarray, list[str]]:
    """The rows the metrics use, those in [0, duration_s] with finite values, and a warning per
    column that had values that are not (they are skipped)."""
    t = np.asarray(series["t_s"], dtype=float)
    with np.errstate(invalid="ignore"):
        window = (t >= 0.0) & (t <= duration_s + 1e-9) | ~np.isfinite(t)
    keep, notes = window.copy(), []
    for c in FINITE_COLUMNS + ANGLE_COLUMNS:
        if c not in series:
            continue
        v = np.asarray(series[c], dtype=float)
        bad = window & (~np.isfinite(v) if c in FINITE_COLUMNS else np.isinf(v))
        if bad.any():
            n, first = int(np.count_nonzero(bad)), float(v[bad][0])
            what = f"{n} non-finite values in column {c} (the first {first}): those rows" if n > 1 else \
                f"1 non-finite value in column {c} ({first}): that row"
            notes.append(f"timeseries.csv: {what} skipped in the metrics")
            keep &= ~bad
    return keep, notes


def series_metrics(series, duration_s: float = math.inf) -> tuple[dict, dict]:
    """The metrics of a recorded series over [0, duration_s] (a device run also records its
    pretension before 0 and its stop after the duration), and what they were computed from.
    Rows with a non-finite value the metrics need are left out; info["warnings"] says which.

    `wristctl run` writes these to metrics.json, and a report that recomputes them from
    timeseries.csv calls this too, so both give the same numbers (the CSV keeps every float exactly)."""
    t = np.asarray(series["t_s"], dtype=float)
    keep, notes = _metric_rows(series, duration_s)
    extra = {"warnings": notes} if notes else {}
    if np.count_nonzero(keep) < 2:
        return {}, {"theta_source": None, "samples": int(np.count_nonzero(keep)), "recorded_s": 0.0, **extra}
    theta, source = measured_angle(series, keep)
    m = metrics_mod.compute(t[keep], theta, _pair(series, "ref")[keep], _pair(series, "u", "n")[keep])
    return m, {"theta_source": source, "samples": int(np.count_nonzero(keep)), "recorded_s": float(t[keep][-1]), **extra}


NO_META_STATUS = "unknown (no readable meta.json)"
STATUS_NOTES = {
    "ok": "",
    "running": "did not finish (status running: the process was killed or crashed)",  # nobody closed it (runs.py)
    # nothing says how these ended: not a claim that they ended badly
    NO_META_STATUS: "has no readable meta.json: whether it ended normally is not known",
    "unknown": "has no status in its meta.json: whether it ended normally is not known",
}


def status_note(status: str) -> str:
    """'' for a run that ended normally, else what its status means."""
    return STATUS_NOTES.get(status, f"did not end normally: {status}")


@dataclass
class Run:
    folder: Path
    meta: dict
    series: dict[str, np.ndarray]
    metrics: dict
    cfg: WristConfig
    theta: np.ndarray  # the output angle plotted: the one the metrics use (measured_angle)
    warnings: list[str] = field(default_factory=list)
    data_truncated: bool = False

    @property
    def label(self) -> str:
        m = self.meta
        return f"{self.folder.name} ({m.get('controller', '?')}, {m.get('trajectory', '?')})"

    @property
    def trajectory(self) -> str:
        """The trajectory's name, with the duration when the run overrode it (--duration)."""
        name = str(self.meta.get("trajectory", "?"))
        d = self.meta.get("duration_override_s")
        return f"{name} ({d:g} s)" if isinstance(d, (int, float)) else name

    @property
    def status(self) -> str:
        return str(self.meta.get("status", "unknown"))

    def axis(self, base: str, unit: str = "rad") -> np.ndarray:
        return _pair(self.series, base, unit)


def _read_json(path: Path, notes: list[str]) -> dict | None:
    """A JSON object from `path`; None (and a note) if it is missing, unreadable or not an object."""
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        notes.append(f"{path.name} unreadable ({exc}): ignored")
        return None
    if not isinstance(data, dict):
        notes.append(f"{path.name} is not a JSON object (a file from another tool?): ignored")
        return None
    return data


def _duration(meta: dict) -> float:
    try:
        return float(meta.get("duration_s", math.inf))
    except (TypeError, ValueError):
        return math.inf


def _truncation(meta: dict, t: np.ndarray, unreadable: int = 0) -> str | None:
    """Why the recorded series looks shorter than the run that wrote it (None if it does not);
    `unreadable`: the lines of the file that were there but could not be read (not missing)."""
    samples = meta.get("samples")  # the rows the recorder wrote (set when the run closed)
    if isinstance(samples, int) and not isinstance(samples, bool) and len(t) + unreadable < samples:
        return f"timeseries.csv has {len(t)} of the {samples} samples the run recorded (it ends at {t[-1]:.3g} s)"
    duration = _duration(meta)
    slack = max(0.05, 10 * float(np.median(np.diff(t))))
    if meta.get("status") == "ok" and math.isfinite(duration) and t[-1] < duration - slack:
        return f"timeseries.csv ends at {t[-1]:.3g} s, before the run's duration {duration:g} s"
    return None


def _truncation_consequence(m: dict) -> str:
    if m.get("recomputed"):
        return "the metrics and plots are over that part only"
    return "the plots show only that part (the metrics are the run's own, from its metrics.json)"


# what the figures are (metrics.KIND_KEYS) and the interval chattering was taken at: an older
# metrics.json has none of them, but they follow from the series
DESCRIPTIVE_KEYS = (*metrics_mod.KIND_KEYS, "chattering_sample_ms")


def _with_descriptive_keys(m: dict, series, duration_s: float) -> dict:
    """m with DESCRIPTIVE_KEYS it lacks taken from its series, each beside its figure (as in
    metrics.compute's order); m as it is if the series gives no metrics."""
    try:
        fresh, _ = series_metrics(series, duration_s)
    except ReportError:
        return m
    if not fresh:
        return m
    order = [k for k in fresh if k in m or k in DESCRIPTIVE_KEYS]
    merged = {k: m[k] if k in m else fresh[k] for k in order}
    return {**merged, **{k: v for k, v in m.items() if k not in merged}}


def load_run(folder: Path) -> Run:
    folder = Path(folder)
    if not folder.is_dir():
        raise ReportError(f"{folder}: " + ("a file, not a run folder" if folder.exists() else "no such folder"))
    if not (folder / "timeseries.csv").is_file():
        if (folder / "comparison.html").is_file():
            raise NotARun(f"{folder}: a comparison (wristctl report's), not a run: skipped")
        raise ReportError(f"{folder}: not a run folder (no timeseries.csv)")
    notes: list[str] = []
    meta = _read_json(folder / "meta.json", notes)
    if meta is None:
        meta = {"status": NO_META_STATUS}
    try:
        series, unreadable, read_notes = read_timeseries_checked(folder)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ReportError(f"{folder}: timeseries.csv unreadable ({exc})") from None
    notes += read_notes
    missing = [c for c in REQUIRED_COLUMNS if c not in series]
    if missing:
        raise ReportError(f"{folder}: timeseries.csv has no column {', '.join(missing)} (a file from another tool?)")
    if len(series["t_s"]) < 2:
        raise ReportError(f"{folder}: fewer than 2 samples recorded")
    try:
        cfg = parse_config(meta["config"], source=f"{folder}/meta.json") if "config" in meta else load_config()
    except (ConfigError, TypeError, AttributeError):
        notes.append("meta.json's config unreadable: plotted with the shipped config")
        cfg = load_config()
    m = {}
    for k, v in (_read_json(folder / "metrics.json", notes) or {}).items():
        if k in metrics_mod.KIND_KEYS:
            if v in ("rest", "tracking"):
                m[k] = v
            else:
                notes.append(f"metrics.json: {k} is neither 'rest' nor 'tracking' ({v!r}): ignored")
        elif v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)):
            m[k] = v
        else:
            notes.append(f"metrics.json: {k} is not a number ({v!r}): ignored")
    try:
        theta, _ = measured_angle(series)
    except ReportError as exc:
        raise ReportError(f"{folder}: {exc}") from None
    notes += _metric_rows(series, _duration(meta))[1]  # (the metrics skip them: recomputed now or by the run)
    if not m:  # a run that ended before its metrics were written: compute them from what it has
        m, _ = series_metrics(series, _duration(meta))
        m["recomputed"] = True
        if meta.get("status") != "ok":
            m["computed_from_partial_run"] = True
    elif any(k not in m for k in DESCRIPTIVE_KEYS):  # a metrics.json from before these keys
        m = _with_descriptive_keys(m, series, _duration(meta))
    truncated = _truncation(meta, np.asarray(series["t_s"], dtype=float), unreadable)
    if truncated:
        notes.append(f"data truncated: {truncated}; {_truncation_consequence(m)}")
    return Run(folder, meta, series, m, cfg, theta, notes, truncated is not None)


def run_plots(run: Run) -> list[Path]:
    """The paper's figures of a run into its folder (wristctl sim's plots)."""
    from .plots import paper_figures

    return paper_figures(run.folder, run.series["t_s"], run.axis("ref"), run.theta, run.axis("u", "n"), run.cfg,
                         title=_plot_title(run))


def _plot_title(run: Run) -> str:
    """'trajectory / controller' as its meta.json gives them; the folder's name when it gives neither."""
    known = [str(run.meta[k]) for k in ("trajectory", "controller") if run.meta.get(k)]
    return " / ".join(known) or run.folder.name


def write_run_plots(folder: Path) -> list[Path]:
    """Write a run folder's standard figures (angle.png, error_time.png, error_angle.png, force.png)
    from what the folder holds, as `wristctl sim` does; nothing for a run of fewer than 2 samples."""
    if len(read_timeseries(folder)["t_s"]) < 2:
        return []
    return run_plots(load_run(folder))


def _png_data_url(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, float):
        return f"{v:.4g}"
    return html.escape(str(v))


_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}
th{background:#f3f3f3}td.k{text-align:left}img{width:100%;border:1px solid #ddd}.figs{display:grid;grid-template-columns:1fr 1fr;gap:8px}
.bad{color:#a00;font-weight:bold}pre{background:#f7f7f7;padding:8px;overflow:auto}"""

# On load the page writes how many plots decoded into <body data-plots-rendered>, so a headless
# browser (tests/test_report.py) can check that the plots rendered, not just that the file exists.
_SCRIPT = """<script>window.addEventListener('load',function(){var n=0;
document.querySelectorAll('img.plot').forEach(function(i){if(i.complete&&i.naturalWidth>0)n++;});
document.body.setAttribute('data-plots-rendered',String(n));});</script>"""


def _cell(m: dict, key: str) -> str:
    """A figure of the metrics table, with what it is where that is not the column's plain sense:
    a tracking settling time or steady-state error, the interval chattering (either) was taken at."""
    if key == "settling_time_s" and metrics_mod.never_settled(m):
        return metrics_mod.NOT_SETTLED
    text = _fmt(m.get(key))
    if text == "n/a":
        return text
    if key == "settling_time_s" and m.get("settling_kind") == "tracking":
        return f"{text} (tracking band)"
    if key == "steady_state_error_rad" and m.get("steady_state_kind") == "tracking":
        return f"{text} (tracking, last {metrics_mod.SS_WINDOW_S:g} s)"
    if key in metrics_mod.SAMPLED_KEYS:
        return text + html.escape(metrics_mod.sample_ms_text(m.get("chattering_sample_ms")))
    return text


def _metrics_table(rows: list[tuple[str, dict]]) -> str:
    head = "".join(f"<th>{html.escape(label)}</th>" for label in metrics_mod.LABELS.values())
    body = "".join(
        f"<tr><td class='k'>{html.escape(name)}</td>" + "".join(f"<td>{_cell(m, k)}</td>" for k in metrics_mod.LABELS) + "</tr>"
        for name, m in rows
    )
    return f"<table><tr><th>run</th>{head}</tr>{body}</table>"


def _paper_rows(runs: list[Run]) -> list[tuple[str, dict]]:
    """The paper's Table 2 beside runs of its trajectory only (it measured that step, nothing else)."""
    return list(metrics_mod.PAPER_TABLE_2.items()) if all(r.trajectory == PAPER_TRAJECTORY for r in runs) else []


def _warnings_html(warnings: list[str]) -> str:
    return "".join(f"<p class='bad'>warning: {html.escape(w)}</p>" for w in warnings)


def run_page(run: Run) -> Path:
    """Write the paper's figures (if missing) and report.html into the run folder."""
    from .plots import FIGURES

    if not all((run.folder / f).is_file() for f in FIGURES):
        run_plots(run)
    note = status_note(run.status)
    status_html = (f"<p>status: <b>{html.escape(run.status)}</b></p>" if not note
                   else f"<p class='bad'>this run {html.escape(note)}; "
                        f"reported from the {len(run.series['t_s'])} samples it recorded</p>")
    imgs = "".join(f"<img class='plot' alt='{f}' src='{_png_data_url(run.folder / f)}'>" for f in FIGURES)
    meta = {k: v for k, v in run.meta.items() if k != "config"}
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>wristctl run {html.escape(run.folder.name)}</title>
<style>{_STYLE}</style>{_SCRIPT}</head><body>
<h1>Run {html.escape(run.folder.name)}</h1>{status_html}{_warnings_html(run.warnings)}
<h2>Metrics</h2>{_metrics_table([(run.folder.name, run.metrics), *_paper_rows([run])])}
<h2>Figures</h2><div class="figs">{imgs}</div>
<h2>Metadata</h2><pre>{html.escape(json.dumps(meta, indent=2, sort_keys=True, default=str))}</pre>
<h2>Wrist config ({html.escape(str(run.meta.get('config_hash', '')))})</h2>
<pre>{html.escape(json.dumps(run.meta.get('config', {}), indent=2, sort_keys=True))}</pre>
</body></html>"""
    path = run.folder / "report.html"
    path.write_text(page, encoding="utf-8")
    return path


def mixed_trajectories(runs: list[Run]) -> str | None:
    """A warning when the runs did not all follow the same trajectory (None when they did)."""
    names = sorted({r.trajectory for r in runs})
    if len(names) < 2:
        return None
    return f"the runs follow different trajectories ({', '.join(names)}): their errors and metrics are not comparable"


def mixed_sample_intervals(runs: list[Run]) -> str | None:
    """A warning when the runs' chattering was taken at different sample intervals (None when not)."""
    return metrics_mod.mixed_sample_intervals({r.label: r.metrics.get("chattering_sample_ms") for r in runs})


def _link(target: Path, page_dir: Path) -> str:
    """A relative URL from a page in page_dir to target: the pages still link after the runs and
    comparisons folders are moved or copied together (a file:// path would not)."""
    try:
        rel = os.path.relpath(target.resolve(), page_dir.resolve())
    except ValueError:  # (another drive, on Windows: no relative path there)
        return target.resolve().as_uri()
    return urllib.parse.quote(Path(rel).as_posix())


def comparison_page(runs: list[Run], out_dir: Path, notes: list[str] = ()) -> Path:
    """Overlays and the table of several runs into out_dir/comparison.html; `notes` (e.g. the
    folders skipped) are shown with the runs' own warnings."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import AXIS_NAMES, moving_axes

    out_dir.mkdir(parents=True, exist_ok=True)
    mixed = mixed_trajectories(runs)
    warnings = [w for w in (mixed, mixed_sample_intervals(runs)) if w]
    warnings += [f"{r.folder.name}: {w}" for r in runs for w in r.warnings] + list(notes)
    figs = []
    for name, base, ylabel in (("overlay_angle.png", "theta", "output angle (rad)"),
                               ("overlay_error.png", "error", "error theta_o - theta_ref (rad)"),
                               ("overlay_force.png", "u", "control force (N)")):
        fig, ax = plt.subplots(figsize=(9, 4))
        for i, r in enumerate(runs):
            ref, t = r.axis("ref"), r.series["t_s"]
            axes = moving_axes(ref)  # (a circle: both axes, the second dotted)
            for k, a in enumerate(axes):
                tag = f", {AXIS_NAMES[a]}" if len(axes) > 1 else ""
                y = {"theta": r.theta[:, a], "error": r.theta[:, a] - ref[:, a], "u": r.axis("u", "n")[:, a]}[base]
                line, = ax.plot(t, y, ":" if k else "-", label=r.label + tag, zorder=3)
                if base == "theta" and (mixed or i == 0):  # one reference if they share it, else each run's own
                    # (wide and pale beneath the outputs: an output that follows it stays visible on it)
                    ax.plot(t, ref[:, a], "--", color=line.get_color() if mixed else "k", alpha=0.35, linewidth=2.5,
                            zorder=2, label=(f"reference ({r.trajectory})" if mixed else "reference") + tag)
        ax.set(xlabel="time (s)", ylabel=ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)  # (beside the data)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        figs.append(out_dir / name)
    imgs = "".join(f"<img class='plot' alt='{p.name}' src='{_png_data_url(p)}'>" for p in figs)
    links = "".join(f"<li><a href='{html.escape(_link(r.folder / 'report.html', out_dir))}'>{html.escape(r.label)}</a>"
                    f" ({html.escape(r.status)})</li>" for r in runs)
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>wristctl comparison</title>
<style>{_STYLE}</style>{_SCRIPT}</head><body><h1>Comparison of {len(runs)} runs</h1>{_warnings_html(warnings)}
{_metrics_table([(r.label, r.metrics) for r in runs] + _paper_rows(runs))}
<div class="figs">{imgs}</div><h2>Runs</h2><ul>{links}</ul></body></html>"""
    path = out_dir / "comparison.html"
    path.write_text(page, encoding="utf-8")
    return path
