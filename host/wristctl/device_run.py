"""A trajectory run on a device, whatever the port (a Mega, the virtual device, the simavr twin): the
checks before it arms (prepare: idle, the camera's home check, pretension), the stream of targets
with camera feedback and its recorded rows (run_trajectory), the way back to the safe state
(bring_to_safe_state) and the run's metrics. `wristctl run` (cmd_device.py) is its command line;
the PIL bench (pil.py) drives it too."""
from __future__ import annotations

import collections
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from .link import messages
from .link.client import Client, DeviceError, fault_names
from .link.transport import LinkError
from .runs import RunRecorder

# timeseries.csv of a device run: the names of `wristctl sim`'s run folders where they mean the same
# (t_s, ref_*, theta_*, u_*, sigma_*, tension*, motor*), so `wristctl report` and overlays read both.
#   theta_*   the true angle: the plant's (twins' side channel) or, with a real camera, its last measurement
#   camera_*  the newest camera angle sent as feedback with a capture time at or before this tick,
#             camera_age_ms its age (tick time - capture time)
#   estimate_*, omega_*  the firmware estimator; sigma_*, u_*  the controller; tensionN_n  tendon N;
#   motorN_steps  the motor pulling tendon N (M1..M4 of firmware/avr/pins.h), microsteps from the armed position
COLUMNS = ["t_s", "t_us", "ref_u_rad", "ref_f_rad", "theta_u_rad", "theta_f_rad", "camera_u_rad", "camera_f_rad",
           "camera_age_ms", "estimate_u_rad", "estimate_f_rad", "omega_u_rad_s", "omega_f_rad_s", "sigma_u", "sigma_f",
           "u_u_n", "u_f_n", "tension1_n", "tension2_n", "tension4_n", "tension5_n",
           "motor1_steps", "motor2_steps", "motor4_steps", "motor5_steps", "faults", "state", "targets_buffered"]
C = {name: i for i, name in enumerate(COLUMNS)}
STATE_IDS = messages.enum_values("state")




class RunInterrupted(Exception):
    """The user (SIGINT, Ctrl-C) or the system (SIGTERM) asked the run to stop."""


def signal_number(name: str) -> int:
    try:
        return int(signal.Signals[name])
    except KeyError:
        return int(signal.SIGINT)


class StopSignals:
    """While active, SIGINT and SIGTERM set `event` (and say so on stderr) instead of raising
    KeyboardInterrupt in the middle of a link exchange: the run loop notices within one
    iteration and brings the wrist to its safe state in order."""

    def __init__(self, stream=None):
        self.event = threading.Event()
        self.signame: str | None = None
        self.stream = stream or sys.stderr
        self._old: dict = {}

    def _handler(self, signum, _frame):
        name = signal.Signals(signum).name
        if self.event.is_set():
            self.stream.write(f"\nwristctl run: {name} again: already stopping, waiting for the device to report its safe state "
                              "(if this process dies, the device's host watchdog stops the wrist)\n")
        else:
            self.signame = name
            self.stream.write(f"\nwristctl run: {name}: stopping, bringing the wrist to its safe state...\n")
            self.event.set()
        self.stream.flush()

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, h in self._old.items():
            signal.signal(sig, h)
        self._old.clear()

    def check(self) -> None:
        if self.event.is_set():
            raise RunInterrupted(self.signame or "stop requested")


@dataclass
class DeviceRun:
    rows: list = field(default_factory=list)
    status: str = "ok"
    faults: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    started: bool = False  # start_trajectory accepted


def _wrap(d: int) -> int:
    return (d + 2**31) % 2**32 - 2**31


POSE_CLOCK_TOLERANCE_US = 250_000


def pose_channel_check(client: Client, camera, wait_s: float = 2.0) -> None:
    """A simulated camera's poses must come from the device on this port: their MCU times keep
    within a few ticks of its clock. A --pose-socket of another virtual device (started at
    another moment, so its clock is elsewhere) would feed another wrist's angles, and the run
    would end in a feedback watchdog once armed."""
    t_end = time.monotonic() + wait_s
    while camera.latest_us is None and camera.error is None and time.monotonic() < t_end:
        time.sleep(0.01)
    latest = camera.latest_us
    if latest is None:
        raise DeviceError(f"the pose side channel sent nothing in {wait_s:g} s "
                          f"({camera.error or 'is its virtual device still running?'})", "camera")
    _t0, now, _t1 = client.ping()
    lag = _wrap(now - latest)
    if abs(lag) > POSE_CLOCK_TOLERANCE_US:
        raise DeviceError(f"the pose side channel's clock is {lag / 1e6:+.2f} s away from the device's: it belongs to "
                          "another virtual device; pass the pose_socket that was printed with this port", "camera")


