"""Marker pose from four corners (IPPE, the better of its two solutions) and the bend angles
from the relative rotation base marker -> disc-5 marker.

A square marker seen in perspective has two planar poses that explain its corners (a
"flip" of the tilt); IPPE returns both. We keep the one with the lower reprojection error
and reject non-finite results. For an obliquely seen marker the wrong one is clearly worse;
near square-on they nearly tie, which is why the base marker is mounted obliquely and why
`refine.py` then uses the wrist model across both markers.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..model.kinematics import angles_from_rotation
from .layout import MarkerLayout, marker_object_points


@dataclass(frozen=True)
class MarkerPose:
    rot: np.ndarray  # marker frame -> camera frame
    trans: np.ndarray  # marker centre in the camera frame (m)
    reprojection_px: float  # RMS over the 4 corners
    alternative_px: float  # RMS of the rejected IPPE solution (inf if none)


def choose_solution(rvecs, tvecs, errors) -> tuple[np.ndarray, np.ndarray, float, float] | None:
    """The finite (rvec, tvec) with the lowest reprojection error, its error and the next best's."""
    cands = []
    for r, t, e in zip(rvecs, tvecs, np.asarray(errors, dtype=float).ravel()):
        r = np.asarray(r, dtype=float).ravel()
        t = np.asarray(t, dtype=float).ravel()
        if np.all(np.isfinite(r)) and np.all(np.isfinite(t)) and math.isfinite(float(e)) and t[2] > 0:
            cands.append((float(e), r, t))
    if not cands:
        return None
    cands.sort(key=lambda c: c[0])
    alt = cands[1][0] if len(cands) > 1 else math.inf
    return cands[0][1], cands[0][2], cands[0][0], alt


def all_solutions(corners_px: np.ndarray, size_m: float, camera_matrix: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Both IPPE_SQUARE solutions (R, t, rms px) for undistorted corners, finite ones only, best first."""
    obj = marker_object_points(size_m)
    img = np.asarray(corners_px, dtype=np.float64).reshape(4, 1, 2)
    out = []
    # IPPE_SQUARE returns NaN for a trapezoid exactly mirror-symmetric about the principal
    # point's column (it happens in renders, e.g. pure ulnar bends); general IPPE, the same
    # two-solution planar method without the square shortcut, handles it.
    for flag in (cv2.SOLVEPNP_IPPE_SQUARE, cv2.SOLVEPNP_IPPE):
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, camera_matrix, None, flags=flag)
        for r, t, e in zip(rvecs, tvecs, np.asarray(errs).ravel()) if n else ():
            r, t = np.asarray(r, float).ravel(), np.asarray(t, float).ravel()
            if np.all(np.isfinite(r)) and np.all(np.isfinite(t)) and math.isfinite(float(e)) and t[2] > 0:
                out.append((cv2.Rodrigues(r)[0], t, float(e)))
        if out:
            break
    out.sort(key=lambda s: s[2])
    return out


def marker_pose(corners_px: np.ndarray, size_m: float, camera_matrix: np.ndarray) -> MarkerPose | None:
    """Pose of one marker from its undistorted corners (ArUco order), or None if not finite."""
    sols = all_solutions(corners_px, size_m, camera_matrix)
    if not sols:
        return None
    alt = sols[1][2] if len(sols) > 1 else math.inf
    return MarkerPose(sols[0][0], sols[0][1], sols[0][2], alt)


def relative_tip_rotation(layout: MarkerLayout, r_cam_base_marker: np.ndarray, r_cam_tip_marker: np.ndarray) -> np.ndarray:
    """Rotation base frame -> tip frame from the two markers' camera-frame rotations and their mounts."""
    r_bm, _ = layout.base_marker_pose()
    r_tm, _ = layout.tip_marker_pose()
    return r_bm @ r_cam_base_marker.T @ r_cam_tip_marker @ r_tm.T


def angles_from_markers(layout: MarkerLayout, r_cam_base_marker: np.ndarray, r_cam_tip_marker: np.ndarray) -> tuple[float, float]:
    """(theta_ulnar, theta_flexion) in rad from the relative rotation, in the kinematics' convention."""
    return angles_from_rotation(relative_tip_rotation(layout, r_cam_base_marker, r_cam_tip_marker))
