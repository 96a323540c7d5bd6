"""`wristctl tune`: gains by particle swarm (or differential evolution) on SIL runs."""
from __future__ import annotations

import json
import math
import os
import shlex
import time
from pathlib import Path

import click
import numpy as np
from click.core import ParameterSource

from .cli_types import FiniteRange, as_click_error, exit_interrupted, gains_text, load_config_or_exit
from .config import GAIN_SCHEMA, ConfigError, load_config
from .firmware.tables import CONTROLLER_IDS
from .progress import generations_progress
from .runs import write_json
from .sim.plant import PlantOptions
from .sweep import Sweeper
from .trajectories import TrajectoryError, get_trajectory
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


def _parse_bounds(items, names, defaults, controller):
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
        spec = GAIN_SCHEMA[controller][key]  # what the controller accepts
        allowed = (-math.inf if spec.lo is None else spec.lo, math.inf if spec.hi is None else spec.hi)
        if bounds[key][0] < allowed[0] or bounds[key][1] > allowed[1]:
            raise click.BadParameter(f"{item!r}: {controller} takes {key} in [{allowed[0]:g}, {allowed[1]:g}]",
                                     param_hint="--bounds")
    return bounds


# the settings --resume takes from its file: option -> key in the file's settings
_RESUMED = {"trajectories": "trajectories", "stiffness": "stiffness_scales", "payloads": "payloads_kg",
            "camera": "camera", "chatter_weight": "chatter_weight", "engine": "engine", "particles": "particles",
            "seed": "seed"}


def _why_not_resumable(data) -> str:
    """What a user can do about a result file that --resume cannot carry on ('' when nothing says)."""
    if isinstance(data, dict) and data.get("method") == "de":
        return " (a --method de result: differential evolution does not resume; tune again, with --overwrite to replace it)"
    if isinstance(data, dict) and "state" not in data and "gains" in data:
        return " (it has gains but no swarm: tune --json's output, not its --out file?)"
    return ""


def _load_resume(path: Path, given: dict) -> dict:
    """The result file to resume; options given on the command line must not differ from its settings
    (--bounds and --start, the swarm's own, not at all); --iterations may grow."""
    given = dict(given)
    iterations = given.pop("iterations", None)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise click.ClickException(f"--resume {path}: not a tune result file ({exc})") from None
    if not (isinstance(data, dict) and data.get("method") == "pso" and isinstance(data.get("state"), dict)
            and isinstance(data.get("settings"), dict) and data.get("controller") in GAIN_SCHEMA):
        raise click.ClickException(f"{path}: not a resumable PSO result{_why_not_resumable(data)}")
    s = data["settings"]
    theirs = {"controller": data["controller"], "method": "pso", **{k: s.get(v) for k, v in _RESUMED.items()}}
    ctx = click.get_current_context()
    flags = {p.name: p.opts[0] for p in ctx.command.params}
    conflicts = []
    for name, value in given.items():
        if ctx.get_parameter_source(name) != ParameterSource.COMMANDLINE:
            continue
        if name not in theirs:
            conflicts.append(flags[name])
        elif (list(value) if isinstance(value, tuple) else value) != theirs[name]:
            conflicts.append(f"{flags[name]} (the file's: {theirs[name]})")
    if conflicts:
        raise click.UsageError(f"--resume {path} carries on that run with its settings; these differ: "
                               f"{', '.join(conflicts)} (drop them, or start a new tune)")
    try:  # (a swarm of the file's particles and gains, or the file was edited)
        st = pso.SwarmState.from_json(data["state"])
        shape = (int(s["particles"]), len(s["gain_names"]))
        ok = all(np.shape(a) == shape for a in (st.x, st.v, st.pbest_x)) and np.shape(st.pbest_f) == shape[:1] \
            and np.shape(st.gbest_x) == shape[1:]
    except (KeyError, TypeError, ValueError) as exc:
        raise click.ClickException(f"{path}: its swarm state is damaged ({type(exc).__name__}: {exc})") from None
    if not ok:
        raise click.ClickException(f"{path}: its swarm state does not match its settings ({shape[0]} particles of "
                                   f"{shape[1]} gains): the file was edited or damaged")
    if iterations is not None and iterations <= st.iteration:
        raise click.UsageError(f"--iterations {iterations}: {path} is at generation {st.iteration} already; "
                               f"give more to carry on (e.g. --iterations {st.iteration + 10})")
    return data


