"""Commands that talk to a device over the serial protocol: `wristctl run`, `hello` and `estop`
(`params` is cmd_params.py, `vdev` vdev.py; the run itself, on any port, device_run.py). Every
one takes `--port PORT|sim|pil` (a device path or pyserial URL, the virtual device, or the AVR
binary in simavr)."""
from __future__ import annotations

import json
import math
import shutil
import sys
import time
from pathlib import Path

import click
import numpy as np

from .cli_types import (DURATION, DURATION_HELP, FiniteRange, Terminated, as_click_error, interrupted_exit_code,
                        load_config_or_exit, sigterm_as_interrupt, warn_config)
from .config import ConfigError, load_config
from .firmware.tables import CONTROLLER_IDS
from .link.client import Client, DeviceError, HelloMismatch, fault_names
from .link.transport import LinkError, resets_on_open
from .runs import RecordError, RunRecorder, check_run_name, default_run_name, jsonable, trajectory_slug, unique_folder
from .trajectories import TrajectoryError, get_trajectory
from .trajectories import help_text as trajectory_help
from .device_camera import LiveCamera, PoseCamera, RenderedCamera
from .device_run import (COLUMNS, C, DeviceRun, RunInterrupted, StopSignals, bring_to_safe_state, not_idle,
                         prepare, run_metrics, run_trajectory, signal_number)
from .live import LiveView, Progress, live_view_unavailable

CONTROLLERS = tuple(CONTROLLER_IDS)  # the firmware's (protocol/messages.toml [enums.controller])
SIM_CAMERAS = ("ideal", "realistic", "sim")
# the ports that start a device of their own for one command (and stop it after)
TWIN_PORTS = {"sim": "virtual device", "pil": "simavr twin of the AVR image"}
def _port_option(f):
    f = click.option("--force", is_flag=True, help="talk to a firmware whose protocol or config hash differs")(f)
    f = click.option("--baud", default=1_000_000, show_default=True, type=int)(f)
    f = click.option("--port", default="sim", envvar="WRISTCTL_PORT", show_envvar=True, show_default=True,
                     help="device path or pyserial URL (loop://, socket://host:port), sim (virtual device) or pil (simavr)")(f)
    return f


def _open(port, baud, force, config=None, **twin) -> Client:
    from .pil import PilError  # (--port pil builds the AVR image and its twin first)

    try:
        return Client.open(port, baud=baud, config=config, force=force, **twin)
    except (LinkError, HelloMismatch, PilError) as exc:
        raise click.ClickException(str(exc)) from None


# ---- the run ---------------------------------------------------------------------------------------
EPILOG = """\b
Examples:
  wristctl run --port sim --json                    # ulnar-30 over the protocol on the virtual device
  wristctl run --port sim --camera sim              # closed through rendered markers and the real detector
  wristctl run --port sim --speed 2 --camera realistic   # twice real time
  wristctl run --port /dev/ttyACM0 --camera 0 --calibration cam.json     # the real wrist (asks first)
\b
Ctrl-C stops a run: the wrist is brought to its safe state (stop, disarm: relax to
pretension, drivers off) and the device's report of it is waited for before exiting.
The run folder keeps everything recorded up to then (see docs/real-wrist.md).
"""


# the device parameters that hold each controller's gains: "<prefix>.<gain>"
GAIN_PARAM_PREFIX = {c: c.replace("-", "_") for c in CONTROLLERS}


def device_params(client: Client) -> dict:
    """Every parameter as the device holds it (set over the link or loaded from its EEPROM)."""
    from .link import params as P

    return {p.name: client.get_param(p.name) for p in P.PARAMS.values()}


def gains_run(controller: str, config_gains: dict, params: dict, rel_tol: float = 0.01) -> tuple[dict, list[str]]:
    """The gains the device runs `controller` with: its parameters, where they differ from the
    config's by more than the firmware's resolution (rel_tol covers it: pid.kd 0.2504 is held as
    0.25); the config's values elsewhere. And a note per gain that differs."""
    prefix = GAIN_PARAM_PREFIX.get(controller)
    out, notes = dict(config_gains), []
    for g, want in config_gains.items():
        have = params.get(f"{prefix}.{g}") if prefix else None
        if have is not None and not math.isclose(have, want, rel_tol=rel_tol, abs_tol=1e-9):
            out[g] = have
            notes.append(f"{prefix}.{g} = {have:g} on the device (the config says {want:g})")
    return out, notes


