"""`wristctl sim`: one trajectory, one controller, one simulated wrist, and its run folder."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click
import numpy as np

from . import metrics as metrics_mod
from .cli_types import DURATION, DURATION_HELP, FiniteRange, as_click_error, exit_interrupted, gains_text, warn_config, warn_gains_config
from .config import HOST_ONLY_CONTROLLERS, ConfigError, WristConfig, load_config
from .firmware.tables import CONTROLLER_IDS
from .runs import RecordError, RunRecorder, check_run_name, default_run_name, jsonable, trajectory_slug, unique_folder
from .sim.engine import RunResult, run_reference
from .sim.plant import PlantOptions
from .trajectories import TrajectoryError, get_trajectory
from .trajectories import help_text as trajectory_help


def parse_gains(items: tuple[str, ...], cfg: WristConfig | None = None) -> tuple[dict[str, float], str | None]:
    """`--gains p1=50 --gains p3=40` or `--gains p1=50,p3=40` or a tune result JSON file.

    Returns the gains and the controller a result file names (None if none does); a result file
    tuned on another config than `cfg` is a warning."""
    out: dict[str, float] = {}
    controller = None
    for item in items:
        p = Path(item)
        if p.suffix == ".json" and not p.exists():
            raise click.BadParameter(f"no gains file {p} (wristctl tune --out writes one)", param_hint="--gains")
        if p.suffix == ".json":
            try:
                data = json.loads(p.read_text())
                out.update({k: float(v) for k, v in data.get("gains", data).items()})
            except (json.JSONDecodeError, AttributeError, TypeError, ValueError) as exc:
                raise click.BadParameter(f"{p}: not a gains file ({exc})", param_hint="--gains") from None
            controller = data.get("controller", controller)
            if cfg is not None:
                warn_gains_config(p, data, cfg)
            continue
        for part in filter(None, item.split(",")):
            key, eq, value = part.partition("=")
            try:
                if not eq:
                    raise ValueError
                out[key.strip()] = float(value)
            except ValueError:
                raise click.BadParameter(f"{part!r} is not NAME=NUMBER", param_hint="--gains") from None
    return out, controller


def _fmt(v) -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.4g}"


def paper_reference(trajectory: str, duration: float | None) -> dict[str, float]:
    """The paper's SMC figures where they are comparable: its own benchmark, ulnar-30 as it is."""
    return metrics_mod.PAPER_SMC_SIMULATION if trajectory.strip() == "ulnar-30" and duration is None else {}


def metric_rows(m: dict) -> list[tuple[str, str]]:
    """metrics.LABELS with the labels that say what these figures are: a settling time and a
    steady-state error of a reference still moving at the end are tracking figures; chattering
    (either) goes with the sample interval it was taken at."""
    at_interval = metrics_mod.sample_ms_text(m.get("chattering_sample_ms"))
    special = {"settling_time_s": f"{metrics_mod.settling_label(m)} (s)",
               "steady_state_error_rad": f"{metrics_mod.steady_state_label(m)} (rad)",
               "chattering": f"chattering{at_interval} (N/s)",
               "chattering_hf": f"chattering, >50 Hz{at_interval} (N/s)"}
    return [(key, special.get(key, label)) for key, label in metrics_mod.LABELS.items()]


def _ours(m: dict, key: str) -> str:
    if key == "settling_time_s" and metrics_mod.never_settled(m):
        return metrics_mod.NOT_SETTLED
    return _fmt(m.get(key))


def format_table(m: dict[str, float], reference: dict[str, float], ref_label: str = "paper SMC (sim)") -> str:
    """The metrics, beside `reference` (the paper's) when it has figures."""
    rows = metric_rows(m)
    w = max(26, max(len(label) for _, label in rows) + 2)
    if not reference:
        return "\n".join([f"{'metric':<{w}}{'ours':>12}"] + [f"{label:<{w}}{_ours(m, key):>12}" for key, label in rows])
    lines = [f"{'metric':<{w}}{'ours':>12}{ref_label:>20}{'ours/paper':>12}"]
    for key, label in rows:
        v = m.get(key)
        ours = _ours(m, key)
        # (the paper's figures are for a step at rest: none beside a tracking one)
        tracking = {"settling_time_s": m.get("settling_kind"), "steady_state_error_rad": m.get("steady_state_kind")}.get(key)
        r = None if tracking == "tracking" else reference.get(key)
        ratio = f"{v / r:.2f}" if r and v is not None and not math.isnan(v) else ""
        lines.append(f"{label:<{w}}{ours:>12}{'' if r is None else f'{r:.4g}':>20}{ratio:>12}")
    return "\n".join(lines)


