"""Camera feedback for `wristctl run`: where the FEEDBACK frames come from.

Four feeds, one interface (a daemon thread; `enabled` gates sending; `last` is the newest
measurement; `sent` / `lost` count frames):

* `ideal`, `realistic` (`PoseCamera`): the plant's true pose from a twin's side channel, sent
  as is (ideal: every tick) or as a 60 Hz camera with latency and noise (realistic).
* `sim` (`RenderedCamera`): the true pose at 60 Hz of MCU time -> an image rendered with
  `wristctl.sim.camera` -> the real detector (`vision.feedback.RenderedFeedback`) -> FEEDBACK,
  so the loop closes through the real vision path. A lost frame sends nothing (the
  firmware's feedback watchdog is the safety net).
* a real camera (`LiveCamera`): `vision.sources.CameraSource` + `vision.Tracker` with the
  user's calibration; capture times (host monotonic clock) are converted to MCU time with the
  ping clock offset, refreshed by the run loop (`set_clock_offset`).

Every feed that reads the side channel keeps the true pose per MCU tick in `truth` (for the
record and the metrics); a real camera has no truth.
"""
from __future__ import annotations

import collections
import math
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from .link.transport import LinkError
from .vdev import unpack_poses

ANGLE_LIMIT = 1.99  # the feedback field's range (angle16: +-2 rad)


@dataclass(frozen=True)
class CameraSample:
    """One camera result in MCU time: ok False = markers lost (nothing was sent)."""

    capture_us: int
    ok: bool
    theta_u: float = math.nan
    theta_f: float = math.nan
    reason: str = ""


class Feed(threading.Thread):
    kind = "feed"
    has_truth = False

    def __init__(self, client, name: str):
        super().__init__(name=name, daemon=True)
        self.client = client
        self.enabled = threading.Event()
        self._halt = threading.Event()
        self.sent = 0
        self.lost = 0
        self.reasons: collections.Counter = collections.Counter()  # why the lost ones were lost
        self.send_errors = 0  # samples the link could not take (the run itself then ends in a lost link)
        self.last: CameraSample | None = None
        self.last_ok: CameraSample | None = None
        self.history: collections.deque[CameraSample] = collections.deque(maxlen=256)  # recent ok samples
        self.truth: dict[int, tuple[float, float]] = {}
        self.latest_us: int | None = None
        self.error: str | None = None

    def stop(self) -> None:
        self._halt.set()
        if self.ident is not None:  # (a run that failed before the feed started)
            self.join(2.0)

    def _send(self, s: CameraSample) -> None:
        self.last = s
        if not s.ok:
            self.lost += 1
            self.reasons[s.reason or "unknown"] += 1
            return
        self.last_ok = s
        self.history.append(s)
        if not self.enabled.is_set():
            return
        try:
            self.client.stream("feedback", capture_us=s.capture_us & 0xFFFFFFFF,
                               ulnar_radial=max(-ANGLE_LIMIT, min(ANGLE_LIMIT, s.theta_u)),
                               flexion_extension=max(-ANGLE_LIMIT, min(ANGLE_LIMIT, s.theta_f)), quality=1.0)
            self.sent += 1
        except LinkError:
            self.send_errors += 1

    def sample_at(self, t_us: int) -> CameraSample | None:
        """The newest ok sample captured at or before MCU time t_us (what the firmware could have had)."""
        for s in reversed(list(self.history)):  # a copy: the feed thread appends
            if ((t_us - s.capture_us + 2**31) % 2**32 - 2**31) >= 0:
                return s
        return None

    def describe(self) -> dict:
        return {"kind": self.kind}


class _PoseReader(Feed):
    """Reads the side channel (b"WPOS" packets, see wristctl.vdev) into `truth`."""

    has_truth = True
    KEEP_US = 20_000_000  # keep 20 s of true poses (the run loop reads them within ms)

    def __init__(self, client, pose_socket: str, name: str):
        super().__init__(client, name)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self.sock.connect(pose_socket)
        self.sock.settimeout(0.05)
        self._order: collections.deque[int] = collections.deque()

    def stop(self) -> None:
        super().stop()
        self.sock.close()

    def _keep(self, t_us: int, tu: float, tf: float) -> None:
        self.truth[t_us] = (tu, tf)
        self._order.append(t_us)
        while self._order and ((t_us - self._order[0]) & 0xFFFFFFFF) > self.KEEP_US:
            self.truth.pop(self._order.popleft(), None)

    def _recv_batch(self) -> list | None:
        """All records waiting (blocks up to 50 ms for the first); None when the channel closed."""
        try:
            pkt = self.sock.recv(65536)
        except socket.timeout:
            return []
        except OSError:
            return None
        if not pkt:
            return None
        recs = list(unpack_poses(pkt))
        self.sock.setblocking(False)
        try:
            while True:
                try:
                    pkt = self.sock.recv(65536)
                except (BlockingIOError, socket.timeout):
                    break
                if not pkt:
                    break
                recs.extend(unpack_poses(pkt))
        finally:
            self.sock.settimeout(0.05)
        return recs

    def run(self) -> None:
        while not self._halt.is_set():
            recs = self._recv_batch()
            if recs is None:
                self.error = "the pose side channel closed"
                return
            if recs:
                for r in recs:
                    self._keep(r[0], r[1], r[2])
                self.latest_us = recs[-1][0]
                self.on_poses(recs)

    def on_poses(self, recs) -> None:
        pass