def telemetry_divider_for(hello_info: dict) -> int:
    """The run's telemetry divider when none is given: every tick (1 kHz) on the virtual device;
    every 2nd tick (500 Hz) on the ATmega2560, where each telemetry frame costs ~2,200 cycles to
    encode and ~40 a byte to send (about a third of the CPU at 1 kHz beside the 1 kHz controller:
    wristctl bench avr --json; README, 'The firmware on the Mega')."""
    return 2 if str(hello_info.get("board", "")).startswith("avr") else 1


def _is_real_camera(spec: str) -> bool:
    return spec not in SIM_CAMERAS


def _open_camera(spec: str, client: Client, pose_socket: str | None, calibration_path: str | None, cfg):
    if spec in ("ideal", "realistic", "sim"):
        if not pose_socket:
            raise click.ClickException(
                f"--camera {spec} is simulated from a twin's pose side channel; {client.transport.name} has none "
                "(use --port sim or --port pil, or --pose-socket of a virtual device started elsewhere; a real camera: --camera 0)")
        try:
            if spec == "sim":
                return RenderedCamera(client, pose_socket)
            return PoseCamera(client, pose_socket, spec)
        except OSError as exc:
            raise click.ClickException(f"--pose-socket {pose_socket}: cannot connect to the pose side channel "
                                       f"({exc.strerror or exc}); is the virtual device still running?") from None
    # a real camera: index or /dev/video* path
    from .vision.layout import default_layout
    from .vision.sources import SourceError

    calib = check_calibration(spec, calibration_path)
    device = int(spec) if spec.isdigit() else spec
    try:
        cam = LiveCamera(client, device, calib, default_layout(cfg), calibration_path)
        w, h = cam.check_frame_size()
    except (SourceError, LinkError) as exc:
        raise click.ClickException(str(exc)) from None
    if (w, h) != tuple(calib.image_size):
        cam.source.close()
        raise click.ClickException(f"camera {spec} delivers {w}x{h} px but {calibration_path} was made at "
                                   f"{calib.image_size[0]}x{calib.image_size[1]} px: use the same camera mode, or recalibrate")
    return cam


def check_calibration(spec: str, calibration_path: str | None):
    """A real camera needs a calibration file that loads and is good enough (checked before the port opens)."""
    from .vision.calibration import Calibration, CalibrationError

    if not (spec.isdigit() or spec.startswith("/dev/")):
        raise click.ClickException(f"--camera {spec!r}: not ideal, realistic, sim, a camera index (0, 1, ...) or a /dev/video* path")
    if not calibration_path:
        raise click.ClickException(f"--camera {spec} is a real camera: it needs its calibration, --calibration FILE "
                                   "(make one with wristctl camera calibrate; docs/real-wrist.md)")
    try:
        calib = Calibration.load(calibration_path)
    except CalibrationError as exc:
        raise click.ClickException(f"--calibration: {exc}") from None
    if not math.isfinite(calib.rms_px) or calib.rms_px > 1.0:
        raise click.ClickException(f"--calibration {calibration_path}: its RMS reprojection error "
                                   f"{calib.rms_px:.3f} px is above 1 px (or unknown): recalibrate (wristctl camera calibrate)")
    return calib


def watchdogs_note(port: str, dev_params: dict) -> str:
    """What the device does on its own when the host cannot bring it to its safe state, and how
    to see and clear what it latched (docs/real-wrist.md, section 5 step 8)."""
    feedback_ms = dev_params.get("watchdog.feedback_ms", 200)
    host_ms = dev_params.get("watchdog.host_ms", 500)
    stops = (f"the device's own watchdogs stop the wrist: the feedback watchdog within {feedback_ms:g} ms "
             f"(watchdog.feedback_ms) while it runs, the host watchdog within {host_ms:g} ms (watchdog.host_ms) while "
             "armed. ")
    if resets_on_open(port):  # (the next command's open resets the board, and the latched fault with it)
        return stops + (f"The fault stays latched until a command opens {port} again: that open resets the board, "
                        "which boots idle with the fault cleared (the run folder keeps what was reported)")
    return stops + (f"Once the port is back, wristctl hello --port {port} shows the fault it latched and "
                    f"wristctl estop --clear --port {port} clears it")


