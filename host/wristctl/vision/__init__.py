"""Camera feedback: ArUco tracking of the wrist's two bending angles.

layout (marker IDs, sizes, mounts), calibration (intrinsics, ChArUco), edges and pose
(corners -> marker poses -> angles), refine (optional joint kinematic fit), tracker
(per-frame pipeline), feedback (rendered images -> the tracker, for `run --camera sim`),
sources (camera, video, folder, sim), sheet (printable markers),
bench and commands (the CLI edge, in degrees).
"""
from .calibration import Calibration, CalibrationError, calibrate, default_calibration
from .layout import CharucoSpec, MarkerLayout, default_layout
from .tracker import Measurement, Tracker, TrackerSettings

__all__ = [
    "Calibration", "CalibrationError", "calibrate", "default_calibration",
    "CharucoSpec", "MarkerLayout", "default_layout",
    "Measurement", "Tracker", "TrackerSettings",
]