def _row(f: dict, t0: int, camera, truth) -> list:
    rel = _wrap(f["t_us"] - t0)
    cam = camera.sample_at(f["t_us"]) if camera is not None else None
    if cam is not None:
        cam_vals = (cam.theta_u, cam.theta_f, _wrap(f["t_us"] - cam.capture_us) / 1000.0)
    else:
        cam_vals = (math.nan, math.nan, math.nan)
    if truth is not None:
        theta = truth
    elif camera is not None and not camera.has_truth and cam is not None:
        theta = cam_vals[:2]  # a real camera: the measured angle is the best truth there is
    else:
        theta = (math.nan, math.nan)
    return [rel / 1e6, f["t_us"], *f["reference"], *theta, *cam_vals, *f["estimate"], *f["rate"], *f["sigma"],
            *f["control"], *f["tension"], *f["motor_steps"], f["faults"], STATE_IDS.get(f["state"], -1), f["targets_buffered"]]


def not_idle(state: str, faults: int, port: str = "PORT") -> DeviceError | None:
    """Why a run cannot start on a device in this state (None: idle)."""
    if state == "fault":
        return DeviceError(f"the device is in its fault state (latched: {', '.join(fault_names(faults)) or 'none'}): "
                           f"see docs/real-wrist.md, then clear it with wristctl estop --clear --port {port}", "fault_latched")
    if state != "idle":
        return DeviceError(f"the device is {state}, not idle: another host is driving it, or a run did not end "
                           f"(wristctl estop --port {port}, then wristctl estop --clear --port {port})", "bad_state")
    return None


# The home check watches the wrist this long, and wants it still: a wrist swinging through its rest
# pose (after a fault's relax it swings for a few seconds) passes a one-frame check and is armed moving.
REST_WINDOW_S = 0.2
REST_SPREAD_RAD = math.radians(1.0)


def home_check(camera, when: str, tolerance_rad: float, wait_s: float = 3.0) -> dict | None:
    """The wrist at its rest pose and at rest: the camera's new frames over REST_WINDOW_S all within
    tolerance_rad of straight and within REST_SPREAD_RAD of each other on each axis. Returns the
    last of them (for meta.json); raises DeviceError naming what is wrong. No camera: None."""
    if camera is None:
        return None
    t_end = time.monotonic() + wait_s
    seen = camera.last_ok
    while time.monotonic() < t_end:
        s = camera.last
        if s is not None and s.ok and (seen is None or s is not seen):
            break
        time.sleep(0.02)
    s = camera.last
    if s is not None and s.ok and s is seen:  # (nothing new since: the pose it shows may be long gone)
        raise DeviceError(f"{when}: no new camera frame in {wait_s:g} s ({camera.error or 'the camera stalled'}): "
                          "check its cable, and that no other program uses it", "camera")
    if s is None or not s.ok:
        why = s.reason if s is not None else (camera.error or "no frame")
        raise DeviceError(f"{when}: the camera does not see both markers ({why}): check the camera placement and "
                          "lighting (docs/real-wrist.md)", "camera")
    first = s
    time.sleep(REST_WINDOW_S)

    def since_first(x) -> int:  # (MCU microseconds, modulo 2^32)
        return (x.capture_us - first.capture_us + 2**31) % 2**32 - 2**31

    window = [x for x in list(camera.history) if since_first(x) >= 0] or [first]
    last = window[-1]
    worst = max(window, key=lambda x: max(abs(x.theta_u), abs(x.theta_f)))
    if max(abs(worst.theta_u), abs(worst.theta_f)) > tolerance_rad:
        raise DeviceError(f"{when}: the wrist is not at its rest pose: the camera reads "
                          f"{math.degrees(worst.theta_u):+.1f} deg ulnar, {math.degrees(worst.theta_f):+.1f} deg flexion "
                          f"(tolerance {math.degrees(tolerance_rad):.1f} deg); straighten it or check the marker "
                          "mounts and the calibration", "camera")
    spread = max(max(x.theta_u for x in window) - min(x.theta_u for x in window),
                 max(x.theta_f for x in window) - min(x.theta_f for x in window))
    if spread > REST_SPREAD_RAD:
        raise DeviceError(f"{when}: the wrist is moving: the camera saw it move {math.degrees(spread):.1f} deg in "
                          f"{REST_WINDOW_S:g} s (at rest: under {math.degrees(REST_SPREAD_RAD):g} deg); wait for it to "
                          "settle (after a fault it swings for a few seconds) and try again", "camera")
    return {"theta_u_rad": last.theta_u, "theta_f_rad": last.theta_f, "samples": len(window),
            "spread_rad": spread}