def confirm_arm(port: str, traj_name: str, traj, yes: bool, stream_in=None) -> None:
    """The user says yes before anything moves: --yes, or an interactive y on a terminal."""
    if yes:
        return
    stream_in = stream_in or sys.stdin
    try:
        interactive = stream_in.isatty()
    except (AttributeError, ValueError):
        interactive = False
    if not interactive:
        raise click.ClickException(f"refusing to arm the wrist on {port} without confirmation: stdin is not a terminal, "
                                   "so nobody can answer; pass --yes to confirm non-interactively")
    peak = float(np.max(np.abs(np.asarray(traj.evaluate(np.linspace(0, traj.duration_s, 200))[0]))))
    if not click.confirm(f"Arm the wrist on {port} and run {traj_name} ({traj.duration_s:g} s, up to "
                         f"{math.degrees(peak):.0f} deg)? Keep a hand near the power switch.", default=False, err=True):
        raise click.ClickException("not confirmed: the wrist was not armed")


@click.command("run", epilog=EPILOG)
@_port_option
@click.option("--trajectory", "-t", default="ulnar-30", show_default=True,
              help=f"NAME[:key=value,...], e.g. sine:freq_hz=1,amp_deg=10; the names and their parameters: {trajectory_help()}")
@click.option("--controller", "-c", default="smc", show_default=True, type=click.Choice(CONTROLLERS))
@click.option("--camera", default="ideal", show_default=True,
              help="ideal / realistic: the twin's true pose; sim: rendered markers -> the real detector (twin side channel); "
                   "0, 1, ... or /dev/videoN: a real camera (needs --calibration)")
@click.option("--calibration", "calibration_path", default=None, type=click.Path(dir_okay=False),
              help="camera calibration (wristctl camera calibrate): required with a real camera")
@click.option("--config", "config_path", default=None, help="wrist config TOML (default: the shipped prisma-wrist); --port sim builds its virtual device from it")
@click.option("--speed", default=1.0, show_default=True, type=FiniteRange(0.01, 5.0),
              help="--port sim: simulated seconds per wall second (0.01 .. 5; faster, the host cannot keep the camera "
                   "feedback inside the firmware's watchdog; above 2 a busy machine may not either, and the run "
                   "ends in feedback_watchdog)")
@click.option("--pose-socket", default=None, help="pose side channel of a virtual device started elsewhere (wristctl vdev --json)")
@click.option("--duration", default=None, type=DURATION, help=DURATION_HELP)
@click.option("--telemetry-divider", default=None, type=click.IntRange(1, 255),
              help="telemetry (and the recorded time series) every N ticks; default 1 (1 kHz) on the virtual device, "
                   "2 (500 Hz) on the ATmega2560 or its PIL twin")
@click.option("--home-tolerance", "home_tol_deg", default=5.0, show_default=True, type=FiniteRange(0.1, 45.0),
              help="camera feeds: the rest pose must read within this many deg before and after pretension")