def simulate(cfg: WristConfig, trajectory: str, controller: str, engine: str, gains: dict[str, float],
             plant_options: PlantOptions, duration: float | None, camera: str = "ideal", timing: str = "ideal") -> RunResult:
    traj = get_trajectory(trajectory, cfg, duration)
    if controller in HOST_ONLY_CONTROLLERS and engine != "reference":
        raise click.UsageError(f"{controller} is host-only (it does not fit the MCU): use --engine reference")
    if engine == "reference":
        if camera != "ideal":
            raise click.UsageError("the reference engine sees the true state (an ideal camera); use --engine firmware for --camera realistic")
        if timing != "ideal":
            raise click.UsageError("the reference engine applies its force at once; use --engine firmware for --timing mega")
        return run_reference(cfg, traj, controller, gains or None, plant_options)
    from . import sil  # the native firmware build

    delay = sil.mega_actuation_delay() if timing == "mega" else 0
    return sil.run_firmware(cfg, traj, controller, gains or None, plant_options, camera=camera, actuation_delay=delay)


def sim_status(result: RunResult, cfg: WristConfig) -> str:
    """ok, or the limit the run passed (the SIL runs the controller, not the device's safety:
    a device would have faulted there)."""
    peak = float(np.nanmax(np.abs(result.theta))) if len(result.theta) else 0.0
    if not peak <= cfg.limits.angle_max_rad:
        return (f"beyond the angle limit: {math.degrees(peak):.1f} deg > +-{cfg.limits.angle_max_deg:g} deg "
                "(a device faults there: angle_limit)")
    return "ok"


def save_run(result: RunResult, cfg: WristConfig, folder: Path, meta: dict, m: dict, status: str = "ok") -> Path:
    from .plots import paper_figures

    cols = result.columns()
    rec = RunRecorder(folder, list(cols), {"config": cfg.raw, "config_hash": cfg.hash, "config_source": cfg.source, **meta})
    rec.append_columns(cols)
    rec.finish(status, m)
    if rec.error:  # (finish writes what it can and says what it could not)
        raise RecordError(rec.error)
    paper_figures(folder, result.t, result.ref, result.theta, result.u, cfg, title=f"{meta.get('trajectory')} / {meta.get('controller')}")
    return folder


EPILOG = """\b
Examples:
  wristctl sim                                   # ulnar-30, the default SMC in the firmware, default wrist
  wristctl sim --controller smc-paper            # the paper's SMC law and gains
  wristctl sim --controller pid --json           # one JSON object with the metrics
  wristctl sim --camera realistic --latency-ms 60 --camera-rate 30
  wristctl sim --engine reference -c mpc         # float controllers, force applied directly
  wristctl sim --trajectory sine:freq_hz=1 --stiffness-scale 0.7
  wristctl sim -c smc-paper --gains p1=60,p3=45 --out /tmp/runs --name try1
  wristctl sim --timing mega                     # the motors 2 ms later, as on the Mega (--port pil, vdev)

Exit status 1 for a run a device would have faulted on (its status, e.g. beyond the angle limit), after
everything is printed and the run folder is written.
"""


@click.command("sim", epilog=EPILOG)
@click.option("--trajectory", "-t", default="ulnar-30", show_default=True,
              help=f"NAME[:key=value,...], e.g. sine:freq_hz=1,amp_deg=10; the names and their parameters: {trajectory_help()}")
@click.option("--controller", "-c", default="smc", show_default=True,
              type=click.Choice([*CONTROLLER_IDS, *HOST_ONLY_CONTROLLERS]),
              help="smc-paper: the paper's law; smc: this project's default; mpc: host-only, --engine reference")
@click.option("--engine", default="firmware", show_default=True, type=click.Choice(["firmware", "reference"]),
              help="firmware: the fixed-point firmware core (native build) drives the plant through its motors; "
                   "reference: float controller, force applied directly")
@click.option("--camera", default="ideal", show_default=True, type=click.Choice(["ideal", "realistic"]),
              help="ideal: the true angle every tick; realistic: 60 Hz, 30 ms latency, 0.1 deg noise (firmware engine)")
@click.option("--camera-rate", "camera_rate", type=float, default=None, help="camera frame rate (Hz), with --camera realistic")
@click.option("--latency-ms", type=float, default=None, help="camera latency (ms), with --camera realistic")
@click.option("--noise-deg", type=float, default=None, help="camera angle noise, 1 sigma (deg), with --camera realistic")
@click.option("--timing", default="ideal", show_default=True, type=click.Choice(["ideal", "mega"]),
              help="ideal: the motors move to a tick's targets during the next tick; mega: the ATmega2560's step "
                   "timing (it plans its step windows 2 ticks ahead), as its twins wristctl vdev and --port pil")
@click.option("--config", "config_path", default=None, help="wrist config TOML (default: the shipped prisma-wrist)")
@click.option("--gains", multiple=True, help="override gains: NAME=VALUE[,NAME=VALUE] or a tune result .json")
@click.option("--stiffness-scale", default=1.0, show_default=True, type=FiniteRange(min=0, min_open=True),
              help="multiply the springs' stiffness in the plant only (the controller is not told)")
@click.option("--payload", "payload_kg", default=0.0, show_default=True, type=FiniteRange(min=0), help="tip payload (kg)")
@click.option("--duration", default=None, type=DURATION, help=DURATION_HELP)
@click.option("--out", "out_root", default="runs", show_default=True, type=click.Path(file_okay=False, path_type=Path),
              help="folder that receives the run folder")