def prepare(client: Client, camera, telemetry_divider: int = 1, home_tolerance_rad: float = math.radians(5.0),
            wait_s: float = 3.0, log=None, out: dict | None = None, stop: StopSignals | None = None) -> dict:
    """Pretension and home: check the device is idle, the camera sees both markers at the rest
    pose, arm (drivers on, tendons to pretension), wait for the device to report `armed`, check
    the rest pose again. Returns what it saw (for meta.json). Leaves the device armed; a stop
    signal before the arm (RunInterrupted) leaves it unarmed."""
    log = log or (lambda msg: None)
    client.set_param("telemetry.divider", telemetry_divider)
    refusal = not_idle(*client.device_state(), client.transport.url)
    if refusal:
        raise refusal
    out = out if out is not None else {}

    if camera is not None and camera.has_truth:
        pose_channel_check(client, camera)
    home = home_check(camera, "home before arming", home_tolerance_rad, wait_s)
    if home:
        out["home_before_arming"] = home
    if stop:  # (a Ctrl-C during the home check: nothing is armed)
        stop.check()
    client.drain_telemetry()
    client.command("arm")
    log("armed: drivers enabled, tendons going to pretension")
    t_end = time.monotonic() + 2.0
    tel = None
    while time.monotonic() < t_end:
        msgs = client.telemetry(timeout=0.1)
        if msgs and msgs[-1]["state"] in ("armed", "running"):
            tel = msgs[-1]
            break
        if msgs and msgs[-1]["state"] == "fault":
            raise DeviceError(f"the device faulted while arming: {', '.join(fault_names(msgs[-1]['faults']))}", "fault")
    if tel is None:
        raise LinkError("no telemetry in 2 s after arm: the device does not report its state")
    out["pretension_n"] = list(tel["tension"])
    home = home_check(camera, "home after pretension", home_tolerance_rad, wait_s)
    if home:
        out["home_after_pretension"] = home
    return out


def bring_to_safe_state(client: Client, timeout_s: float = 3.0) -> dict:
    """Stop and disarm (relax to pretension, drivers off), then wait until the device itself
    reports idle or fault; in fault, also wait for the relax (motor steps back to 0).
    Returns {"state", "confirmed", ...}; raises LinkError when the device does not answer."""
    for cmd in ("stop", "disarm"):
        try:
            client.command(cmd)
        except DeviceError:
            pass  # bad_state (not running) or fault_latched (the device is already in its safe state)
    t_end = time.monotonic() + timeout_s
    state = "?"
    while time.monotonic() < t_end:
        state, faults = client.device_state()
        if state == "idle":
            return {"state": "idle", "confirmed": True, "how": "disarmed: relaxing to pretension, then drivers disabled"}
        if state == "fault":
            tel = client.telemetry(timeout=0.1)
            if tel and all(v == 0 for v in tel[-1]["motor_steps"]):
                how = ("estop: relaxed to pretension, then drivers disabled" if "estop" in fault_names(faults)
                       else "the firmware's fault state: held, then relaxed to pretension")
                return {"state": "fault", "confirmed": True, "faults": fault_names(faults), "how": how}
        time.sleep(0.05)
    return {"state": state, "confirmed": False}


