"""Commands that talk to a device over the serial protocol: `wristctl run`, `hello`, `params`,
`estop`, `vdev`. Every one takes `--port PORT|sim|pil` (a device path or pyserial URL, the
virtual device, or the AVR binary in simavr)."""
from __future__ import annotations

import json
import math
import os
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import click
import numpy as np

from . import metrics as metrics_mod
from .config import ConfigError, load_config
from .link import messages
from .link.client import Client, DeviceError, HelloMismatch, fault_names
from .link.transport import LinkError
from .runs import RunRecorder, default_run_name, unique_folder
from .trajectories import TrajectoryError, get_trajectory
from .trajectories import names as trajectory_names
from .vdev import unpack_poses
from .vdev import vdev  # noqa: F401  (exported for cli.py)

CONTROLLERS = ("smc-paper", "smc-sgn", "smc", "pid")
CAMERAS = ("ideal", "realistic")
DEFAULT_PORT = os.environ.get("WRISTCTL_PORT", "sim")
COLUMNS = ["t", "t_us", "ref_ulnar", "ref_flexion", "est_ulnar", "est_flexion", "rate_ulnar", "rate_flexion",
           "sigma_ulnar", "sigma_flexion", "u_ulnar", "u_flexion", "tension_1", "tension_2", "tension_4", "tension_5",
           "steps_1", "steps_2", "steps_3", "steps_4", "faults", "state", "targets_buffered", "theta_ulnar", "theta_flexion"]
STATE_IDS = messages.enum_values("state")


def _port_option(f):
    f = click.option("--force", is_flag=True, help="talk to a firmware whose protocol or config hash differs")(f)
    f = click.option("--baud", default=1_000_000, show_default=True, type=int)(f)
    f = click.option("--port", default=DEFAULT_PORT, show_default=True,
                     help="device path or pyserial URL (loop://, socket://host:port), sim (virtual device) or pil (simavr)")(f)
    return f


def _open(port, baud, force, config=None, **twin) -> Client:
    try:
        return Client.open(port, baud=baud, config=config, force=force, **twin)
    except (LinkError, HelloMismatch) as exc:
        raise click.ClickException(str(exc)) from None


# ---- the simulated camera on the side channel ------------------------------------------------------
class SimCamera(threading.Thread):
    """Reads the virtual device's true pose (side channel), keeps it for the metrics and, when
    enabled, sends it back as feedback: ideal (the newest pose as soon as it arrives) or
    realistic (rate_hz captures, latency_s later, Gaussian noise), capture times in MCU time."""

    def __init__(self, client: Client, pose_socket: str, mode: str, rate_hz: float = 60.0, latency_s: float = 0.030,
                 noise_deg: float = 0.1, seed: int = 1):
        super().__init__(name="wristctl-simcamera", daemon=True)
        self.client, self.mode = client, mode
        self.rate_hz, self.latency_us, self.noise = rate_hz, latency_s * 1e6, math.radians(noise_deg)
        self.rng = np.random.default_rng(seed)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.sock.connect(pose_socket)
        self.sock.settimeout(0.05)
        self.truth: dict[int, tuple[float, float]] = {}
        self.enabled = threading.Event()
        self._halt = threading.Event()
        self._next_capture: float | None = None
        self._pending: list[tuple[float, int, float, float]] = []
        self.sent = 0
        self.latest_us: int | None = None

    def stop(self) -> None:
        self._halt.set()
        self.join(1.0)
        self.sock.close()

    def _send(self, t_us: int, u: float, f: float) -> None:
        lim = 1.99
        try:
            self.client.stream("feedback", capture_us=t_us & 0xFFFFFFFF, ulnar_radial=max(-lim, min(lim, u)),
                               flexion_extension=max(-lim, min(lim, f)), quality=1.0)
            self.sent += 1
        except LinkError:
            pass

    def run(self) -> None:
        while not self._halt.is_set():
            try:
                pkt = self.sock.recv(65536)
            except socket.timeout:
                continue
            except OSError:
                return
            if not pkt:
                return
            recs = unpack_poses(pkt)
            if not recs:
                continue
            for t_us, tu, tf, _wu, _wf in recs:
                self.truth[t_us] = (tu, tf)
                if self.mode == "realistic" and self.enabled.is_set():
                    if self._next_capture is None:
                        self._next_capture = float(t_us)
                    if t_us >= self._next_capture:
                        n = self.rng.normal(0.0, self.noise, 2)
                        self._pending.append((t_us + self.latency_us, t_us, tu + n[0], tf + n[1]))
                        self._next_capture += 1e6 / self.rate_hz
                    while self._pending and self._pending[0][0] <= t_us:
                        _, tc, u, f = self._pending.pop(0)
                        self._send(tc, u, f)
            self.latest_us = recs[-1][0]
            if self.mode == "ideal" and self.enabled.is_set():
                t_us, tu, tf = recs[-1][:3]
                self._send(t_us, tu, tf)


