"""Frame sources behind one interface: camera, video file, image folder, and `sim`.

Every frame carries its capture time in seconds:
* camera: `time.monotonic()` taken right after the frame is grabbed (before decoding), the
  closest the host gets to the exposure; the driver's buffering delay is not removed.
* video file: the container's timestamp (CAP_PROP_POS_MSEC), else index / fps.
* image folder: index / fps (files in name order).
* sim: index / fps on the simulated clock, with the true pose in `Frame.truth`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm")


class SourceError(RuntimeError):
    """A source cannot be opened or read."""


@dataclass
class Frame:
    image: np.ndarray  # 8-bit grey
    capture_time: float  # s
    index: int
    truth: tuple[float, float] | None = None  # (theta_u, theta_f) rad, sim only


class FrameSource:
    """Iterate to get frames; `read()` returns None at the end. Use as a context manager."""

    name = "source"

    def read(self) -> Frame | None:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __iter__(self) -> Iterator[Frame]:
        while (f := self.read()) is not None:
            yield f

    def __enter__(self) -> "FrameSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _gray(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def _open_quietly(device: int | str):
    """cv2.VideoCapture(device) without OpenCV's own warnings for a camera that is not there
    (each backend it tries prints one): the caller says so in one line."""
    log = getattr(getattr(cv2, "utils", None), "logging", None)
    if log is None:
        return cv2.VideoCapture(device)
    level = log.getLogLevel()
    log.setLogLevel(log.LOG_LEVEL_ERROR)
    try:
        return cv2.VideoCapture(device)
    finally:
        log.setLogLevel(level)


class CameraSource(FrameSource):
    """A live camera by index (0, 1, ...) or device path (/dev/video0) through cv2.VideoCapture."""

    def __init__(self, device: int | str, width: int = 640, height: int = 480, clock: Callable[[], float] = time.monotonic):
        self.name = f"camera {device}"
        self.cap = _open_quietly(device)
        if not self.cap.isOpened():
            raise SourceError(f"cannot open camera {device!r} (is it connected, and not used by another program?)")
        self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        self.clock = clock
        self.index = 0

    def read(self) -> Frame | None:
        if not self.cap.grab():
            return None
        t = self.clock()
        ok, img = self.cap.retrieve()
        if not ok:
            return None
        self.index += 1
        return Frame(_gray(img), t, self.index - 1)

    def close(self) -> None:
        self.cap.release()


class VideoFileSource(FrameSource):
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.name = f"video {self.path}"
        if not self.path.is_file():
            raise SourceError(f"video file {self.path} not found")
        self.cap = cv2.VideoCapture(str(self.path))
        if not self.cap.isOpened():
            raise SourceError(f"cannot decode video file {self.path}")
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = fps if fps and math.isfinite(fps) and fps > 0 else 30.0
        self.index = 0

    def read(self) -> Frame | None:
        ok, img = self.cap.read()
        if not ok:
            return None
        ms = self.cap.get(cv2.CAP_PROP_POS_MSEC)
        t = ms / 1000.0 if (ms > 0 or self.index == 0) and math.isfinite(ms) else self.index / self.fps
        self.index += 1
        return Frame(_gray(img), t, self.index - 1)

    def close(self) -> None:
        self.cap.release()


class ImageFolderSource(FrameSource):
    def __init__(self, folder: str | Path, fps: float = 30.0):
        self.folder = Path(folder)
        self.name = f"folder {self.folder}"
        if not self.folder.is_dir():
            raise SourceError(f"image folder {self.folder} not found")
        self.files = sorted(p for p in self.folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise SourceError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in {self.folder}")
        self.fps = fps
        self.index = 0
        self.unreadable: list[str] = []  # files skipped: not decodable as images

    def read(self) -> Frame | None:
        while self.index < len(self.files):
            p = self.files[self.index]
            self.index += 1
            img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
            if img is not None:
                return Frame(img, (self.index - 1) / self.fps, self.index - 1)
            self.unreadable.append(str(p))
        return None


def sweep(t: float) -> tuple[float, float]:
    """The default sim motion: a slow Lissajous figure inside +-40 deg (rad)."""
    a = math.radians(40.0)
    return a * math.sin(2 * math.pi * 0.13 * t), a * math.sin(2 * math.pi * 0.07 * t + 0.5)


class SimSource(FrameSource):
    """Rendered frames of the wrist at `pose(t)` (rad), e.g. the plant's state in closed loop."""

    def __init__(self, pose: Callable[[float], tuple[float, float]] = sweep, fps: float = 60.0,
                 n_frames: int | None = None, renderer=None, effects=None, seed: int = 0):
        from ..sim.camera import CameraRenderer, Effects

        self.name = "sim"
        self.pose = pose
        self.fps = fps
        self.n_frames = n_frames
        self.renderer = renderer or CameraRenderer(seed=seed)
        self.effects = effects or Effects()
        self.index = 0

    def read(self) -> Frame | None:
        if self.n_frames is not None and self.index >= self.n_frames:
            return None
        t = self.index / self.fps
        u, f = self.pose(t)
        img = self.renderer.render(u, f, self.effects)
        self.index += 1
        return Frame(img, t, self.index - 1, (u, f))


class SimBoardSource(FrameSource):
    """The simulated camera (the default sim intrinsics) shown the ChArUco board of the marker sheet at
    random tilts and distances, a view every `interval_s` of capture time: what `camera calibrate`
    gets from a live camera, without one (its result is the sim camera's own calibration)."""

    def __init__(self, views: int, interval_s: float = 1.0, seed: int = 0):
        self.name = "sim (the board)"
        self.views, self.interval_s, self.seed = views, interval_s, seed
        self.index = 0

    def read(self) -> Frame | None:
        from ..sim.camera import charuco_views
        from .calibration import default_calibration

        if self.index >= self.views:
            return None
        # (one view a call, each from its own seed: the same views whatever is asked for)
        img = charuco_views(default_calibration(), 1, seed=self.seed * 100_003 + self.index)[0]
        self.index += 1
        return Frame(img, (self.index - 1) * max(self.interval_s, 1e-3), self.index - 1)


def open_source(spec: str, fps: float = 30.0, n_frames: int | None = None, seed: int = 0) -> FrameSource:
    """'sim', a camera index ('0'), a device path ('/dev/video0'), an image folder or a video file."""
    if spec == "sim":
        return SimSource(fps=fps if fps else 60.0, n_frames=n_frames, seed=seed)
    if spec.isdigit():
        return CameraSource(int(spec))
    p = Path(spec)
    if spec.startswith("/dev/"):
        return CameraSource(spec)
    if p.is_dir():
        return ImageFolderSource(p, fps=fps)
    if p.is_file():
        return VideoFileSource(p)
    raise SourceError(f"source {spec!r}: no such file or folder (a source is 'sim', a camera index, a /dev/video* path, "
                      "an image folder or a video file)")


def write_video(path: str | Path, frames, fps: float = 30.0, codec: str = "FFV1") -> int:
    """Write grey frames to a video file (FFV1 in .avi/.mkv is lossless); returns the count."""
    writer = None
    n = 0
    try:
        for img in frames:
            if writer is None:
                h, w = img.shape[:2]
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*codec), fps, (w, h), False)
                if not writer.isOpened():
                    raise SourceError(f"cannot write video {path} with codec {codec}")
            writer.write(img)
            n += 1
    finally:
        if writer is not None:
            writer.release()
    return n
