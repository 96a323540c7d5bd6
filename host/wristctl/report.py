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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import metrics as metrics_mod
from .config import ConfigError, WristConfig, load_config, parse_config
from .runs import read_timeseries


class ReportError(ValueError):
    pass


@dataclass
class Run:
    folder: Path
    meta: dict
    series: dict[str, np.ndarray]
    metrics: dict
    cfg: WristConfig

    @property
    def label(self) -> str:
        m = self.meta
        return f"{self.folder.name} ({m.get('controller', '?')}, {m.get('trajectory', '?')})"

    @property
    def status(self) -> str:
        return str(self.meta.get("status", "unknown"))

    def axis(self, base: str, unit: str = "rad") -> np.ndarray:
        return np.column_stack([self.series[f"{base}_u_{unit}"], self.series[f"{base}_f_{unit}"]])


def load_run(folder: Path) -> Run:
    folder = Path(folder)
    if not (folder / "timeseries.csv").is_file():
        raise ReportError(f"{folder}: not a run folder (no timeseries.csv)")
    try:
        meta = json.loads((folder / "meta.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        meta = {"status": f"meta.json unreadable: {exc}"}
    series = read_timeseries(folder)
    if len(series["t_s"]) < 2:
        raise ReportError(f"{folder}: fewer than 2 samples recorded")
    try:
        cfg = parse_config(meta["config"], source=f"{folder}/meta.json") if "config" in meta else load_config()
    except ConfigError:
        cfg = load_config()
    m = {}
    mp = folder / "metrics.json"
    if mp.is_file():
        try:
            m = json.loads(mp.read_text())
        except json.JSONDecodeError:
            m = {}
    if not m:  # a run that ended before its metrics were written: compute them from what it has
        # (over the trajectory's duration, as the run would have: a device run also records its stop)
        try:
            duration = float(meta.get("duration_s", math.inf))
        except (TypeError, ValueError):
            duration = math.inf
        keep = np.asarray(series["t_s"]) <= duration + 1e-9
        ref = np.column_stack([series["ref_u_rad"], series["ref_f_rad"]])[keep]
        theta = np.column_stack([series["theta_u_rad"], series["theta_f_rad"]])[keep]
        u = np.column_stack([series["u_u_n"], series["u_f_n"]])[keep]
        m = metrics_mod.compute(np.asarray(series["t_s"])[keep], theta, ref, u)
        m["computed_from_partial_run"] = True
    return Run(folder, meta, series, m, cfg)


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


def _metrics_table(rows: list[tuple[str, dict]]) -> str:
    head = "".join(f"<th>{html.escape(label)}</th>" for _, label in _METRIC_LABELS)
    body = "".join(
        f"<tr><td class='k'>{html.escape(name)}</td>" + "".join(f"<td>{_fmt(m.get(k))}</td>" for k, _ in _METRIC_LABELS) + "</tr>"
        for name, m in rows
    )
    return f"<table><tr><th>run</th>{head}</tr>{body}</table>"


_METRIC_LABELS = (
    ("rmse_rad", "RMSE (rad)"),
    ("settling_time_s", "settling time (s)"),
    ("steady_state_error_rad", "steady-state error (rad)"),
    ("overshoot_rad", "overshoot (rad)"),
    ("chattering", "chattering (N/s)"),
    ("peak_force_n", "peak force (N)"),
)


def run_page(run: Run) -> Path:
    """Write the paper's figures (if missing) and report.html into the run folder."""
    from .plots import FIGURES, paper_figures

    if not all((run.folder / f).is_file() for f in FIGURES):
        paper_figures(run.folder, run.series["t_s"], run.axis("ref"), run.axis("theta"), run.axis("u", "n"), run.cfg,
                      title=run.label)
    status = run.status
    status_html = (f"<p>status: <b>{html.escape(status)}</b></p>" if status == "ok"
                   else f"<p class='bad'>this run did not end normally: {html.escape(status)}; "
                        f"reported from the {len(run.series['t_s'])} samples it recorded</p>")
    imgs = "".join(f"<img class='plot' alt='{f}' src='{_png_data_url(run.folder / f)}'>" for f in FIGURES)
    meta = {k: v for k, v in run.meta.items() if k != "config"}
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>wristctl run {html.escape(run.folder.name)}</title>
<style>{_STYLE}</style>{_SCRIPT}</head><body>
<h1>Run {html.escape(run.folder.name)}</h1>{status_html}
<h2>Metrics</h2>{_metrics_table([(run.folder.name, run.metrics), *metrics_mod.PAPER_TABLE_2.items()])}
<h2>Figures</h2><div class="figs">{imgs}</div>
<h2>Metadata</h2><pre>{html.escape(json.dumps(meta, indent=2, sort_keys=True, default=str))}</pre>
<h2>Wrist config ({html.escape(str(run.meta.get('config_hash', '')))})</h2>
<pre>{html.escape(json.dumps(run.meta.get('config', {}), indent=2, sort_keys=True))}</pre>
</body></html>"""
    path = run.folder / "report.html"
    path.write_text(page, encoding="utf-8")
    return path


def comparison_page(runs: list[Run], out_dir: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    figs = []
    for name, base, unit, ylabel in (("overlay_angle.png", "theta", "rad", "output angle (rad)"),
                                     ("overlay_error.png", None, None, "error theta_o - theta_ref (rad)"),
                                     ("overlay_force.png", "u", "n", "control force (N)")):
        fig, ax = plt.subplots(figsize=(7, 4))
        for i, r in enumerate(runs):
            a = int(np.argmax(np.max(np.abs(r.axis("ref")), axis=0)))
            t = r.series["t_s"]
            if base is None:
                y = r.axis("theta")[:, a] - r.axis("ref")[:, a]
            else:
                y = r.axis(base, unit)[:, a]
            ax.plot(t, y, label=r.label)
            if base == "theta" and i == 0:
                ax.plot(t, r.axis("ref")[:, a], "k--", label="reference")
        ax.set(xlabel="time (s)", ylabel=ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        figs.append(out_dir / name)
    imgs = "".join(f"<img class='plot' alt='{p.name}' src='{_png_data_url(p)}'>" for p in figs)
    links = "".join(f"<li><a href='{html.escape(str((r.folder / 'report.html').resolve().as_uri()))}'>{html.escape(r.label)}</a>"
                    f" ({html.escape(r.status)})</li>" for r in runs)
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>wristctl comparison</title>
<style>{_STYLE}</style>{_SCRIPT}</head><body><h1>Comparison of {len(runs)} runs</h1>
{_metrics_table([(r.label, r.metrics) for r in runs] + list(metrics_mod.PAPER_TABLE_2.items()))}
<div class="figs">{imgs}</div><h2>Runs</h2><ul>{links}</ul></body></html>"""
    path = out_dir / "comparison.html"
    path.write_text(page, encoding="utf-8")
    return path
