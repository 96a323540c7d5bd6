"""Camera intrinsics: the default sim calibration, ChArUco calibration, and its JSON file.

A calibration is refused (CalibrationError, nothing saved) when there are too few usable
views or the RMS reprojection error is above a threshold: a bad calibration silently
biases every angle, so it is better to have none.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable

import cv2
import numpy as np

from .layout import CharucoSpec

FORMAT = "wristctl-camera-calibration/1"


class CalibrationError(ValueError):
    """A calibration cannot be computed, is not good enough, or a file is unreadable.
    `without_board`: the indices of the images in which the board was not found (too few views)."""

    def __init__(self, message: str, without_board: list[int] | None = None):
        super().__init__(message)
        self.without_board = without_board or []


@dataclass(frozen=True)
class Calibration:
    camera_matrix: np.ndarray  # 3x3
    dist_coeffs: np.ndarray  # OpenCV order k1 k2 p1 p2 k3 (...)
    image_size: tuple[int, int]  # (width, height) px
    rms_px: float = 0.0
    n_views: int = 0
    source: str = "default"
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1, 1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0, 2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1, 2])

    def to_json(self) -> dict:
        return {
            "format": FORMAT,
            "image_size_px": list(self.image_size),
            "camera_matrix": np.asarray(self.camera_matrix, float).tolist(),
            "dist_coeffs": np.asarray(self.dist_coeffs, float).ravel().tolist(),
            "rms_reprojection_error_px": float(self.rms_px),
            "n_views": int(self.n_views),
            "source": self.source,
            "created": self.created,
        }

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        p.write_text(json.dumps(self.to_json(), indent=2) + "\n", encoding="utf-8")
        return p

    @classmethod
    def from_json(cls, data: dict, source: str = "<memory>") -> "Calibration":
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            found = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise CalibrationError(f"{source}: not a wristctl camera calibration (format {found!r}, expected {FORMAT!r})")
        try:
            k = np.array(data["camera_matrix"], dtype=float)
            d = np.array(data["dist_coeffs"], dtype=float)
            size = tuple(int(v) for v in data["image_size_px"])
            rms_px = float(data.get("rms_reprojection_error_px", math.nan))
            n_views = int(data.get("n_views", 0))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"{source}: malformed calibration file: {exc}") from None
        if k.shape != (3, 3) or not np.all(np.isfinite(k)) or k[0, 0] <= 0 or k[1, 1] <= 0:
            raise CalibrationError(f"{source}: camera_matrix must be a finite 3x3 matrix with positive focal lengths")
        if d.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(d)):
            raise CalibrationError(f"{source}: dist_coeffs must be 4, 5, 8, 12 or 14 finite numbers")
        if len(size) != 2 or min(size) <= 0:
            raise CalibrationError(f"{source}: image_size_px must be [width, height]")
        return cls(k, d, size, rms_px, n_views, str(data.get("source", source)), str(data.get("created", "")))

    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        p = Path(path)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except OSError as exc:
            raise CalibrationError(f"{p}: cannot read: {exc}") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:  # (a truncated, corrupt or binary file)
            raise CalibrationError(f"{p}: not valid JSON ({exc}): make it again with wristctl camera calibrate") from None
        return cls.from_json(data, source=str(p))


def default_calibration(width: int = 640, height: int = 480, focal_px: float = 700.0) -> Calibration:
    """The sim camera: ideal pinhole, 700 px focal length, centred principal point, no distortion."""
    k = np.array([[focal_px, 0.0, (width - 1) / 2.0], [0.0, focal_px, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    return Calibration(k, np.zeros(5), (width, height), 0.0, 0, "default-sim", "")


@dataclass
class BoardView:
    """The ChArUco corners found in one image."""

    object_points: np.ndarray  # (n, 3)
    image_points: np.ndarray  # (n, 2)


def detect_board(image: np.ndarray, spec: CharucoSpec = CharucoSpec(), min_corners: int = 6) -> BoardView | None:
    """ChArUco corners of one view, or None when fewer than `min_corners` are found."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    board = spec.board()
    det = cv2.aruco.CharucoDetector(board)
    ch_corners, ch_ids, _, _ = det.detectBoard(gray)
    if ch_ids is None or len(ch_ids) < min_corners:
        return None
    obj, img = board.matchImagePoints(ch_corners, ch_ids)
    if obj is None or len(obj) < min_corners:
        return None
    return BoardView(obj.reshape(-1, 3).astype(np.float32), img.reshape(-1, 2).astype(np.float32))