def run_trajectory(client: Client, traj, controller: str, camera=None, recorder: RunRecorder | None = None,
                   point_dt_s: float = 0.010, lead_s: float = 0.40, tail_s: float = 0.5, telemetry_divider: int = 1,
                   timeout_s: float | None = None, on_row=None, res: DeviceRun | None = None, stop: StopSignals | None = None,
                   silence_s: float = 0.5, arm: bool = True, finish: bool = True) -> DeviceRun:
    """Stream `traj` as time-stamped targets and record the telemetry until the trajectory's
    end; then (finish) stop and disarm. Rows go to `res.rows` (pass `res` to keep them when this
    raises) and to `recorder` as they come. Raises DeviceError if the device faults, LinkError if
    it goes silent for `silence_s` or stops answering, RunInterrupted on a stop signal."""
    res = res if res is not None else DeviceRun()
    if arm:
        client.set_param("telemetry.divider", telemetry_divider)
        hello = client.hello_info or {}
        if hello.get("state") == "fault" or (client.last_telemetry and client.last_telemetry["state"] == "fault"):
            raise not_idle("fault", hello.get("faults", 0), client.transport.url)
    n = int(round((traj.duration_s + tail_s) / point_dt_s)) + 1
    tp = np.arange(n) * point_dt_s
    stop_s = min(0.25, tail_s)
    pos = traj.stream_positions(tp, stop_s)
    # A trajectory that ends moving is brought to rest by its stream, and the run goes on until
    # it is (the stop command would hold the reference where it is: a jump to standstill). The
    # rows after the end are recorded; the metrics are over [0, duration].
    moving = float(np.max(np.abs(traj.evaluate([traj.duration_s])[1]))) > 1e-3
    if camera:
        camera.enabled.set()
    if arm:
        client.drain_telemetry()
        client.command("arm")
        tel = client.telemetry(timeout=2.0)
    else:
        tel = client.telemetry(timeout=0.5)
    if not tel:
        raise LinkError("no telemetry from the armed device")
    mcu_now = tel[-1]["t_us"]
    t0 = (mcu_now + 300_000) & 0xFFFFFFFF  # margin for a loaded host: the first targets must not arrive late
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
    res.started = True
    end_us = int(round((traj.duration_s + (stop_s if moving else 0.0)) * 1e6))
    wall_end = time.monotonic() + (timeout_s if timeout_s else 60.0 + 4 * traj.duration_s)
    held: collections.deque = collections.deque()  # telemetry waiting (<= 50 ms) for its true pose
    last_tel = time.monotonic()
    done = False

    def emit(final: bool = False) -> None:
        out = []
        now = time.monotonic()
        while held:
            f, t_rx = held[0]
            truth = None
            if camera is not None and camera.has_truth:
                truth = camera.truth.get(f["t_us"])
                if truth is None and not final and now - t_rx < 0.05 and \
                        (camera.latest_us is None or _wrap(camera.latest_us - f["t_us"]) < 0):
                    break  # its pose has not arrived yet
            held.popleft()
            row = _row(f, t0, camera, truth)
            res.rows.append(row)
            out.append(row)
        if recorder and out:
            recorder.append(out)

    try:
        while not done:
            if stop:
                stop.check()
            now = time.monotonic()
            if now > wall_end:
                raise LinkError("the run did not finish in time (no telemetry?)")
            if tel:
                last_tel = now
            elif now - last_tel > silence_s:
                why = client.link_down or f"no telemetry for {silence_s:g} s"
                raise LinkError(f"the device on {client.transport.url} went silent mid-run ({why})")
            for m in tel:
                f = m.fields
                held.append((f, now))
                mcu_now = f["t_us"]
                if f["state"] == "fault":
                    emit(final=True)
                    res.status = "fault: " + ",".join(fault_names(f["faults"]))
                    raise DeviceError(f"the device faulted during the run: {', '.join(fault_names(f['faults']))}", "fault")
                if _wrap(f["t_us"] - t0) >= end_us:
                    done = True
            emit()
            if on_row and res.rows:
                on_row(res)
            rel_now = _wrap(mcu_now - t0) / 1e6
            while not done and nxt < n and tp[nxt] < rel_now + lead_s:
                if not send_batch():
                    break
            if not done:
                tel = client.telemetry(timeout=0.02)
        t_end = time.monotonic() + 0.1
        while held and time.monotonic() < t_end:  # the last rows' true poses
            time.sleep(0.005)
            emit()
    finally:
        try:
            emit(final=True)
        except Exception:
            pass
        if finish:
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
    """Metrics of the recorded rows over [0, duration] (or what was recorded of it): the same
    function a report that recomputes them from timeseries.csv calls."""
    from .report import series_metrics

    a = np.asarray(res.rows, dtype=float).reshape(-1, len(COLUMNS))
    return series_metrics(dict(zip(COLUMNS, a.T)), duration_s)