# ---- the run ---------------------------------------------------------------------------------------
@dataclass
class DeviceRun:
    rows: list = field(default_factory=list)
    t_start_us: int = 0
    status: str = "ok"
    faults: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)


def _wrap(d: int) -> int:
    return (d + 2**31) % 2**32 - 2**31


def run_trajectory(client: Client, cfg, traj, controller: str, camera: SimCamera | None, recorder: RunRecorder | None = None,
                   point_dt_s: float = 0.010, lead_s: float = 0.40, tail_s: float = 0.5, telemetry_divider: int = 1,
                   timeout_s: float | None = None, on_row=None) -> DeviceRun:
    """Stream `traj` as time-stamped targets to an idle device and record its telemetry until the
    trajectory's end; then stop and disarm. Raises DeviceError if the device faults."""
    res = DeviceRun()
    client.set_param("telemetry.divider", telemetry_divider)
    hello = client.hello_info or {}
    if hello.get("state") == "fault" or (client.last_telemetry and client.last_telemetry["state"] == "fault"):
        raise DeviceError("the device is in its fault state: clear it first (wristctl estop --clear)")
    n = int(round((traj.duration_s + tail_s) / point_dt_s)) + 1
    tp = np.arange(n) * point_dt_s
    pos, _, _ = traj.evaluate(np.minimum(tp, traj.duration_s))
    pos = np.asarray(pos, dtype=float).reshape(n, 2)
    if camera:
        camera.enabled.set()
    client.drain_telemetry()
    client.command("arm")
    # MCU time now: from the first telemetry frame after arming
    tel = client.telemetry(timeout=2.0)
    if not tel:
        raise LinkError("no telemetry after arm")
    mcu_now = tel[-1]["t_us"]
    t0 = (mcu_now + 150_000) & 0xFFFFFFFF
    res.t_start_us = t0
    nxt = 0
    dt_us = int(round(point_dt_s * 1e6))

    def send_batch():
        nonlocal nxt
        k = min(13, n - nxt)
        pts = [(float(pos[nxt + i, 0]), float(pos[nxt + i, 1])) for i in range(k)]
        r = client.request("targets", t0_us=(t0 + nxt * dt_us) & 0xFFFFFFFF, dt_us=dt_us, points=pts)
        if r.name == "nack":
            if r["error"] == "buffer_full":
                return False
            from .link.client import _describe_nack

            raise DeviceError(_describe_nack("targets", r["error"], r["detail"], {"points": pts}), r["error"], r["detail"])
        nxt += k
        return True

    while nxt < n and tp[nxt] < lead_s - 0.15:
        if not send_batch():
            break
    client.command("start_trajectory", controller=controller)
    end_us = int(round(traj.duration_s * 1e6))
    wall_end = time.monotonic() + (timeout_s if timeout_s else 60.0 + 4 * traj.duration_s)
    pending_rows = []
    done = False
    try:
        while not done:
            if time.monotonic() > wall_end:
                raise LinkError("the run did not finish in time (no telemetry?)")
            for m in tel:
                f = m.fields
                rel = _wrap(f["t_us"] - t0)
                truth = camera.truth.get(f["t_us"]) if camera else None
                row = [rel / 1e6, f["t_us"], *f["reference"], *f["estimate"], *f["rate"], *f["sigma"], *f["control"],
                       *f["tension"], *f["motor_steps"], f["faults"], STATE_IDS.get(f["state"], -1), f["targets_buffered"],
                       *(truth if truth else (math.nan, math.nan))]
                res.rows.append(row)
                pending_rows.append(row)
                mcu_now = f["t_us"]
                if f["state"] == "fault":
                    res.status = "fault: " + ",".join(fault_names(f["faults"]))
                    raise DeviceError(f"the device faulted during the run: {', '.join(fault_names(f['faults']))}")
                if rel >= end_us:
                    done = True
            if recorder and pending_rows:
                recorder.append(pending_rows)
                pending_rows = []
            if on_row:
                on_row(res)
            rel_now = _wrap(mcu_now - t0) / 1e6
            while not done and nxt < n and tp[nxt] < rel_now + lead_s:
                if not send_batch():
                    break
            if not done:
                tel = client.telemetry(timeout=0.02)
    finally:
        try:
            client.command("stop")
            client.command("disarm")
        except (DeviceError, LinkError):
            pass
        if camera:
            camera.enabled.clear()
        res.faults = list(client.faults_seen)
        res.stats = dict(client.stats)
    return res