@click.option("--yes", "-y", is_flag=True, help="arm without asking (a real device asks for confirmation on a terminal)")
@click.option("--confirm", "force_confirm", is_flag=True, help="ask for confirmation even on a simulated twin")
@click.option("--live", is_flag=True, help="a live plot window (when a display is available; otherwise it says why not)")
@click.option("--no-progress", is_flag=True, help="no progress line on stderr")
@click.option("--out", "out_root", default="runs", show_default=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--name", default=None, callback=check_run_name, help="run folder name (inside --out)")
@click.option("--no-save", is_flag=True, help="do not write a run folder")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object: the keys of `wristctl sim --json` (timing: device), and the link's, the port's and the safe state's")
@sigterm_as_interrupt
def run(port, baud, force, trajectory, controller, camera, calibration_path, config_path, speed, pose_socket, duration,
        telemetry_divider, home_tol_deg, yes, force_confirm, live, no_progress, out_root, name, no_save, as_json):
    """Run a trajectory on a device over the serial protocol, record it, print its metrics."""
    err = sys.stderr

    def log(msg: str) -> None:
        err.write(f"wristctl run: {msg}\n")
        err.flush()

    try:
        cfg = load_config(config_path)
        traj = get_trajectory(trajectory, cfg, duration)
    except (ConfigError, TrajectoryError, ValueError) as exc:
        raise as_click_error(exc) from None
    warn_config(cfg)
    if _is_real_camera(camera):
        check_calibration(camera, calibration_path)
    elif calibration_path:
        raise click.UsageError(f"--calibration is for a real camera (--camera 0, /dev/video0); --camera {camera} "
                               "is simulated and uses none")
    observer = "ideal" if camera == "ideal" else "realistic"
    client = _open(port, baud, force, cfg, speed=speed, observer=observer, config_file=config_path)  # (sim: built from it)
    cam = None
    folder = None
    rec = None
    view = None
    arming = False
    try:
        twin = client.twin
        pose_socket = pose_socket or (twin.pose_socket if twin is not None else None)
        hello_info = {k: v for k, v in (client.hello_info or {}).items()}
        refusal = not_idle(hello_info.get("state", "idle"), hello_info.get("faults", 0), port)
        if refusal:  # (before the camera opens and a run folder is made; prepare() asks again before it arms)
            raise click.ClickException(str(refusal))
        cam = _open_camera(camera, client, pose_socket, calibration_path, cfg)
        # the gains it runs with are the device's: set by `wristctl params set` or loaded from its EEPROM
        try:
            dev_params = device_params(client)
        except (LinkError, DeviceError) as exc:
            raise click.ClickException(f"could not read the device's parameters: {exc}") from None
        gains, gain_notes = gains_run(controller, cfg.gains_for(controller), dev_params)
        for note in gain_notes:
            log(f"gains: {note}; the run records the device's")
        if hello_info.get("problems"):  # (--force: it runs, but on the firmware's config, not this one)
            log(f"warning: {'; '.join(hello_info['problems'])}: the device runs its own tables, not {cfg.name}'s")
        signed_peak = traj.peak_angle()
        peak = abs(signed_peak)
        dev_limit = dev_params.get("limit.angle_max")
        # (one 2^-14 rad step of the link's angles above it: the device refuses such a point; a
        # target within that step is left to its own check)
        if dev_limit is not None and peak > dev_limit + 2.0 ** -14:
            raise click.ClickException(
                f"{trajectory} reaches {math.degrees(signed_peak):+.1f} deg, beyond this device's angle limit "
                f"(limit.angle_max = {math.degrees(dev_limit):.1f} deg): refused, nothing armed; lower the "
                f"amplitude or raise the limit (wristctl params set --port {port} limit.angle_max=RAD)")
        if peak > cfg.limits.angle_max_rad - math.radians(2.0):
            log(f"warning: {trajectory} reaches {math.degrees(signed_peak):+.1f} deg, within 2 deg of the "
                f"+-{cfg.limits.angle_max_deg:g} deg limit: a tracking error past it faults the device (angle_limit)")
        if telemetry_divider is None:
            telemetry_divider = telemetry_divider_for(hello_info)
        if twin is None or force_confirm:
            confirm_arm(port, trajectory, traj, yes)
        meta = {"trajectory": trajectory, "duration_s": traj.duration_s, "duration_override_s": duration,
                "controller": controller, "engine": "device",
                "camera": camera, "port": port,
                "speed": speed if twin is not None and twin.kind == "sim" else None,
                "twin": ({"kind": twin.kind, "port": twin.port, **{k: v for k, v in twin.info.items() if k in ("pid", "board")}}
                         if twin is not None else None),
                "hello": hello_info, "config_matches_firmware": not hello_info.get("problems"),
                "telemetry_divider": telemetry_divider, "gains": gains, "device_params": dev_params,
                "config_source": cfg.source, "camera_feed": cam.describe()}
        if isinstance(cam, LiveCamera):
            meta["camera_calibration"] = cam.calibration.to_json()
            meta["camera_calibration_file"] = str(Path(calibration_path).resolve())
        if not no_save:
            try:
                folder = unique_folder(out_root, name or default_run_name(f"{trajectory_slug(trajectory)}-{controller}-device"))
                rec = RunRecorder(folder, COLUMNS, {"config": cfg.raw, "config_hash": cfg.hash, **meta})
            except OSError as exc:
                raise click.ClickException(f"cannot write the run folder under {out_root}: {exc.strerror or exc}; "
                                           "nothing was armed") from None
            log(f"recording to {folder}")
        if live:
            why = live_view_unavailable()
            if why:
                log(f"--live: no live plot window: {why}; the progress line stays on")
            else:
                try:
                    view = LiveView(traj.duration_s)
                except Exception as exc:  # a window that cannot open is no reason to stop a run
                    log(f"--live: the live plot window did not open ({exc}); the progress line stays on")
                    view = None
        cam.start()
        progress = Progress(traj.duration_s, err, enabled=not no_progress)
        axis = int(np.argmax(np.max(np.abs(np.asarray(traj.evaluate(np.linspace(0, traj.duration_s, 50))[0])), axis=0)))
        n_seen = 0

        def on_row(r: DeviceRun) -> None:
            nonlocal n_seen
            row = r.rows[-1]
            ang = row[C["theta_u_rad"] + axis]
            if not math.isfinite(ang):
                ang = row[C["estimate_u_rad"] + axis]
            st = client.stats
            progress.update((row[0], traj.duration_s, row[C["ref_u_rad"] + axis], ang, fault_names(int(row[C["faults"]])),
                             st.get("mcu_frames_lost", 0), st.get("retransmits", 0),
                             (cam.sent, cam.lost) if cam.kind in ("sim", "camera") else None))
            if view is not None:
                for rr in r.rows[n_seen:]:
                    a = rr[C["theta_u_rad"] + axis]
                    view.add(rr[0], rr[C["ref_u_rad"] + axis], a if math.isfinite(a) else rr[C["estimate_u_rad"] + axis])
                n_seen = len(r.rows)
                view.refresh()

        res = DeviceRun()
        unexpected = None
        status = "ok"
        failure = None
        exit_code = 0
        safe = None
        prep = {}
        arming = True
        with StopSignals(err) as stop:
            try:
                if isinstance(cam, LiveCamera):
                    cam.set_clock_offset(client.clock_offset().offset_us)
                prepare(client, cam, telemetry_divider, math.radians(home_tol_deg), log=log, out=prep, stop=stop)
                if rec:
                    rec.update_meta(prepare=prep)
                stop.check()
                last_sync = [time.monotonic()]

                def on_row_sync(r):
                    on_row(r)
                    if isinstance(cam, LiveCamera) and time.monotonic() - last_sync[0] > 1.0:
                        last_sync[0] = time.monotonic()
                        cam.set_clock_offset(client.clock_offset(n=3).offset_us)

                run_trajectory(client, traj, controller, cam, rec, telemetry_divider=telemetry_divider,
                               on_row=on_row_sync, res=res, stop=stop, arm=False, finish=False)
            except RunInterrupted as exc:
                # (the shell's convention: 128 + the signal's number, 130 for SIGINT, 143 for SIGTERM)
                status, failure, exit_code = f"interrupted: {exc}", f"interrupted by {exc}", 128 + signal_number(str(exc))
            except DeviceError as exc:
                status, failure, exit_code = (f"fault: {exc}" if res.started or exc.error == "fault" else f"refused: {exc}"), str(exc), 1
            except LinkError as exc:
                status, failure, exit_code = f"link lost: {exc}", str(exc), 1
            except RecordError as exc:  # (a full disk: the run stops rather than go on unrecorded)
                status, failure, exit_code = f"error: {exc}", f"{exc}: the run was stopped", 1
            except Exception as exc:  # a bug: still stop the wrist and close the record, then show it
                status, failure, exit_code = f"error: {type(exc).__name__}: {exc}", str(exc), 1
                unexpected = exc
            finally:
                progress.close()
                try:
                    safe = bring_to_safe_state(client)
                except (LinkError, DeviceError) as exc:
                    safe = {"state": "unknown", "confirmed": False, "error": str(exc)}
                if safe.get("confirmed"):  # the run's telemetry rate back as it was (a later save would keep it)
                    try:
                        client.set_param("telemetry.divider", dev_params["telemetry.divider"])
                    except (LinkError, DeviceError):
                        pass
        twin_gone = client.twin is not None and not client.twin.alive
        if failure and twin_gone:  # (what the link saw, a port gone silent, is its consequence: no wrist to stop)
            failure = (f"the {client.twin.kind} twin's process ended during the run ({client.twin.ended}); its port "
                       f"{client.twin.port} went with it, nothing is left running")
            status = f"link lost: {failure}"
        elif failure and cam.error:  # (the device's fault says that the feedback stopped, not why)
            status, failure = f"{status} ({cam.error})", f"{failure} ({cam.error})"
        if failure or not safe.get("confirmed"):
            if safe.get("confirmed"):
                log(f"safe state: the device reports {safe['state']} ({safe['how']})")
            elif not twin_gone:
                log(f"safe state NOT confirmed: {safe.get('error') or 'the device did not report idle'}; "
                    + watchdogs_note(port, dev_params))
        m, info = run_metrics(res, traj.duration_s)
        res.stats = dict(client.stats)
        link = {"telemetry": res.stats.get("telemetry", 0), "mcu_frames_lost": res.stats.get("mcu_frames_lost", 0),
                "retransmits": res.stats.get("retransmits", 0), "reconnects": res.stats.get("reconnects", 0),
                "feedback_sent": cam.sent, "feedback_send_errors": cam.send_errors, "camera_frames_lost": cam.lost}
        # the device's own counters (bad frames, bytes lost, telemetry frames it dropped: tx_dropped);
        # a device that is gone has none to give
        if status.startswith("link lost"):
            link["device_counters"] = {"error": status}
        else:
            try:
                link["device_counters"] = client.counters()
            except (LinkError, DeviceError) as exc:
                link["device_counters"] = {"error": str(exc)}
        if rec and rec.rows == 0 and failure:  # (refused, or stopped before the first row: nothing to keep)
            rec.finish(status)  # (its flusher and file closed first)
            shutil.rmtree(folder, ignore_errors=True)
            log(f"no row was recorded: {folder} removed")
            rec = folder = None
        if rec:
            rec.finish(status, m if m else None, link=link, safe_state=safe, camera_feed=cam.describe(), prepare=prep,
                       faults_reported=[dict(f.fields) for f in client.faults_seen], **info)
            if rec.error:
                log(f"{rec.error}: the folder keeps what reached it; its meta.json may still say 'running'")
            from .report import write_run_plots

            try:  # (the record is complete already: a plot that fails loses nothing)
                write_run_plots(folder)
            except Exception as exc:
                log(f"the run's plots were not written ({type(exc).__name__}: {exc}); `wristctl report {folder}` retries")
    except KeyboardInterrupt as exc:  # (outside StopSignals: before it, nothing was armed yet)
        signame = "SIGTERM" if isinstance(exc, Terminated) else "SIGINT"
        if rec is not None and rec.rows == 0:
            rec.finish(f"interrupted: {signame}")
        if folder is not None and (rec is None or rec.rows == 0):  # (rec None: stopped while it was being made)
            shutil.rmtree(folder, ignore_errors=True)
        log("interrupted" + (" by SIGTERM" if signame == "SIGTERM" else "")
            + ("" if arming else " before arming: nothing was armed"))
        sys.exit(interrupted_exit_code(exc))
    finally:
        try:
            if view is not None:
                view.close()
            if cam:
                cam.stop()
        finally:
            client.close()  # (and with it a twin the run started)
    out = {**m, "status": status, "trajectory": trajectory, "controller": controller, "engine": "device", "camera": camera,
           "camera_model": cam.describe() if cam else None, "gains": gains, "stiffness_scale": 1.0, "payload_kg": 0.0, "config_hash": cfg.hash,
           "timing": "device", "duration_override_s": duration,
           "run_folder": str(folder) if folder else None, "port": port, "link": link, "safe_state": safe, **info}
    if as_json:
        click.echo(json.dumps(jsonable(out), allow_nan=False))
    elif m:
        from .cmd_sim import format_table, paper_reference

        click.echo(f"wristctl run: {trajectory}, controller {controller}, port {port}, camera {camera}, {cfg.heading}"
                   + ("" if status == "ok" else f"  [{status}; metrics from the {info['samples']} samples recorded, "
                                                f"{info['recorded_s']:.2f} s]"))
        click.echo(format_table(m, paper_reference(trajectory, duration) if status == "ok" else {}))
        click.echo(f"link: {link['telemetry']} telemetry frames, {link['mcu_frames_lost']} lost, {link['retransmits']} retransmits"
                   + (f"; camera: {cam.sent} frames sent, {cam.lost} lost{_most_lost(cam)}" if cam.kind in ("sim", "camera") else ""))
        if folder:
            click.echo(f"run folder: {folder}")
    sys.stdout.flush()
    if failure:
        where = f"; run folder: {folder}" if folder else ""
        if unexpected is not None:
            raise unexpected
        if exit_code > 128:
            how = "the wrist is in its safe state" if safe.get("confirmed") else "the safe state was NOT confirmed"
            log(f"stopped ({failure}); {how}{where}")
            sys.exit(exit_code)
        latched = ("" if safe.get("state") != "fault" else
                   f"; the {TWIN_PORTS[port]} that held the fault is gone with the run (what it means: "
                   "docs/real-wrist.md, Faults)" if port in TWIN_PORTS else
                   f"; the device holds the fault until the next command opens {port} and so resets the board: see "
                   "docs/real-wrist.md (Faults)" if resets_on_open(port) else
                   f"; the device holds the fault: see docs/real-wrist.md (Faults), then wristctl estop --clear "
                   f"--port {port}")
        raise click.ClickException(f"{failure}{where}{latched}")


def _most_lost(cam) -> str:
    """' (most often: REASON)' for a camera that lost frames (every reason: meta.json camera_feed)."""
    return f" (most often: {cam.reasons.most_common(1)[0][0]})" if cam.reasons else ""


# ---- small commands ----------------------------------------------------------------------------------
@click.command("hello", epilog="""\b
Examples:
  wristctl hello --port /dev/ttyACM0              # a flashed Mega
  wristctl hello --port sim --json                # the virtual device, one JSON object
  wristctl hello --port pil --config my-wrist.toml  # does the image's config hash match mine?
""")
@_port_option
@click.option("--config", "config_path", default=None, help="wrist config to check the firmware's config hash against")
@click.option("--json", "as_json", is_flag=True,
              help="one JSON object (config_hash: the firmware's 8 hex digits; host_config_hash: the config's 16)")
def hello(port, baud, force, config_path, as_json):
    """Who is on the other end: protocol, firmware, build, clock, config hash, state, link timing."""
    cfg = load_config_or_exit(config_path)
    c = _open(port, baud, True, cfg, config_file=config_path)  # (a diagnosis: it reports a mismatch rather than refusing)
    try:
        info = dict(c.hello_info or {})
        if "mismatch" in info:
            raise click.ClickException(info["mismatch"])
        off = c.clock_offset()
        info.update({"port": port, "config_matches": info.get("config_hash") == cfg.hash32,
                     "latched": fault_names(info.get("faults", 0)),
                     "rtt_us": off.rtt_us, "clock_offset_us": off.offset_us})
    finally:
        c.close()
    if as_json:
        # the firmware holds the first 8 hex digits of the config hash that run and sim record
        # (16): the same spelling here, so the two compare as strings
        click.echo(json.dumps({**info, "config_hash": f"{info.get('config_hash', 0):08x}", "host_config_hash": cfg.hash}))
        if info.get("problems") and not force:  # (the same exit code as the text's, for scripts)
            sys.exit(1)
        return
    click.echo(f"{port}: wristctl firmware {info.get('fw_major')}.{info.get('fw_minor')}.{info.get('fw_patch')} "
               f"({_build_text(info)}) on {info.get('board')}, "
               f"protocol {info.get('protocol_version')}, clock {info.get('mcu_clock_hz')} Hz, state {info.get('state')}"
               + (f" (latched: {', '.join(fault_names(info['faults']))})" if info.get("faults") else ""))
    click.echo(f"config hash {info.get('config_hash', 0):08x} ({'matches' if info['config_matches'] else 'DIFFERS from'} {cfg.label}), "
               f"target buffer {info.get('target_capacity')} points, ping {info['rtt_us'] / 1000:.2f} ms")
    if info.get("problems") and not force:  # (what `wristctl run` refuses; exit 1 for scripts)
        raise click.ClickException("; ".join(info["problems"]))


@click.command("estop", epilog="""\b
Examples:
  wristctl estop --port /dev/ttyACM0           # from any terminal, also while a run goes on
  wristctl estop --port /dev/ttyACM0 --clear   # clear the latched faults (fault -> idle)
\b
While another program holds the port (a run), estop shares it: the command always reaches the
device, but its reply may go to that program's reader. Then estop says it was sent and not
confirmed here, and the program holding the port reports the estop fault. --clear is refused
on a port another program holds.
""")
@_port_option
@click.option("--clear", is_flag=True, help="instead: clear the latched faults (fault -> idle)")
@click.option("--json", "as_json", is_flag=True,
              help="one JSON object on stdout: confirmed (estop), or cleared and state_before (--clear)")
def estop(port, baud, force, clear, as_json):
    """Emergency stop: the device relaxes the tendons to pretension and disables the drivers."""
    from .link.transport import PortBusy, open_transport
    from .pil import PilError

    if port in TWIN_PORTS:  # (it would start a device of its own, stop that one and report success)
        raise click.UsageError(
            f"--port {port} starts a new {TWIN_PORTS[port]} for this command only: estop would stop that one, "
            "not the device you mean. Give the port of the device to stop (/dev/ttyACM0, or the pty a "
            "`wristctl vdev` prints); WRISTCTL_PORT sets the default")
    try:
        c = Client.open(port, baud=baud, force=True if not clear else force)
    except PortBusy as exc:
        if clear:  # (not an emergency: clearing under a running program would break its exchanges)
            raise click.ClickException(f"{exc}; clear the faults once it is done") from None
        _estop_without_hello(open_transport, port, baud, as_json, holder_reads_replies=True)
        return
    except LinkError as exc:
        if clear:
            raise click.ClickException(str(exc)) from None
        # (no hello: a device that does not answer may still hear; a port that cannot open says so again)
        _estop_without_hello(open_transport, port, baud, as_json, holder_reads_replies=False, why=str(exc))
        return
    except (HelloMismatch, PilError) as exc:
        raise click.ClickException(str(exc)) from None
    try:
        if clear:
            was = (c.hello_info or {}).get("state")
            latched = fault_names((c.hello_info or {}).get("faults", 0))  # (params_default latches in idle too)
            c.command("clear_fault", mask=0xFFFF)
            click.echo(json.dumps({"port": port, "cleared": bool(latched), "state_before": was, "faults_before": latched})
                       if as_json else f"cleared {', '.join(latched)} (state {was} -> idle)" if was == "fault" else
                       f"cleared {', '.join(latched)}, a warning (state {was})" if latched else
                       f"no fault was latched (state {was})")
        else:
            c.command("estop")
            click.echo(json.dumps({"port": port, "estop": "sent", "confirmed": True}) if as_json else _latched(port))
    except (DeviceError, LinkError) as exc:
        raise click.ClickException(str(exc) if clear else _estop_not_confirmed(port, str(exc))) from None
    finally:
        c.close()


def _latched(port: str) -> str:
    return f"estop: the device latched estop (clear with wristctl estop --clear --port {port})"


def _estop_not_confirmed(port: str, why: str) -> str:
    return (f"estop NOT confirmed on {port}: {why}. Switch the motor supply off; then check the cable and "
            f"wristctl hello --port {port}")


def _estop_without_hello(open_transport, port, baud, as_json=False, holder_reads_replies=True, why=""):
    """estop with no hello: on a port another program holds (its reply may be read by that
    program), or to a device that did not answer the hello. The command is sent with every
    retry; it is confirmed only if one of its acks reaches us."""
    try:
        c = Client(open_transport(port, baud, exclusive=not holder_reads_replies), retries=9)
    except LinkError as exc:
        raise click.ClickException(_estop_not_confirmed(port, str(exc))) from None
    try:
        c.command("estop")
        click.echo(json.dumps({"port": port, "estop": "sent", "confirmed": True}) if as_json else _latched(port))
    except DeviceError as exc:
        raise click.ClickException(_estop_not_confirmed(port, str(exc))) from None
    except LinkError:
        tries = c.retries + 1
        if as_json:  # (one object on stdout, the exit code says whether that is a failure)
            click.echo(json.dumps({"port": port, "estop": "sent", "confirmed": False, "sent": tries}))
        if not holder_reads_replies:
            raise click.ClickException(_estop_not_confirmed(port, f"{why}; estop sent {tries} times, no ack")) from None
        if not as_json:  # (the program holding the port reads the ack and reports the fault)
            click.echo(f"estop sent {tries} times on {port}, not confirmed here: another program holds the port "
                       f"and reads the device's replies; it reports the fault (check with wristctl hello --port {port} "
                       "once it is done)")
    finally:
        c.close()



def _build_text(info: dict) -> str:
    """The hello's build: the git commit the image was built from (its first 8 hex digits), `dirty` when
    its firmware files differed from it; 0 is a build that did not record one (the native twin's)."""
    bid = info.get("build_id", 0)
    if not bid:
        return "build not recorded"
    return f"build {bid:08x}{' dirty' if info.get('build_flags', 0) & 1 else ''}"
