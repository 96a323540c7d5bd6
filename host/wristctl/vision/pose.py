"""Marker poses from four corners (both IPPE solutions) and the bend angles from the
relative rotation base marker -> disc-5 marker.

A square marker seen in perspective has two planar poses that explain its corners (a
"flip" of the tilt); IPPE returns both. For an obliquely seen marker the wrong one is
clearly worse by reprojection error; near square-on they nearly tie, and worse, the tilt
itself is then barely observable: a 60 px marker's corners move by ~0.02 px per degree of
tilt about an axis in the image plane, so 0.02 px of corner error is ~1 deg. The disc-5
marker faces the camera squarely near 9 deg ulnar (it is on a flag that faces the camera at
zero bend, and the camera sees it slightly from the side), and there both IPPE solutions are
1-2 deg off, on either side of the truth: no choice between them is right.

So the tracker (tracker.py) does not just take the lower error:
* `bend_candidates`: every pair (base solution, disc-5 solution) that is not clearly worse
  by reprojection error, with its relative rotation, angles and `bend_torsion` (the wrist
  has no torsion: a real pose is a `rotation_from_angles` bend within the range).
* `angle_std_per_px`: the predicted standard deviation of the angles per pixel of corner
  noise, from both markers' pose covariances; where it is large (the disc-5 marker square-on),
  or where two physical bends remain, the tip marker's *position* decides through the joint
  kinematic fit (refine.py), or the frame is reported lost.
Non-finite results are rejected throughout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..model.kinematics import angles_from_rotation, rotation_from_angles
from .layout import MarkerLayout, marker_object_points


def all_solutions(corners_px: np.ndarray, size_m: float, camera_matrix: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Both IPPE_SQUARE solutions (R, t, rms px) for undistorted corners, finite ones only, best first."""
    obj = marker_object_points(size_m)
    img = np.asarray(corners_px, dtype=np.float64).reshape(4, 1, 2)
    out = []
    # OpenCV's IPPE returns NaN when a marker edge is (to rounding) perpendicular to the line
    # of sight, e.g. in pure ulnar bends, and at square-on views: it takes sqrt(1 - |c|^2) of
    # a unit column c without clamping. General IPPE sometimes survives; otherwise the same
    # closed form is evaluated here with the clamp (`ippe_square`).
    for flag in (cv2.SOLVEPNP_IPPE_SQUARE, cv2.SOLVEPNP_IPPE):
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, img, camera_matrix, None, flags=flag)
        for r, t, e in zip(rvecs, tvecs, np.asarray(errs).ravel()) if n else ():
            r, t = np.asarray(r, float).ravel(), np.asarray(t, float).ravel()
            if np.all(np.isfinite(r)) and np.all(np.isfinite(t)) and math.isfinite(float(e)) and t[2] > 0:
                out.append((cv2.Rodrigues(r)[0], t, float(e)))
        if out:
            break
    if not out:
        out = [s for s in ippe_square(corners_px, size_m, camera_matrix)
               if np.all(np.isfinite(s[0])) and np.all(np.isfinite(s[1])) and math.isfinite(s[2]) and s[1][2] > 0]
    out.sort(key=lambda s: s[2])
    return out