def run_metrics(res: DeviceRun, duration_s: float) -> tuple[dict, dict]:
    a = np.asarray(res.rows, dtype=float)
    keep = (a[:, 0] >= 0.0) & (a[:, 0] <= duration_s + 1e-9)
    a = a[keep]
    t = a[:, 0]
    ref = a[:, 2:4]
    truth = a[:, 23:25]
    use_truth = np.isfinite(truth).all(axis=1).mean() > 0.95
    theta = truth if use_truth else a[:, 4:6]
    if use_truth and not np.isfinite(truth).all():  # fill the few missing by interpolation
        for j in range(2):
            ok = np.isfinite(theta[:, j])
            theta[:, j] = np.interp(t, t[ok], theta[ok, j])
    u = a[:, 10:12]
    m = metrics_mod.compute(t, theta, ref, u)
    return m, {"theta_source": "plant (side channel)" if use_truth else "firmware estimate", "samples": int(len(t))}


EPILOG = """\b
Examples:
  wristctl run --port sim --json                    # ulnar-30 over the protocol on the virtual device
  wristctl run --port sim --speed 4 --camera realistic
  wristctl run --port /dev/ttyACM0 --trajectory sine:freq_hz=1
"""


@click.command("run", epilog=EPILOG)
@_port_option
@click.option("--trajectory", "-t", default="ulnar-30", show_default=True,
              help=f"NAME[:key=value,...]; names: {', '.join(trajectory_names())}")
@click.option("--controller", "-c", default="smc", show_default=True, type=click.Choice(CONTROLLERS))
@click.option("--camera", default="ideal", show_default=True, type=click.Choice(CAMERAS),
              help="simulated from the virtual device's side channel (--port sim)")