def calibrate(
    images: Iterable[np.ndarray],
    spec: CharucoSpec = CharucoSpec(),
    min_views: int = 8,
    max_rms_px: float = 1.0,
    min_corners: int = 6,
    source: str = "charuco",
) -> Calibration:
    """Intrinsics and distortion (k1 k2 p1 p2 k3) from ChArUco views.

    Raises CalibrationError when fewer than `min_views` images show the board with at least
    `min_corners` corners, when the images differ in size, or when the RMS reprojection error
    exceeds `max_rms_px`.
    """
    views: list[BoardView] = []
    without_board: list[int] = []
    size = None
    n_images = 0
    for img in images:
        n_images += 1
        h, w = img.shape[:2]
        if size is None:
            size = (w, h)
        elif size != (w, h):
            raise CalibrationError(f"image {n_images} is {w}x{h} px, the first was {size[0]}x{size[1]} px: all views must come from one camera mode")
        v = detect_board(img, spec, min_corners)
        if v is not None:
            views.append(v)
        else:
            without_board.append(n_images - 1)
    if len(views) < min_views:
        raise CalibrationError(
            f"only {len(views)} of {n_images} images show the ChArUco board with >= {min_corners} corners; "
            f"need at least {min_views} views (the board still, in focus and lit, tilted in different directions, filling "
            "the image)",
            without_board,
        )
    k0 = np.array([[max(size), 0, size[0] / 2], [0, max(size), size[1] / 2], [0, 0, 1]], dtype=float)
    rms, k, d, rvecs, _ = cv2.calibrateCamera(
        [v.object_points for v in views], [v.image_points for v in views], size, k0, np.zeros(5),
        flags=cv2.CALIB_USE_INTRINSIC_GUESS,
    )
    if not (math.isfinite(rms) and np.all(np.isfinite(k)) and np.all(np.isfinite(d))):
        raise CalibrationError("calibration diverged (non-finite result); take more varied views")
    if rms > max_rms_px:
        raise CalibrationError(
            f"RMS reprojection error {rms:.3f} px is above the limit {max_rms_px:.3f} px: refusing this calibration "
            f"(blurred or moving views, a bent board, or images from different cameras)"
        )
    # A low RMS does not show that the views constrain the focal length: views of one pose fit
    # any of a family of intrinsics equally well (and give fx != fy on square pixels).
    spread = tilt_spread_deg(rvecs)
    if spread < MIN_TILT_SPREAD_DEG:
        raise CalibrationError(
            f"the board's orientation varies by only {spread:.1f} deg over the {len(views)} views (need "
            f">= {MIN_TILT_SPREAD_DEG:g} deg): tilt it left, right, up and down between views"
        )
    aspect = float(k[0, 0] / k[1, 1])
    if abs(aspect - 1.0) > MAX_ASPECT_ERROR:
        raise CalibrationError(
            f"fx {k[0, 0]:.1f} px and fy {k[1, 1]:.1f} px differ by {abs(aspect - 1) * 100:.0f} % (square pixels give "
            f"about 1 %): the views do not pin the focal length down; take more varied, tilted views"
        )
    return Calibration(k, d.ravel(), size, float(rms), len(views), source)


MIN_TILT_SPREAD_DEG = 10.0
MAX_ASPECT_ERROR = 0.1


def tilt_spread_deg(rvecs) -> float:
    """The largest angle between the board's normals over the views (deg)."""
    normals = [cv2.Rodrigues(np.asarray(r, dtype=float))[0][:, 2] for r in rvecs]
    best = 0.0
    for i, a in enumerate(normals):
        for b in normals[i + 1:]:
            best = max(best, math.degrees(math.acos(max(-1.0, min(1.0, float(np.dot(a, b)))))))
    return best