def _resumed_config(path: Path, settings: dict, given, given_path):
    """The wrist config a resumed tune carries on with: its file's (the plant its swarm has seen)."""
    want = settings.get("config_hash")
    if given_path is not None:
        if want is not None and given.hash != want:
            raise click.UsageError(f"--resume {path} carries on that run with its settings; these differ: --config "
                                   f"(the file was tuned with config hash {want[:8]}, {given_path} has {given.hash[:8]})")
        return given
    recorded = settings.get("config")
    if recorded:
        try:
            cfg = load_config(recorded)
        except ConfigError as exc:
            raise click.ClickException(f"{path} was tuned with the config {recorded}, which cannot be read now ({exc}); "
                                       "pass that config with --config") from None
    else:
        cfg = given  # (the default)
    if want is not None and cfg.hash != want:
        raise click.ClickException(f"{path} was tuned with config hash {want[:8]}, and {cfg.source} is now "
                                   f"{cfg.hash[:8]}: pass the config it was tuned with (--config)")
    return cfg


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


def _check_out(out_path: Path, resume_path, overwrite: bool) -> None:
    """An earlier result at --out is kept unless the run carries it on (--resume) or --overwrite says so."""
    resumes_it = resume_path is not None and out_path.resolve() == resume_path.resolve()
    if out_path.exists() and not (resumes_it or overwrite):
        raise click.UsageError(f"{out_path} exists (an earlier result?): carry it on with "
                               f"--resume {shlex.quote(str(out_path))}, replace it with --overwrite, or choose another --out")


@click.command("tune", epilog=EPILOG)
@click.option("--controller", "-c", default="smc-paper", show_default=True,
              type=click.Choice(list(CONTROLLER_IDS)))
@click.option("--method", default="pso", show_default=True, type=click.Choice(["pso", "de"]),
              help="pso: particle swarm (numpy); de: scipy's differential evolution")
@click.option("--particles", default=30, show_default=True, type=click.IntRange(2, 10000))
@click.option("--iterations", default=50, show_default=True, type=click.IntRange(1, 100000))
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--start", default=None, help="start gains, e.g. 1,1,1 or p1=1,p2=1,p3=1 (one particle starts there)")
@click.option("--bounds", multiple=True, help="NAME=LO:HI, per gain (defaults are printed)")
@click.option("--trajectory", "-t", "trajectories", multiple=True, help="trajectory to tune on (repeat for several)")
@click.option("--stiffness-scale", "stiffness", multiple=True, type=FiniteRange(min=0, min_open=True),
              help="plant variation (repeat for several)")
@click.option("--payload", "payloads", multiple=True, type=FiniteRange(min=0), help="tip payload variation in kg (repeat)")
@click.option("--camera", default="ideal", show_default=True, type=click.Choice(["ideal", "realistic"]))
@click.option("--chatter-weight", default=1e-3, show_default=True, type=FiniteRange(min=0),
              help="cost = mean(RMSE + weight * chattering) over the scenarios")
