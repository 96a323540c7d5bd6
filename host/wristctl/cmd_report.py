"""`wristctl report RUN...`: metrics, the paper's figures and an HTML page per run; with several
runs, overlays and a comparison table."""
from __future__ import annotations

import json
import math
from pathlib import Path

import click

from . import metrics as metrics_mod
from .report import (NotARun, ReportError, comparison_page, load_run, mixed_sample_intervals, mixed_trajectories,
                     run_page, status_note)
from .runs import jsonable

DEFAULT_COMPARISONS = Path("comparisons")  # beside runs/, not in it: `wristctl report runs/*` never meets one

EPILOG = """\b
Examples:
  wristctl report runs/20261214-101500-ulnar-30-smc-paper
  wristctl report runs/*-ulnar-30-* --out comparisons/ulnar   # overlays + comparison.html
  wristctl report RUN --json                                  # the metrics as JSON
\b
A folder that is not a run is reported on stderr and skipped (a comparison folder, with a
note); the others are still reported, and the exit code is 1 if any folder was bad.
"""


def _num(m: dict, key: str) -> float:
    v = m.get(key)
    return float("nan") if v is None else v


@click.command("report", epilog=EPILOG)
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--out", "out_dir", default=None, type=click.Path(file_okay=False, path_type=Path),
              help=f"folder for the comparison of several runs (default: {DEFAULT_COMPARISONS}/comparison-<first run>, "
                   "in the current folder; created if missing)")
@click.option("--json", "as_json", is_flag=True, help="print the metrics of each run as JSON lines")
def report(runs, out_dir, as_json):
    """Report one or more run folders (from wristctl sim or wristctl run)."""
    loaded, notes, failed = [], [], False

    def warn(text):
        click.echo(f"wristctl report: {text}", err=True)

    for folder in runs:
        try:
            run = load_run(folder)
            page = run_page(run)
        except NotARun as exc:
            warn(str(exc))
            notes.append(str(exc))
            continue
        except ReportError as exc:
            warn(str(exc))
            notes.append(f"{exc} (not reported)")
            failed = True
            continue
        except (OSError, ValueError) as exc:
            warn(f"{folder}: {exc}")
            notes.append(f"{folder}: {exc} (not reported)")
            failed = True
            continue
        loaded.append(run)
        for w in run.warnings:
            warn(f"{folder}: {w}")
        if as_json:
            extra = {"data_truncated": run.data_truncated, **({"warnings": run.warnings} if run.warnings else {})}
            out = {"run": str(run.folder), "status": run.status, **run.metrics, **extra}
            click.echo(json.dumps(jsonable(out), allow_nan=False))
        else:
            note = "; ".join(filter(None, [status_note(run.status), "see the warnings" if run.warnings else ""]))
            def fig(key, spec, unit):  # (a metric that does not exist, e.g. a settling time never reached: n/a)
                v = _num(run.metrics, key)
                return f"{v:{spec}} {unit}" if math.isfinite(v) else "n/a"

            m = run.metrics
            settling = (metrics_mod.NOT_SETTLED if metrics_mod.never_settled(m) else
                        f"{metrics_mod.settling_label(m).replace('settling time', 'settling')} {fig('settling_time_s', '.3g', 's')}")
            sse = metrics_mod.steady_state_label(m).replace("steady-state error", "sse")
            chattering = fig("chattering", ".3g", "N/s")
            chattering += metrics_mod.sample_ms_text(m.get("chattering_sample_ms")) if chattering != "n/a" else ""
            click.echo(f"{run.folder}: RMSE {fig('rmse_rad', '.4g', 'rad')}, {settling}, "
                       f"{sse} {fig('steady_state_error_rad', '.3g', 'rad')}, chattering {chattering}"
                       f"{f'  [{note}]' if note else ''}\n  {page}")
    if len(loaded) > 1:
        for mixed in (mixed_trajectories(loaded), mixed_sample_intervals(loaded)):
            if mixed:
                warn(mixed)
        out = out_dir or DEFAULT_COMPARISONS / f"comparison-{loaded[0].folder.name}"
        try:
            page = comparison_page(loaded, out, notes)
        except OSError as exc:
            raise click.ClickException(f"--out {out}: cannot write the comparison there ({exc.strerror or exc})") from None
        if not as_json:
            click.echo(f"comparison: {page}")
    if failed or not loaded:
        raise click.ClickException("some folders were not reported (above)" if loaded else "no run reported")