class PoseCamera(_PoseReader):
    """`ideal` / `realistic`: the true pose as feedback (realistic: rate, latency, noise)."""

    def __init__(self, client, pose_socket: str, mode: str, rate_hz: float = 60.0, latency_s: float = 0.030,
                 noise_deg: float = 0.1, seed: int = 1):
        super().__init__(client, pose_socket, "wristctl-posecamera")
        self.kind = mode
        self.rate_hz, self.latency_us, self.noise = rate_hz, latency_s * 1e6, math.radians(noise_deg)
        self.rng = np.random.default_rng(seed)
        self._next_capture: float | None = None
        self._pending: list[tuple[float, int, float, float]] = []

    def on_poses(self, recs) -> None:
        if self.kind == "ideal":
            t_us, tu, tf = recs[-1][:3]
            self._send(CameraSample(t_us, True, tu, tf))
            return
        for t_us, tu, tf, _wu, _wf in recs:
            if self._next_capture is None:
                self._next_capture = float(t_us)
            if t_us >= self._next_capture:
                n = self.rng.normal(0.0, self.noise, 2)
                self._pending.append((t_us + self.latency_us, t_us, tu + n[0], tf + n[1]))
                self._next_capture += 1e6 / self.rate_hz
            while self._pending and self._pending[0][0] <= t_us:
                _, tc, u, f = self._pending.pop(0)
                self._send(CameraSample(tc, True, u, f))

    def describe(self) -> dict:
        d = {"kind": self.kind, "source": "side channel (true pose)"}
        if self.kind == "realistic":
            d.update(rate_hz=self.rate_hz, latency_s=self.latency_us / 1e6, noise_deg=math.degrees(self.noise))
        return d


class RenderedCamera(_PoseReader):
    """`sim`: true pose -> rendered image -> the real detector -> FEEDBACK, at `rate_hz` of MCU time.

    The capture time sent is the MCU time of the pose rendered; the latency the firmware sees is
    the real one of this pipeline (side channel + render + detection + link)."""

    kind = "sim"

    def __init__(self, client, pose_socket: str, rate_hz: float = 60.0, effects=None, seed: int = 0):
        super().__init__(client, pose_socket, "wristctl-renderedcamera")
        from .sim.camera import Effects
        from .vision.feedback import RenderedFeedback

        self.rate_hz = rate_hz
        self.effects = effects or Effects()
        self.feedback = RenderedFeedback(effects=self.effects, seed=seed)
        self._next_capture: int | None = None
        self.processing_s: list[float] = []

    def on_poses(self, recs) -> None:
        period = int(round(1e6 / self.rate_hz))
        pick = None
        for r in recs:
            t_us = r[0]
            if self._next_capture is None or ((t_us - self._next_capture + 2**31) % 2**32 - 2**31) >= 0:
                pick = r
                # the next capture one period later (frames the renderer could not keep up with are skipped)
                self._next_capture = (t_us + period) & 0xFFFFFFFF
        if pick is None:
            return
        t0 = time.perf_counter()
        m = self.feedback.measure(pick[1], pick[2], pick[0] / 1e6)
        self.processing_s.append(time.perf_counter() - t0)
        self._send(CameraSample(pick[0], m.ok, m.theta_u, m.theta_f, m.reason))

    def describe(self) -> dict:
        c = self.feedback.renderer.calibration
        e = self.effects
        p = np.asarray(self.processing_s) if self.processing_s else np.zeros(1)
        return {"kind": "sim", "source": "rendered markers (wristctl.sim.camera) -> Tracker", "rate_hz": self.rate_hz,
                "calibration": c.to_json(), "effects": {k: getattr(e, k) for k in e.__dataclass_fields__},
                "frames_sent": self.sent, "frames_lost": self.lost, "lost_reasons": dict(self.reasons),
                "processing_ms_median": float(np.median(p) * 1e3)}


class LiveCamera(Feed):
    """A real camera: frames -> Tracker (the user's calibration) -> FEEDBACK in MCU time."""

    kind = "camera"

    def __init__(self, client, device, calibration, layout, calibration_path: str, source=None):
        super().__init__(client, "wristctl-livecamera")
        from .vision.sources import CameraSource
        from .vision.tracker import Tracker

        w, h = calibration.image_size
        self.source = source if source is not None else CameraSource(device, width=w, height=h)
        self.device = device
        self.calibration = calibration
        self.calibration_path = calibration_path
        self.tracker = Tracker(calibration, layout)
        self.offset_us: float | None = None  # MCU time = host monotonic us + offset
        self.frames = 0

    def set_clock_offset(self, offset_us: float) -> None:
        self.offset_us = offset_us

    def check_frame_size(self, timeout_s: float = 3.0) -> tuple[int, int]:
        """Grab one frame now (before the thread starts): its size must be the calibration's."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            f = self.source.read()
            if f is not None:
                h, w = f.image.shape[:2]
                return w, h
        raise LinkError(f"camera {self.device!r} delivered no frame in {timeout_s:g} s")

    def stop(self) -> None:
        super().stop()
        self.source.close()

    def run(self) -> None:
        while not self._halt.is_set():
            f = self.source.read()
            if f is None:
                self.error = (f"camera {self.device!r} stopped delivering frames after {self.frames}: unplugged, "
                              "or taken by another program?")
                return
            self.frames += 1
            m = self.tracker.process(f.image, f.capture_time)
            if self.offset_us is None:
                continue
            t_us = int(round(f.capture_time * 1e6 + self.offset_us)) & 0xFFFFFFFF
            self._send(CameraSample(t_us, m.ok, m.theta_u, m.theta_f, m.reason))

    def describe(self) -> dict:
        return {"kind": "camera", "device": self.device, "calibration_file": self.calibration_path,
                "calibration": self.calibration.to_json(), "frames": self.frames, "frames_sent": self.sent,
                "frames_lost": self.lost, "lost_reasons": dict(self.reasons), "error": self.error}