@click.option("--config", "config_path", default=None, help="wrist config TOML (default: the shipped prisma-wrist)")
@click.option("--speed", default=1.0, show_default=True, type=float, help="--port sim: simulated seconds per wall second")
@click.option("--pose-socket", default=None, help="pose side channel of a virtual device started elsewhere (wristctl vdev --json)")
@click.option("--duration", default=None, type=float, help="override the trajectory's duration (s)")
@click.option("--telemetry-divider", default=1, show_default=True, type=int, help="telemetry every N ticks (1: 1 kHz)")
@click.option("--out", "out_root", default="runs", show_default=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--name", default=None, help="run folder name")
@click.option("--no-save", is_flag=True, help="do not write a run folder")
@click.option("--json", "as_json", is_flag=True, help="print one JSON object (the keys of `wristctl sim --json`)")
def run(port, baud, force, trajectory, controller, camera, config_path, speed, pose_socket, duration, telemetry_divider, out_root,
        name, no_save, as_json):
    """Run a trajectory on a device over the serial protocol, record it, print its metrics."""
    try:
        cfg = load_config(config_path)
        traj = get_trajectory(trajectory, cfg, duration)
    except (ConfigError, TrajectoryError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    client = _open(port, baud, force, cfg, speed=speed, observer=camera)
    cam = None
    folder = None
    rec = None
    try:
        twin = client.twin
        pose_socket = pose_socket or (twin.pose_socket if twin is not None else None)
        if pose_socket:
            cam = SimCamera(client, pose_socket, camera)
            cam.start()
        else:
            raise click.ClickException(f"--camera {camera} is simulated from the virtual device's pose side channel; "
                                       f"{port} has none (use --port sim)")
        meta = {"trajectory": trajectory, "controller": controller, "engine": "device", "camera": camera, "port": port,
                "speed": speed, "hello": {k: v for k, v in (client.hello_info or {}).items() if k != "problems"}}
        if not no_save:
            folder = unique_folder(out_root, name or default_run_name(f"{trajectory.split(':')[0]}-{controller}-device"))
            rec = RunRecorder(folder, COLUMNS, {"config": cfg.raw, "config_hash": cfg.hash, **meta})
        try:
            res = run_trajectory(client, cfg, traj, controller, cam, rec, telemetry_divider=telemetry_divider)
        except (DeviceError, LinkError) as exc:
            if rec:
                rec.finish(f"fault: {exc}")
            raise click.ClickException(str(exc)) from None
        m, info = run_metrics(res, traj.duration_s)
        link = {"telemetry": res.stats.get("telemetry", 0), "mcu_frames_lost": res.stats.get("mcu_frames_lost", 0),
                "retransmits": res.stats.get("retransmits", 0), "feedback_sent": cam.sent if cam else 0}
        if rec:
            rec.finish("ok", m, link=link, **info)
    finally:
        if cam:
            cam.stop()
        client.close()
    out = {**m, "trajectory": trajectory, "controller": controller, "engine": "device", "camera": camera,
           "gains": cfg.gains_for(controller), "stiffness_scale": 1.0, "payload_kg": 0.0, "config_hash": cfg.hash,
           "run_folder": str(folder) if folder else None, "port": port, "link": link, **info}
    if as_json:
        click.echo(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}))
        return
    from .cmd_sim import format_table

    click.echo(f"wristctl run: {trajectory}, controller {controller}, port {port}, camera {camera}, config {cfg.name} ({cfg.hash[:8]})")
    click.echo(format_table(m, metrics_mod.PAPER_SMC_SIMULATION, "paper SMC (sim)"))
    click.echo(f"link: {link['telemetry']} telemetry frames, {link['mcu_frames_lost']} lost, {link['retransmits']} retransmits")
    if folder:
        click.echo(f"run folder: {folder}")
    sys.stdout.flush()


