"""`wristctl report RUN...`: metrics, the paper's figures and an HTML page per run; with several
runs, overlays and a comparison table."""
from __future__ import annotations

import json
from pathlib import Path

import click

from .report import ReportError, comparison_page, load_run, run_page

EPILOG = """\b
Examples:
  wristctl report runs/20261214-101500-ulnar-30-smc-paper
  wristctl report runs/*-ulnar-30-* --out runs/compare-ulnar   # overlays + comparison.html
  wristctl report RUN --json                                     # the metrics as JSON
"""


@click.command("report", epilog=EPILOG)
@click.argument("runs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "out_dir", default=None, type=click.Path(file_okay=False, path_type=Path),
              help="folder for the comparison of several runs (default: runs/comparison-<first run>)")
@click.option("--json", "as_json", is_flag=True, help="print the metrics of each run as JSON lines")
def report(runs, out_dir, as_json):
    """Report one or more run folders (from wristctl sim or wristctl run)."""
    loaded = []
    for folder in runs:
        try:
            loaded.append(load_run(folder))
        except (ReportError, OSError, KeyError, ValueError) as exc:
            raise click.ClickException(f"{folder}: {exc}") from None
    for r in loaded:
        page = run_page(r)
        if as_json:
            click.echo(json.dumps({"run": str(r.folder), "status": r.status, **r.metrics}, default=lambda o: None))
        else:
            note = "" if r.status == "ok" else f"  [{r.status}]"
            click.echo(f"{r.folder}: RMSE {r.metrics.get('rmse_rad', float('nan')):.4g} rad, "
                       f"settling {r.metrics.get('settling_time_s') or float('nan'):.3g} s, "
                       f"sse {r.metrics.get('steady_state_error_rad', float('nan')):.3g} rad{note}\n  {page}")
    if len(loaded) > 1:
        out = out_dir or loaded[0].folder.parent / f"comparison-{loaded[0].folder.name}"
        page = comparison_page(loaded, out)
        if not as_json:
            click.echo(f"comparison: {page}")