def ippe_square(corners_px: np.ndarray, size_m: float, camera_matrix: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The two IPPE poses (Collins & Bartoli 2014) of a square marker, (R, t, rms px) each.

    The same closed form as OpenCV's SOLVEPNP_IPPE_SQUARE, with the two square roots of
    1 - |column|^2 clamped at zero (they are zero up to rounding when a marker edge is
    perpendicular to the line of sight, where OpenCV returns NaN). The error is OpenCV's:
    the RMS over the 8 corner coordinates, in pixels.
    """
    k = np.asarray(camera_matrix, dtype=float)
    obj = marker_object_points(size_m)
    px = np.asarray(corners_px, dtype=float).reshape(4, 2)
    uv = (np.column_stack([px, np.ones(4)]) @ np.linalg.inv(k).T)[:, :2]
    # homography object plane (x, y) -> normalised image, H[2, 2] = 1, from the 4 corners
    a = np.zeros((8, 8))
    b = np.zeros(8)
    for i, ((x, y, _), (u, v)) in enumerate(zip(obj, uv)):
        a[2 * i] = [x, y, 1, 0, 0, 0, -u * x, -u * y]
        a[2 * i + 1] = [0, 0, 0, x, y, 1, -v * x, -v * y]
        b[2 * i], b[2 * i + 1] = u, v
    try:
        h = np.append(np.linalg.solve(a, b), 1.0).reshape(3, 3)
    except np.linalg.LinAlgError:
        return []
    p, q = h[0, 2], h[1, 2]  # image of the marker centre
    jac = np.array([[h[0, 0] - h[2, 0] * p, h[0, 1] - h[2, 1] * p],
                    [h[1, 0] - h[2, 0] * q, h[1, 1] - h[2, 1] * q]])
    # Rv: rotation taking the ray (p, q, 1) to +z, transposed (as in IPPE)
    ray = np.array([p, q, 1.0]) / math.sqrt(p * p + q * q + 1.0)
    d = 1.0 / (1.0 + ray[2])
    rv = np.array([[1 - ray[0] ** 2 * d, -ray[0] * ray[1] * d, -ray[0]],
                   [-ray[0] * ray[1] * d, 1 - ray[1] ** 2 * d, -ray[1]],
                   [ray[0], ray[1], 1 - (ray[0] ** 2 + ray[1] ** 2) * d]]).T
    bm = np.array([[rv[0, 0] - p * rv[2, 0], rv[0, 1] - p * rv[2, 1]],
                   [rv[1, 0] - q * rv[2, 0], rv[1, 1] - q * rv[2, 1]]])
    try:
        am = np.linalg.solve(bm, jac)
    except np.linalg.LinAlgError:
        return []
    gamma = float(np.linalg.svd(am, compute_uv=False)[0])
    if not gamma > 1e-12:
        return []
    rt = am / gamma
    b0 = math.sqrt(max(0.0, 1.0 - rt[0, 0] ** 2 - rt[1, 0] ** 2))
    b1 = math.sqrt(max(0.0, 1.0 - rt[0, 1] ** 2 - rt[1, 1] ** 2))
    if -rt[0, 0] * rt[0, 1] - rt[1, 0] * rt[1, 1] < 0:
        b1 = -b1
    out = []
    for sgn in (1.0, -1.0):
        c0 = np.array([rt[0, 0], rt[1, 0], sgn * b0])
        c1 = np.array([rt[0, 1], rt[1, 1], sgn * b1])
        r = rv @ np.column_stack([c0, c1, np.cross(c0, c1)])
        u_, _, vt_ = np.linalg.svd(r)  # re-orthonormalise (the clamp can leave |c| = 1 - eps)
        r = u_ @ vt_
        # translation by linear least squares: u (R X + t)_z = (R X + t)_x, likewise v
        rx = obj @ r.T
        lhs = np.zeros((8, 3))
        rhs = np.zeros(8)
        lhs[0::2, 0], lhs[0::2, 2] = 1.0, -uv[:, 0]
        lhs[1::2, 1], lhs[1::2, 2] = 1.0, -uv[:, 1]
        rhs[0::2] = uv[:, 0] * rx[:, 2] - rx[:, 0]
        rhs[1::2] = uv[:, 1] * rx[:, 2] - rx[:, 1]
        t = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
        pc = rx + t
        if np.any(pc[:, 2] <= 0):
            continue
        proj = (pc / pc[:, 2:3]) @ k.T
        err = float(np.sqrt(np.mean((proj[:, :2] - px) ** 2)))
        out.append((r, t, err))
    return out


def relative_tip_rotation(layout: MarkerLayout, r_cam_base_marker: np.ndarray, r_cam_tip_marker: np.ndarray) -> np.ndarray:
    """Rotation base frame -> tip frame from the two markers' camera-frame rotations and their mounts."""
    r_bm, _ = layout.base_marker_pose()
    r_tm, _ = layout.tip_marker_pose()
    return r_bm @ r_cam_base_marker.T @ r_cam_tip_marker @ r_tm.T


def angles_from_markers(layout: MarkerLayout, r_cam_base_marker: np.ndarray, r_cam_tip_marker: np.ndarray) -> tuple[float, float]:
    """(theta_ulnar, theta_flexion) in rad from the relative rotation, in the kinematics' convention."""
    return angles_from_rotation(relative_tip_rotation(layout, r_cam_base_marker, r_cam_tip_marker))


def bend_torsion(rot_base_tip: np.ndarray) -> float:
    """Angle (rad) between a relative rotation and the nearest no-torsion bend with the same
    tip axis, `rotation_from_angles(*angles_from_rotation(R))`: the torsion about the tip axis."""
    r = np.asarray(rot_base_tip, dtype=float)
    d = rotation_from_angles(*angles_from_rotation(r)).T @ r
    return math.acos(max(-1.0, min(1.0, (float(np.trace(d)) - 1.0) / 2.0)))


@dataclass(frozen=True)
class BendCandidate:
    """One pair of IPPE solutions (base marker, disc-5 marker) read as a bend."""

    base: tuple[np.ndarray, np.ndarray, float]  # (R, t, rms px) of the base marker
    tip: tuple[np.ndarray, np.ndarray, float]  # (R, t, rms px) of the disc-5 marker
    theta_u: float
    theta_f: float
    torsion: float  # rad, see bend_torsion

    @property
    def reprojection_px(self) -> float:
        return self.base[2] + self.tip[2]

    def plausible(self, max_torsion_rad: float, max_bend_rad: float) -> bool:
        return (self.torsion <= max_torsion_rad and abs(self.theta_u) <= max_bend_rad
                and abs(self.theta_f) <= max_bend_rad)


def not_clearly_worse(sols, ratio: float = 3.0, margin_px: float = 0.05) -> list:
    """The solutions (sorted best first) whose error is within ratio x best + margin."""
    if not sols:
        return []
    limit = ratio * sols[0][2] + margin_px
    return [s for s in sols if s[2] <= limit]


def bend_candidates(layout: MarkerLayout, base_sols, tip_sols) -> list[BendCandidate]:
    """Each (base, disc-5) pair of solutions not clearly worse by reprojection error, as a
    bend with its torsion, lowest total error first."""
    out = []
    for b in not_clearly_worse(base_sols):
        for t in not_clearly_worse(tip_sols):
            rel = relative_tip_rotation(layout, b[0], t[0])
            tu, tf = angles_from_rotation(rel)
            if math.isfinite(tu) and math.isfinite(tf):
                out.append(BendCandidate(b, t, tu, tf, bend_torsion(rel)))
    out.sort(key=lambda c: c.reprojection_px)
    return out


def projection_jacobian(pc: np.ndarray, camera_matrix: np.ndarray) -> np.ndarray:
    """d(u, v)/dP of the pinhole projection of camera-frame points pc (n, 3): (n, 2, 3)."""
    k = np.asarray(camera_matrix, dtype=float)
    x, y, z = pc[:, 0], pc[:, 1], pc[:, 2]
    iz = 1.0 / z
    jp = np.zeros((len(pc), 2, 3))
    jp[:, 0, 0] = k[0, 0] * iz
    jp[:, 0, 2] = -k[0, 0] * x * iz * iz
    jp[:, 1, 1] = k[1, 1] * iz
    jp[:, 1, 2] = -k[1, 1] * y * iz * iz
    return jp


def pose_perturbation_jacobian(lever: np.ndarray) -> np.ndarray:
    """dP/d(omega, v) = [-[lever]x | I], (n, 3, 6), for points moved by a left perturbation of a
    pose, P + omega x lever + v; lever is the part of P the rotation turns."""
    skew = np.zeros((len(lever), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2] = lever[:, 2], -lever[:, 1]
    skew[:, 1, 0], skew[:, 1, 2] = -lever[:, 2], lever[:, 0]
    skew[:, 2, 0], skew[:, 2, 1] = lever[:, 1], -lever[:, 0]
    return np.concatenate([skew, np.broadcast_to(np.eye(3), (len(lever), 3, 3))], axis=2)


def pose_rotation_covariance(rot: np.ndarray, trans: np.ndarray, size_m: float, camera_matrix: np.ndarray) -> np.ndarray:
    """3x3 covariance of a marker's rotation (left perturbation, rad^2) per px^2 of independent
    corner noise: the rotation block of (J^T J)^-1 with J the 8x6 Jacobian of the corners."""
    rx = marker_object_points(size_m) @ np.asarray(rot, float).T  # R' = exp(omega) R turns R X
    pc = rx + np.asarray(trans, float)
    jac = np.einsum("nij,njk->nik", projection_jacobian(pc, camera_matrix), pose_perturbation_jacobian(rx)).reshape(8, 6)
    try:
        cov = np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        return np.full((3, 3), np.inf)
    return cov[:3, :3]


def _angles_of_axis(z: np.ndarray) -> np.ndarray:
    s = math.hypot(float(z[0]), float(z[1]))
    if s < 1e-15:
        return np.zeros(2)
    return math.atan2(s, float(z[2])) * np.array([z[0], z[1]]) / s


def angle_std_per_px(layout: MarkerLayout, camera_matrix: np.ndarray, cand: BendCandidate) -> float:
    """Predicted standard deviation (rad) of the worse-determined direction of (theta_u,
    theta_f) per px of corner noise, from both markers' pose covariances (first order)."""
    r_bm, _ = layout.base_marker_pose()
    r_tm, _ = layout.tip_marker_pose()
    rb, rt = cand.base[0], cand.tip[0]
    m = r_bm @ rb.T
    n = rt @ r_tm.T[:, 2]  # tip axis in the camera frame
    z = m @ n
    h = 1e-6
    g = np.column_stack([(_angles_of_axis(z + h * e) - _angles_of_axis(z - h * e)) / (2 * h) for e in np.eye(3)])
    nx = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    a_tip = -g @ m @ nx  # d angles / d omega_tip; the base marker's is its negative
    cov = a_tip @ (pose_rotation_covariance(rt, cand.tip[1], layout.tip_size_m, camera_matrix)
                   + pose_rotation_covariance(rb, cand.base[1], layout.base_size_m, camera_matrix)) @ a_tip.T
    if not np.all(np.isfinite(cov)):
        return math.inf
    return math.sqrt(max(0.0, float(np.linalg.eigvalsh(cov).max())))