@click.option("--name", default=None, callback=check_run_name,
              help="run folder name inside --out (default: time stamp + trajectory + controller)")
@click.option("--no-save", is_flag=True, help="do not write a run folder")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object instead of the table")
def sim(**options):
    """Simulate one run of the wrist and print its metrics beside the paper's SMC figures."""
    written = {}  # "folder": the run folder once it is being written; "done": once it is complete
    try:
        status = _sim(written, **options)
    except KeyboardInterrupt:
        _interrupted(written)
    if status != "ok":  # (as `run` exits 1 on a fault: everything is written and printed first)
        sys.exit(1)


def _interrupted(written: dict) -> None:
    """Ctrl-C: one line saying what was written, exit 130."""
    folder = written.get("folder")
    if written.get("done"):
        what = f"the run folder {folder} is complete"
    elif folder is not None and folder.exists():
        what = f"{folder} is incomplete (it was being written)"
    else:
        what = "nothing was written"
    exit_interrupted(f"\nwristctl sim: interrupted: {what}")


def _sim(written, trajectory, controller, engine, camera, camera_rate, latency_ms, noise_deg, timing, config_path,
         gains, stiffness_scale, payload_kg, duration, out_root, name, no_save, as_json) -> str:
    """The command's work; its status ("ok" or the limit the run passed)."""
    changes = {"rate_hz": camera_rate, "latency_s": None if latency_ms is None else latency_ms / 1e3, "noise_deg": noise_deg}
    camera_arg = camera
    try:
        if any(v is not None for v in changes.values()):
            if camera != "realistic":
                raise click.UsageError("--camera-rate, --latency-ms and --noise-deg change the realistic camera: add --camera realistic")
            from .sil import camera_model

            camera_arg = camera_model("realistic", **changes)
        cfg = load_config(config_path)
        warn_config(cfg)
        g, file_controller = parse_gains(gains, cfg)
        if file_controller:
            explicit = click.get_current_context().get_parameter_source("controller") == click.core.ParameterSource.COMMANDLINE
            if explicit and file_controller != controller:
                raise click.UsageError(f"the gains file is for {file_controller}, not {controller}")
            controller = file_controller
        opts = PlantOptions(stiffness_scale=stiffness_scale, payload_kg=payload_kg)
        result = simulate(cfg, trajectory, controller, engine, g, opts, duration, camera_arg, timing)
    except (ConfigError, TrajectoryError, ValueError, RuntimeError) as exc:
        raise as_click_error(exc) from None
    except FloatingPointError as exc:  # (e.g. springs a million times stiffer: the integrator's step is too long)
        raise click.ClickException(f"{exc}: the plant cannot be simulated with these settings") from None
    m = metrics_mod.compute(result.t, result.theta, result.ref, result.u)
    # "camera": the name, as --camera gives it; "camera_model": the camera the run had, its "kind" that
    # name (as run's): the firmware engine's rate, latency, noise and seed (the defaults or what
    # --camera-rate, --latency-ms, --noise-deg changed), the reference engine's true state
    fw_camera = result.info.get("camera")
    camera_model = ({"kind": camera, **{k: v for k, v in fw_camera.items() if k != "ideal"}} if fw_camera
                    else {"kind": camera, "source": "true state (reference engine)"})
    meta = {"trajectory": trajectory, "duration_override_s": duration, "controller": controller, "engine": engine,
            "camera": camera, "camera_model": camera_model, "timing": timing,
            "gains": {**cfg.gains_for(controller), **g}, "stiffness_scale": stiffness_scale, "payload_kg": payload_kg,
            "info": {k: v for k, v in result.info.items() if not hasattr(v, "shape")}}  # series go to the CSV
    status = sim_status(result, cfg)
    if status != "ok":
        click.echo(f"wristctl sim: warning: {status}", err=True)
    folder = None
    if not no_save:
        folder = written["folder"] = unique_folder(
            out_root, name or default_run_name(f"{trajectory_slug(trajectory)}-{controller}"))
        try:
            save_run(result, cfg, folder, meta, m, status)
        except OSError as exc:
            why = str(exc) if isinstance(exc, RecordError) else f"cannot write the run folder ({exc.strerror or exc})"
            raise click.ClickException(f"--out {out_root}: {why}") from None
        written["done"] = True
    if as_json:
        out = {**m, "status": status, **{k: v for k, v in meta.items() if k != "info"}, "config_hash": cfg.hash,
               "run_folder": str(folder) if folder else None}
        click.echo(json.dumps(jsonable(out), allow_nan=False))
        return status
    click.echo(f"wristctl sim: {trajectory}, controller {controller}, engine {engine}, camera {camera}, "
               f"{cfg.heading}"
               + (f", gains {gains_text(g)}" if g else "")
               + (f", stiffness x{stiffness_scale:g}" if stiffness_scale != 1 else "")
               + (f", payload {payload_kg:g} kg" if payload_kg else ""))
    click.echo(format_table(m, paper_reference(trajectory, duration)))
    if folder:
        click.echo(f"run folder: {folder}  (timeseries.csv, meta.json, metrics.json, plots)")
    sys.stdout.flush()
    return status
