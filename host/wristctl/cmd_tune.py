"""`wristctl tune`: gains by particle swarm (or differential evolution) on SIL runs."""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import click
import numpy as np

from .config import ConfigError, load_config
from .runs import write_json
from .sim.plant import PlantOptions
from .sweep import Sweeper
from .tuning import pso
from .tuning.objective import Objective, Scenario, tuned_gains

EPILOG = """\b
Examples:
  wristctl tune --controller smc-paper --start 1,1,1          # the paper's PSO, from (1, 1, 1)
  wristctl tune --controller pid --particles 20 --iterations 30 --out pid.json
  wristctl tune -c smc-paper -t ulnar-30 -t sine --stiffness-scale 1 --stiffness-scale 0.7   # robust
  wristctl tune --resume tune-smc-paper.json --iterations 80   # carry on where a run stopped
  wristctl tune --method de --seed 3
  wristctl sim --gains tune-smc-paper.json                      # use the result
"""


def _parse_bounds(items, names, defaults):
    bounds = dict(defaults)
    for item in items:
        key, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        try:
            if not (eq and colon) or key not in names:
                raise ValueError
            bounds[key] = (float(lo), float(hi))
        except ValueError:
            raise click.BadParameter(f"{item!r}: expected NAME=LO:HI with NAME one of {', '.join(names)}",
                                     param_hint="--bounds") from None
        if not bounds[key][0] < bounds[key][1]:
            raise click.BadParameter(f"{item!r}: LO must be below HI", param_hint="--bounds")
    return bounds


def _parse_start(text, names):
    if text is None:
        return None
    parts = [p for p in text.split(",") if p]
    try:
        if all("=" in p for p in parts):
            d = {k: float(v) for k, v in (p.split("=", 1) for p in parts)}
            return np.array([d[n] for n in names])
        vals = [float(p) for p in parts]
    except (ValueError, KeyError):
        raise click.BadParameter(f"{text!r}: give {len(names)} numbers ({', '.join(names)}) or NAME=VALUE,...",
                                 param_hint="--start") from None
    if len(vals) != len(names):
        raise click.BadParameter(f"{text!r}: give {len(names)} numbers ({', '.join(names)})", param_hint="--start")
    return np.array(vals)


@click.command("tune", epilog=EPILOG)
@click.option("--controller", "-c", default="smc-paper", show_default=True,
              type=click.Choice(["smc-paper", "smc-sgn", "smc", "pid"]))
@click.option("--method", default="pso", show_default=True, type=click.Choice(["pso", "de"]),
              help="pso: particle swarm (numpy); de: scipy's differential evolution")
@click.option("--particles", default=30, show_default=True, type=click.IntRange(2, 10000))
@click.option("--iterations", default=50, show_default=True, type=click.IntRange(1, 100000))
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--start", default=None, help="start gains, e.g. 1,1,1 or p1=1,p2=1,p3=1 (one particle starts there)")
@click.option("--bounds", multiple=True, help="NAME=LO:HI, per gain (defaults are printed)")
@click.option("--trajectory", "-t", "trajectories", multiple=True, help="trajectory to tune on (repeat for several)")
@click.option("--stiffness-scale", "stiffness", multiple=True, type=float, help="plant variation (repeat for several)")
@click.option("--payload", "payloads", multiple=True, type=float, help="tip payload variation in kg (repeat)")
@click.option("--camera", default="ideal", show_default=True, type=click.Choice(["ideal", "realistic"]))
@click.option("--chatter-weight", default=1e-3, show_default=True, type=float,
              help="cost = mean(RMSE + weight * chattering) over the scenarios")
