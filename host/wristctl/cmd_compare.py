"""`wristctl compare`: every controller on a benchmark set, nominal and disturbed, in the layout of
the paper's Table 2, with the paper's own rows for reference."""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import click
import numpy as np

from .cli_types import as_click_error, exit_interrupted, load_config_or_exit, warn_gains_config
from .config import HOST_ONLY_CONTROLLERS, ConfigError
from .firmware.tables import CONTROLLER_IDS
from .progress import runs_progress
from .metrics import (KEYS as METRIC_KEYS, KIND_KEYS, NOT_SETTLED, PAPER_TABLE_2, SS_WINDOW_S, mixed_sample_intervals,
                      never_settled)
from .runs import jsonable
from .sim.plant import PlantOptions
from .sweep import Job, Sweeper
from .trajectories import TrajectoryError, get_trajectory

CONTROLLERS = (*CONTROLLER_IDS, *HOST_ONLY_CONTROLLERS)  # the firmware's, then mpc: host-only, reference engine
BENCHMARKS = ("ulnar-30", "radial-30", "ramp", "sine:freq_hz=0.5", "sine:freq_hz=1", "circle")
COLUMNS = ("rmse_rad", "settling_time_s", "steady_state_error_rad", "chattering", "chattering_hf", "peak_force_n")
HEADINGS = ("RMSE (rad)", "settling (s)", "sse (rad)", "chatter (N/s)", "chat>50Hz (N/s)", "peak F (N)")


@dataclass(frozen=True)
class Condition:
    name: str
    plant: PlantOptions = PlantOptions()
    camera: object = "ideal"  # "ideal" or a dict for the firmware engine's camera model


CONDITIONS = (
    Condition("nominal"),
    Condition("springs 30% softer", PlantOptions(stiffness_scale=0.7)),
    Condition("springs 20% stiffer", PlantOptions(stiffness_scale=1.2)),
    Condition("50 g payload", PlantOptions(payload_kg=0.05)),
    Condition("camera 30 Hz, 60 ms", camera={"rate_hz": 30.0, "latency_s": 0.060, "noise_deg": 0.0}),
    Condition("camera noise 0.3 deg", camera={"rate_hz": 60.0, "latency_s": 0.030, "noise_deg": 0.3}),
)


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and (math.isnan(v) or math.isinf(v))):
        return "n/a"
    return f"{v:.4g}"


KIND_MIXED = "mixed"  # a mean over benchmarks of which some rest and some track at the end
TRACKING_NOTE = (f"* tracking: the reference still moves at the end (settling within the tracking band; sse over "
                 f"the last {SS_WINDOW_S:g} s of tracking)")


def _cell(m: dict, c: str) -> str:
    """A figure, marked * where it is a tracking one (a reference still moving at the end)."""
    if c == "settling_time_s" and never_settled(m):
        return NOT_SETTLED
    kind = {"settling_time_s": m.get("settling_kind"), "steady_state_error_rad": m.get("steady_state_kind")}.get(c)
    text = _fmt(m.get(c))
    return text + "*" if kind in ("tracking", KIND_MIXED) and text != "n/a" else text


def _table(rows: list[tuple[str, dict]]) -> str:
    head = f"{'controller':<26}" + "".join(f"{c:>16}" for c in HEADINGS)
    lines = [head, "-" * len(head)]
    for label, m in rows:
        lines.append(f"{label:<26}" + "".join(f"{_cell(m, c):>16}" for c in COLUMNS))
    ms = {m.get("chattering_sample_ms") for _, m in rows} - {None}  # (the paper's rows have none)
    ms = {v for v in ms if math.isfinite(v)}
    if len(ms) == 1:
        lines.append(f"chatter and chat>50Hz taken at {next(iter(ms)):.3g} ms samples")
    if any(m.get(k) in ("tracking", KIND_MIXED) for _, m in rows for k in KIND_KEYS):
        lines.append(TRACKING_NOTE)
    return "\n".join(lines)