@click.option("--engine", default="firmware", show_default=True, type=click.Choice(["firmware", "reference"]))
@click.option("--config", "config_path", default=None, help="wrist config TOML")
@click.option("--workers", default=None, type=click.IntRange(min=1), help="local processes (default: all cores)")
@click.option("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
@click.option("--out", "out_path", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="result file (default: tune-CONTROLLER.json); written after every generation")
@click.option("--resume", "resume_path", default=None, type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="continue from a result file written by an earlier run (pso only)")
@click.option("--overwrite", is_flag=True, help="replace an existing --out file (without it, tune refuses one)")
@click.option("--json", "as_json", is_flag=True, help="print the result as one JSON object (progress stays on stderr)")
@click.option("--quiet", "-q", is_flag=True, help="no progress on stderr")
def tune(controller, method, particles, iterations, seed, start, bounds, trajectories, stiffness, payloads, camera,
         chatter_weight, engine, config_path, workers, scheduler, out_path, resume_path, overwrite, as_json, quiet):
    """Tune a controller's gains on the SIL engine (the firmware's fixed-point code)."""
    cfg = load_config_or_exit(config_path)
    resumed = None
    if resume_path:
        resumed = _load_resume(resume_path, {
            "controller": controller, "method": method, "trajectories": trajectories, "stiffness": stiffness,
            "payloads": payloads, "camera": camera, "chatter_weight": chatter_weight, "engine": engine,
            "particles": particles, "seed": seed, "bounds": bounds, "start": start, "iterations": iterations})
        controller = resumed["controller"]
        s = resumed["settings"]
        try:
            trajectories, stiffness, payloads = s["trajectories"], s["stiffness_scales"], s["payloads_kg"]
            camera, chatter_weight, engine, method = s["camera"], s["chatter_weight"], s["engine"], "pso"
        except KeyError as exc:
            raise click.ClickException(f"{resume_path}: not a resumable PSO result (no setting {exc})") from None
        cfg = _resumed_config(resume_path, s, cfg, config_path)
    defaults = tuned_gains(controller)
    names = list(defaults)
    bnd = (dict(zip(names, map(tuple, resumed["settings"]["bounds"]))) if resumed
           else _parse_bounds(bounds, names, defaults, controller))
    lo = np.array([bnd[n][0] for n in names])
    hi = np.array([bnd[n][1] for n in names])
    x0 = _parse_start(start, names)
    if x0 is not None:
        out = [f"{n} = {x:g} not in [{a:g}, {b:g}]" for n, x, a, b in zip(names, x0, lo, hi) if not a <= x <= b]
        if out:
            raise click.BadParameter(f"{'; '.join(out)} (the bounds; --bounds widens them)", param_hint="--start")
    trajectories = list(trajectories) or ["ulnar-30"]
    for t in trajectories:
        try:
            get_trajectory(t, cfg)
        except TrajectoryError as exc:
            raise as_click_error(exc, prefix=f"--trajectory {t}: ") from None
    stiffness = list(stiffness) or [1.0]
    payloads = list(payloads) or [0.0]
    scenarios = [Scenario(t, PlantOptions(stiffness_scale=k, payload_kg=p), camera)
                 for t in trajectories for k in stiffness for p in payloads]
    out_path = out_path or resume_path or Path(f"tune-{controller}.json")
    _check_out(out_path, resume_path, overwrite)
    try:  # (before the first generation: its work is not lost to a folder that cannot be written)
        out_path.parent.mkdir(parents=True, exist_ok=True)
        with open(out_path.with_name(out_path.name + ".probe"), "w"):
            pass
        os.remove(out_path.with_name(out_path.name + ".probe"))
    except OSError as exc:
        raise click.ClickException(f"--out {out_path}: cannot write there ({exc.strerror or exc})") from None
    settings = {"trajectories": trajectories, "stiffness_scales": stiffness, "payloads_kg": payloads,
                "camera": camera, "chatter_weight": chatter_weight, "engine": engine,
                "bounds": [list(bnd[n]) for n in names], "particles": particles, "iterations": iterations,
                "seed": seed, "gain_names": names, "config_hash": cfg.hash,
                "config": str(Path(config_path).resolve()) if config_path and Path(config_path).exists() else config_path}
    if resumed:
        settings = {**resumed["settings"], "iterations": iterations}
    try:
        sweeper = Sweeper(cfg, workers=workers, scheduler=scheduler)
    except RuntimeError as exc:
        raise click.ClickException(str(exc)) from None
    # the last state on disk, for the hint after Ctrl-C
    checkpoint = {"path": resume_path, "generation": resumed["state"].get("iteration")} if resumed else {}
    t0 = time.monotonic()
    # a resumed tune's counts carry on from its file's
    before = {"evaluations": int(resumed.get("evaluations") or 0), "elapsed_s": float(resumed.get("elapsed_s") or 0.0)} \
        if resumed else {"evaluations": 0, "elapsed_s": 0.0}
    try:
        with sweeper:
            objective = Objective(cfg, controller, names, scenarios, chatter_weight, engine, sweeper)
            if not quiet:
                click.echo(f"tuning {controller} ({', '.join(f'{n} in [{bnd[n][0]:g}, {bnd[n][1]:g}]' for n in names)}) "
                           f"by {method} on {len(scenarios)} scenario(s), {sweeper.workers} worker(s)", err=True)

            def save(best_x, best_f, state=None, done=False):
                # no gains while no evaluation has succeeded: the file must not pass for a result
                gains = dict(zip(names, map(float, best_x))) if math.isfinite(best_f) else None
                write_json(out_path, {"controller": controller, "method": method, "gains": gains, "cost": best_f,
                                      "evaluations": before["evaluations"] + objective.evaluations,
                                      "elapsed_s": before["elapsed_s"] + time.monotonic() - t0,
                                      "finished": done, "settings": settings,
                                      **({"state": state.to_json()} if state is not None else {})})
                if state is not None:
                    checkpoint.update(path=out_path, generation=state.iteration)

            if method == "pso":
                state = pso.SwarmState.from_json(resumed["state"]) if resumed else None
                total = iterations
                with generations_progress(total, state.iteration if state is not None else 0, quiet) as shown:
                    def progress(st):
                        save(st.gbest_x, st.gbest_f, st)
                        shown(st, before["evaluations"] + objective.evaluations)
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
                    if not quiet:
                        click.echo(f"de generation {gen['n']}: {objective.evaluations} evaluations", err=True)

                res = differential_evolution(lambda x: objective(x.T), list(zip(lo, hi)), maxiter=iterations,
                                             popsize=popsize, seed=seed, vectorized=True, updating="deferred",
                                             polish=False, x0=None if x0 is None else np.clip(x0, lo, hi), callback=cb)
                best_x, best_f = res.x, float(res.fun)
                save(best_x, best_f, done=True)
    except KeyboardInterrupt:
        if checkpoint:
            path = checkpoint["path"]
            again = f"wristctl tune --resume {shlex.quote(str(path))} --iterations {iterations}"
            if path != out_path:
                again += f" --out {shlex.quote(str(out_path))}"
            exit_interrupted(f"\ninterrupted: {path} holds the swarm after generation {checkpoint['generation']} "
                             f"of {iterations}; carry on with:\n  {again}")
        elif method == "de":
            exit_interrupted("\ninterrupted: differential evolution keeps no state to resume from; nothing written")
        else:
            exit_interrupted("\ninterrupted before the first generation was done: nothing written")
    if not math.isfinite(best_f):
        raise click.ClickException(f"every evaluation failed ({objective.evaluations} in this run); the first: "
                                   f"{objective.first_error or 'no finite cost'}. {out_path} holds no usable gains")
    result = json.loads(out_path.read_text())
    if as_json:
        click.echo(json.dumps({k: v for k, v in result.items() if k != "state"}, allow_nan=False))
        return
    click.echo(f"best cost {best_f:.6g} after {result['evaluations']} evaluations in {result['elapsed_s']:.1f} s"
               + (f" ({objective.evaluations} in this session)" if resumed else ""))
    click.echo("gains: " + gains_text(result["gains"]))
    with_config = "" if cfg.label == cfg.name else f" --config {shlex.quote(cfg.source)}"  # (gains for that wrist)
    click.echo(f"result: {out_path}  (use: wristctl sim --controller {controller} --gains {out_path}{with_config})")