@click.option("--engine", default="firmware", show_default=True, type=click.Choice(["firmware", "reference"]))
@click.option("--config", "config_path", default=None, help="wrist config TOML")
@click.option("--workers", default=None, type=int, help="local processes (default: all cores)")
@click.option("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
@click.option("--out", "out_path", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="result file (default: tune-CONTROLLER.json); written after every generation")
@click.option("--resume", "resume_path", default=None, type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="continue from a result file written by an earlier run (pso only)")
@click.option("--json", "as_json", is_flag=True, help="print the result as one JSON object")
def tune(controller, method, particles, iterations, seed, start, bounds, trajectories, stiffness, payloads, camera,
         chatter_weight, engine, config_path, workers, scheduler, out_path, resume_path, as_json):
    """Tune a controller's gains on the SIL engine (the firmware's fixed-point code)."""
    try:
        cfg = load_config(config_path)
    except ConfigError as exc:
        raise click.ClickException(str(exc)) from None
    resumed = None
    if resume_path:
        resumed = json.loads(resume_path.read_text())
        if resumed.get("method") != "pso" or "state" not in resumed:
            raise click.ClickException(f"{resume_path}: not a resumable PSO result")
        controller = resumed["controller"]
        s = resumed["settings"]
        trajectories, stiffness, payloads = s["trajectories"], s["stiffness_scales"], s["payloads_kg"]
        camera, chatter_weight, engine, method = s["camera"], s["chatter_weight"], s["engine"], "pso"
    defaults = tuned_gains(controller)
    names = list(defaults)
    bnd = (dict(zip(names, map(tuple, resumed["settings"]["bounds"]))) if resumed
           else _parse_bounds(bounds, names, defaults))
    lo = np.array([bnd[n][0] for n in names])
    hi = np.array([bnd[n][1] for n in names])
    x0 = _parse_start(start, names)
    trajectories = list(trajectories) or ["ulnar-30"]
    stiffness = list(stiffness) or [1.0]
    payloads = list(payloads) or [0.0]
    scenarios = [Scenario(t, PlantOptions(stiffness_scale=k, payload_kg=p), camera)
                 for t in trajectories for k in stiffness for p in payloads]
    out_path = out_path or resume_path or Path(f"tune-{controller}.json")
    settings = {"trajectories": trajectories, "stiffness_scales": stiffness, "payloads_kg": payloads,
                "camera": camera, "chatter_weight": chatter_weight, "engine": engine,
                "bounds": [list(bnd[n]) for n in names], "particles": particles, "iterations": iterations,
                "seed": seed, "gain_names": names, "config_hash": cfg.hash}
    if resumed:
        settings = {**resumed["settings"], "iterations": iterations}
    t0 = time.monotonic()
    with Sweeper(cfg, workers=workers, scheduler=scheduler) as sweeper:
        objective = Objective(cfg, controller, names, scenarios, chatter_weight, engine, sweeper)
        if not as_json:
            click.echo(f"tuning {controller} ({', '.join(f'{n} in [{bnd[n][0]:g}, {bnd[n][1]:g}]' for n in names)}) "
                       f"by {method} on {len(scenarios)} scenario(s), {sweeper.workers} worker(s)", err=True)

        def save(best_x, best_f, state=None, done=False):
            write_json(out_path, {"controller": controller, "method": method,
                                  "gains": dict(zip(names, map(float, best_x))), "cost": best_f,
                                  "evaluations": objective.evaluations, "elapsed_s": time.monotonic() - t0,
                                  "finished": done, "settings": settings,
                                  **({"state": state.to_json()} if state is not None else {})})

        if method == "pso":
            state = pso.SwarmState.from_json(resumed["state"]) if resumed else None
            total = iterations
            with click.progressbar(length=total, label="pso", show_pos=True, file=sys.stderr,
                                   item_show_func=lambda s: s) as bar:
                if state is not None:
                    bar.update(min(state.iteration, total))

                def progress(st):
                    save(st.gbest_x, st.gbest_f, st)
                    bar.update(1 if st.iteration > 0 else 0, f"best cost {st.gbest_f:.6g}")
                    return False

                state = pso.minimize(objective, lo, hi, particles, iterations, seed, x0, state, progress)
            best_x, best_f = state.gbest_x, state.gbest_f
            save(best_x, best_f, state, done=True)
        else:
            from scipy.optimize import differential_evolution

            popsize = max(1, math.ceil(particles / len(names)))
            gen = {"n": 0}

            def cb(*args, **kwargs):
                gen["n"] += 1
                if not as_json:
                    click.echo(f"de generation {gen['n']}: {objective.evaluations} evaluations", err=True)

            res = differential_evolution(lambda x: objective(x.T), list(zip(lo, hi)), maxiter=iterations,
                                         popsize=popsize, seed=seed, vectorized=True, updating="deferred",
                                         polish=False, x0=None if x0 is None else np.clip(x0, lo, hi), callback=cb)
            best_x, best_f = res.x, float(res.fun)
            save(best_x, best_f, done=True)
    result = json.loads(out_path.read_text())
    if as_json:
        click.echo(json.dumps({k: v for k, v in result.items() if k != "state"}))
        return
    click.echo(f"best cost {best_f:.6g} after {result['evaluations']} evaluations in {result['elapsed_s']:.1f} s")
    click.echo("gains: " + ", ".join(f"{n} = {v:.6g}" for n, v in result["gains"].items()))
    click.echo(f"result: {out_path}  (use: wristctl sim --controller {controller} --gains {out_path})")