def _shared(values, mixed=KIND_MIXED):
    """The one value all runs of a row share (None when none has one), else `mixed`."""
    distinct = {v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))}
    return next(iter(distinct)) if len(distinct) == 1 else (mixed if distinct else None)


def monte_carlo_jobs(base: list[Job], n: int, seed: int) -> list[Job]:
    """n draws of a plant spread per job: springs 0.7 .. 1.2 x, payload 0 .. 50 g."""
    rng = np.random.default_rng(seed)
    out = []
    for j in base:
        for k in range(n):
            p = PlantOptions(stiffness_scale=float(rng.uniform(0.7, 1.2)), payload_kg=float(rng.uniform(0.0, 0.05)))
            out.append(replace(j, plant=p, tag=f"{j.tag}|mc{k}"))
    return out


def _read_gains(path: Path, cfg) -> tuple[str, dict]:
    """A tune result's controller and gains, checked against the controller's gain names."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise click.BadParameter(f"{path}: not a JSON file ({exc})", param_hint="--gains") from None
    if not (isinstance(data, dict) and isinstance(data.get("controller"), str) and isinstance(data.get("gains"), dict)):
        raise click.BadParameter(f"{path}: not a tune result (no controller and gains; wristctl tune --out writes one)",
                                 param_hint="--gains")
    try:
        gains = {k: float(v) for k, v in data["gains"].items()}
        cfg.gains_for(data["controller"], gains)
    except (TypeError, ValueError) as exc:  # a ConfigError too: an unknown controller or gain
        raise click.BadParameter(f"{path}: {exc}", param_hint="--gains") from None
    warn_gains_config(path, data, cfg)
    return data["controller"], gains


def _bar_chart(path: Path, summary: dict, conditions: list[str], controllers: list[str], benchmark: str,
               draws: int = 0) -> None:
    """RMSE and steady-state error bars; with `draws` (Monte Carlo) each bar is the mean over them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / len(controllers)
    x = np.arange(len(conditions))
    for i, c in enumerate(controllers):
        for ax, key, label in ((axes[0], "rmse_rad", "RMSE (rad)"), (axes[1], "steady_state_error_rad", "steady-state error (rad)")):
            vals = [summary[cond][c][key] for cond in conditions]
            # (a log axis: the figures span four decades; each bar carries its value, so that a
            # short one is read, not guessed)
            bars = ax.bar(x + i * width, vals, width, label=c)
            ax.bar_label(bars, fmt="%.1e", fontsize=6, rotation=90, padding=2)
            ax.set_ylabel(label)
            ax.set_yscale("log")
    for ax in axes:
        # (a decade below the smallest bar: on a log axis the default puts the axis at it, and that
        # bar looks like nothing)
        pos = [b.get_height() for b in ax.patches if b.get_height() > 0 and np.isfinite(b.get_height())]
        if pos:
            ax.set_ylim(min(pos) / 10, max(pos) * 4)
        ax.set_xticks(x + width * (len(controllers) - 1) / 2)
        ax.set_xticklabels(conditions, rotation=25, ha="right", fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    of_draws = f", mean over {draws} plant draws" if draws else ""
    fig.suptitle(f"controllers on {benchmark}{of_draws} (lower is better; log scale)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


EPILOG = """\b
Examples:
  wristctl compare                          # Table 2 layout, every condition, on ulnar-30 and the set
  wristctl compare --json > compare.json   # progress stays on stderr (--quiet: none)
  wristctl compare -c smc -c smc-paper --condition nominal --benchmark ulnar-30
  wristctl compare --monte-carlo 50 --seed 1 --chart compare.png
  wristctl compare --scheduler tcp://cluster:8786
"""


@click.command("compare", epilog=EPILOG)
@click.option("--controller", "-c", "controllers", multiple=True, type=click.Choice(CONTROLLERS),
              help="controllers to compare (default: all)")
@click.option("--benchmark", "-b", "benchmarks", multiple=True, help=f"trajectories (default: {', '.join(BENCHMARKS)})")
@click.option("--condition", "conditions", multiple=True, type=click.Choice([c.name for c in CONDITIONS]),
              help="conditions (default: all)")
@click.option("--engine", default="firmware", show_default=True, type=click.Choice(["firmware", "reference"]))
@click.option("--monte-carlo", "mc", default=0, show_default=True, type=click.IntRange(0, 100000),
              help="draws of a plant spread (springs 0.7-1.2 x, payload 0-50 g) per run: mean and 95th percentile")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--gains", "gain_files", multiple=True, type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="tune result files (wristctl tune --out) to use for their controller")
@click.option("--config", "config_path", default=None)
@click.option("--workers", default=None, type=click.IntRange(min=1), help="local processes (default: all cores)")
@click.option("--scheduler", default=None, help="Dask scheduler address")
@click.option("--chart", "chart_path", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="write a PNG bar chart (RMSE and steady-state error per condition)")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object (progress stays on stderr)")
@click.option("--quiet", "-q", is_flag=True, help="no progress on stderr")
def compare(controllers, benchmarks, conditions, engine, mc, seed, gain_files, config_path, workers, scheduler,
            chart_path, as_json, quiet):
    """Compare controllers on a benchmark set under nominal and disturbed conditions."""
    cfg = load_config_or_exit(config_path)
    controllers = list(controllers) or list(CONTROLLERS)
    benchmarks = list(benchmarks) or list(BENCHMARKS)
    for b in benchmarks:
        try:
            get_trajectory(b, cfg)
        except TrajectoryError as exc:
            raise as_click_error(exc, "--benchmark", prefix=f"--benchmark {b}: ") from None
    conds = [c for c in CONDITIONS if not conditions or c.name in conditions]
    if engine == "reference":
        dropped = [c.name for c in conds if c.camera != "ideal"]
        conds = [c for c in conds if c.camera == "ideal"]
        if dropped and not quiet:
            click.echo(f"note: the reference engine has no camera model; skipped: {', '.join(dropped)}", err=True)
    gains: dict[str, dict] = {}
    for f in gain_files:
        c, g = _read_gains(f, cfg)
        if c not in controllers:
            click.echo(f"wristctl compare: warning: --gains {f} is for {c}, which this comparison does not run "
                       f"(add -c {c}): not used", err=True)
        gains[c] = g
    if engine == "firmware":  # the firmware's numbers for this config: a config it cannot hold fails here, not per run
        from .firmware.tables import derive

        for c in controllers:
            if c not in HOST_ONLY_CONTROLLERS:
                try:
                    derive(cfg, c, gains.get(c) or None)
                except (ConfigError, ValueError) as exc:
                    raise click.ClickException(f"{c} in the firmware engine: {exc}") from None
    if chart_path:
        try:
            chart_path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise click.ClickException(f"--chart {chart_path}: {exc}") from None
    jobs = [Job(b, c, gains.get(c, {}), cond.plant, cond.camera, engine, tag=f"{cond.name}|{c}|{b}")
            for cond in conds for c in controllers for b in benchmarks]
    if mc:
        jobs = monte_carlo_jobs(jobs, mc, seed)
    if not quiet:
        click.echo(f"compare: {len(controllers)} controllers x {len(benchmarks)} benchmarks x {len(conds)} conditions"
                   + (f" x {mc} Monte Carlo draws" if mc else "") + f" = {len(jobs)} runs", err=True)
    try:
        sw = Sweeper(cfg, workers=workers, scheduler=scheduler)
    except RuntimeError as exc:
        raise click.ClickException(str(exc)) from None
    t0 = time.monotonic()
    try:
        with sw, runs_progress(len(jobs), "compare", quiet=quiet) as shown:
            results = sw.run(jobs, shown)
    except RuntimeError as exc:  # a broken worker pool or cluster
        raise click.ClickException(str(exc)) from None
    except KeyboardInterrupt:
        exit_interrupted(f"\ncompare interrupted after {time.monotonic() - t0:.1f} s: {sw.completed} of {len(jobs)} "
                         "runs done; nothing written (no table, JSON or chart)")
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        cond, c, b = r["tag"].split("|")[:3]
        groups.setdefault((cond, c, b), []).append(r)

    def agg(rs: list[dict], q: str) -> dict:
        out = {}
        for k in METRIC_KEYS:  # (every metric of sim --json; the table prints COLUMNS of them)
            v = np.array([r.get(k, math.nan) for r in rs], dtype=float)
            v = v[np.isfinite(v)]
            out[k] = (float(np.mean(v)) if q == "mean" else float(np.percentile(v, 95))) if len(v) else float("nan")
        if q != "mean":  # (the counts belong to the row, not to a percentile)
            return out
        for k in KIND_KEYS:  # (they follow from the reference: one benchmark's runs share them)
            out[k] = _shared(r.get(k) for r in rs)
        out["chattering_sample_ms"] = _shared((r.get("chattering_sample_ms") for r in rs), mixed=None)
        out["failed_runs"] = sum(1 for r in rs if r.get("failed"))
        na = {r["not_applicable"] for r in rs if r.get("not_applicable")}
        if na:
            out["not_applicable"] = "; ".join(sorted(na))
        return out

    rows = []
    for (cond, c, b), rs in groups.items():
        row = {"condition": cond, "controller": c, "benchmark": b, **agg(rs, "mean")}
        if mc:
            row["p95"] = agg(rs, "p95")
            row["draws"] = len(rs)
        rows.append(row)
    mixed_ms = mixed_sample_intervals({r["tag"]: r.get("chattering_sample_ms") for r in results})
    if mixed_ms:
        click.echo(f"compare: warning: {mixed_ms}", err=True)
    main_bench = benchmarks[0]
    summary = {cond.name: {c: next(r for r in rows if r["condition"] == cond.name and r["controller"] == c and r["benchmark"] == main_bench)
                           for c in controllers} for cond in conds}
    if chart_path:
        _bar_chart(chart_path, summary, [c.name for c in conds], controllers, main_bench, mc)
    if as_json:
        click.echo(json.dumps(jsonable({"engine": engine, "config_hash": cfg.hash, "monte_carlo": mc, "rows": rows,
                                         "paper_table_2": PAPER_TABLE_2}), allow_nan=False))
        return
    for cond in conds:
        click.echo(f"\n{main_bench}, {cond.name}" + (" (mean over draws)" if mc else ""))
        table_rows = [(c + (" (host-only)" if c in HOST_ONLY_CONTROLLERS else ""), summary[cond.name][c]) for c in controllers]
        if cond.name == "nominal" and main_bench == "ulnar-30":  # (the paper measured that benchmark only)
            table_rows += list(PAPER_TABLE_2.items())
        click.echo(_table(table_rows))
        if mc:
            click.echo(f"\n{main_bench}, {cond.name} (95th percentile over draws)")
            click.echo(_table([(c + (" (host-only)" if c in HOST_ONLY_CONTROLLERS else ""), summary[cond.name][c]["p95"])
                               for c in controllers]))
    if len(benchmarks) > 1:
        nominal = conds[0].name
        click.echo(f"\nmean over the benchmark set ({', '.join(benchmarks)}), {nominal}:")

        def mean_row(c: str) -> dict:
            rs = [r for r in rows if r["controller"] == c and r["condition"] == nominal]
            return {**{k: float(np.mean([r[k] for r in rs])) for k in COLUMNS},
                    **{k: _shared(r.get(k) for r in rs) for k in KIND_KEYS},
                    "chattering_sample_ms": _shared((r.get("chattering_sample_ms") for r in rs), mixed=None)}

        click.echo(_table([(c, mean_row(c)) for c in controllers]))
    if chart_path:
        click.echo(f"\nchart: {chart_path}")