# ---- small commands ----------------------------------------------------------------------------------
@click.command("hello")
@_port_option
@click.option("--config", "config_path", default=None, help="wrist config to check the firmware's config hash against")
@click.option("--json", "as_json", is_flag=True)
def hello(port, baud, force, config_path, as_json):
    """Who is on the other end: protocol, firmware, build, clock, config hash, state, link timing."""
    cfg = load_config(config_path)
    c = _open(port, baud, force, cfg)
    try:
        info = dict(c.hello_info or {})
        off = c.clock_offset()
        info.update({"port": port, "config_matches": info.get("config_hash") == cfg.hash32,
                     "rtt_us": off.rtt_us, "clock_offset_us": off.offset_us})
    finally:
        c.close()
    if as_json:
        click.echo(json.dumps(info))
        return
    click.echo(f"{port}: wristctl firmware {info.get('fw_major')}.{info.get('fw_minor')}.{info.get('fw_patch')} "
               f"(build {info.get('build_id', 0):08x}{' dirty' if info.get('build_flags', 0) & 1 else ''}) on {info.get('board')}, "
               f"protocol {info.get('protocol_version')}, clock {info.get('mcu_clock_hz')} Hz, state {info.get('state')}")
    click.echo(f"config hash {info.get('config_hash', 0):08x} ({'matches' if info['config_matches'] else 'DIFFERS from'} {cfg.name}), "
               f"target buffer {info.get('target_capacity')} points, ping {info['rtt_us'] / 1000:.2f} ms")


@click.group("params")
def params_group():
    """Read, change and save the firmware's parameters (protocol/messages.toml [[param]])."""


@params_group.command("get")
@_port_option
@click.argument("names", nargs=-1)
@click.option("--json", "as_json", is_flag=True)
def params_get(port, baud, force, names, as_json):
    """Print parameters (all when no NAME is given)."""
    from .link import params as P

    c = _open(port, baud, force)
    try:
        sel = [P.param(n) for n in names] if names else list(P.PARAMS.values())
        out = {p.name: c.get_param(p.name) for p in sel}
    except (P.ParamError, DeviceError) as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        c.close()
    if as_json:
        click.echo(json.dumps(out))
        return
    for p in sel:
        click.echo(f"{p.name:<32} {out[p.name]:>14.6g} {p.unit}")


@params_group.command("set")
@_port_option
@click.argument("assignments", nargs=-1, required=True)
def params_set(port, baud, force, assignments):
    """Set parameters in RAM: NAME=VALUE ... (wristctl params save writes them to EEPROM)."""
    from .link import params as P

    c = _open(port, baud, force)
    try:
        for a in assignments:
            k, eq, v = a.partition("=")
            if not eq:
                raise click.BadParameter(f"{a!r} is not NAME=VALUE")
            c.set_param(k.strip(), float(v))
            click.echo(f"{k.strip()} = {c.get_param(k.strip()):g}")
    except (P.ParamError, DeviceError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        c.close()


@params_group.command("save")
@_port_option
def params_save(port, baud, force):
    """Write the parameters to EEPROM (versioned, CRC-checked, verified by read-back)."""
    c = _open(port, baud, force)
    try:
        c.command("param_save")
        click.echo("saved")
    except DeviceError as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        c.close()


@params_group.command("load")
@_port_option
@click.option("--defaults", is_flag=True, help="the built-in defaults instead of the EEPROM block")
def params_load(port, baud, force, defaults):
    """Replace the RAM parameters from EEPROM (or the built-in defaults)."""
    c = _open(port, baud, force)
    try:
        c.command("param_load", source="defaults" if defaults else "eeprom")
        click.echo("loaded " + ("defaults" if defaults else "from EEPROM"))
    except DeviceError as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        c.close()


@click.command("estop")
@_port_option
@click.option("--clear", is_flag=True, help="instead: clear the latched faults (fault -> idle)")
def estop(port, baud, force, clear):
    """Emergency stop: the device relaxes the tendons to pretension and disables the drivers."""
    c = _open(port, baud, True if not clear else force)
    try:
        if clear:
            c.command("clear_fault", mask=0xFFFF)
            click.echo("faults cleared")
        else:
            c.command("estop")
            click.echo("estop: the device latched estop (clear with wristctl estop --clear)")
    except DeviceError as exc:
        raise click.ClickException(str(exc)) from None
    finally:
        c.close()


params = params_group
