"""Joint refinement of the bend from both markers' corners through the wrist kinematics.

Why: a ~60 px marker seen square-on has a badly determined tilt (its corners move by only
~w^2/(4f) ~ 1.3 px per radian of tilt), and with a disc-5 marker that stays visible over the
whole range there is always a bend at which it faces the camera. The relative rotation of
two independent IPPE poses is then good to ~1 deg, not 0.2 deg. The disc-5 marker's
*position* relative to the base marker, however, is measured to hundredths of a millimetre,
and the constant-curvature kinematics tie it to the same two angles as its rotation.

So we fit 8 parameters (the camera pose of the wrist base frame, 6, and theta_u, theta_f)
to the 8 undistorted corners (16 residuals) with Gauss-Newton, starting from the base
marker's pose and the relative-rotation angles (both IPPE solutions of the disc-5 marker are
tried; the lower final residual wins). The tip pose comes from `tip_position` and
`rotation_from_angles`, the same functions the renderer and the controller use.
The RMS residual says how well the two markers agree with the model: a high value means a
bad detection, a moved bracket or a wrist that is not bending at constant curvature.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..model.kinematics import rotation_from_angles, tip_position
from .layout import MarkerLayout, marker_object_points
from .pose import pose_perturbation_jacobian, projection_jacobian


@dataclass(frozen=True)
class Fit:
    theta_u: float
    theta_f: float
    rms_px: float
    iterations: int
    converged: bool
    rot: np.ndarray  # base frame -> camera frame
    trans: np.ndarray


class KinematicFit:
    """Pre-computed marker geometry for repeated fits with one layout and camera matrix."""

    def __init__(self, layout: MarkerLayout, camera_matrix: np.ndarray) -> None:
        self.layout = layout
        self.k = np.asarray(camera_matrix, dtype=float)
        r_bm, t_bm = layout.base_marker_pose()
        r_tm, t_tm = layout.tip_marker_pose()
        self.base_pts = marker_object_points(layout.base_size_m) @ r_bm.T + t_bm
        self.tip_local = marker_object_points(layout.tip_size_m) @ r_tm.T + t_tm
        self.length = layout.section_length_m

    def tip_points(self, theta_u: float, theta_f: float) -> np.ndarray:
        r = rotation_from_angles(theta_u, theta_f)
        return self.tip_local @ r.T + tip_position(theta_u, theta_f, self.length)

    def _project(self, pc: np.ndarray) -> np.ndarray:
        k = self.k
        return np.column_stack([k[0, 0] * pc[:, 0] / pc[:, 2] + k[0, 2], k[1, 1] * pc[:, 1] / pc[:, 2] + k[1, 2]])

    def fit(self, obs: np.ndarray, rot: np.ndarray, trans: np.ndarray, theta: tuple[float, float],
            max_iter: int = 12, tol: float = 1e-10) -> Fit:
        """obs: (8, 2) undistorted corners, base marker's 4 then the disc-5 marker's 4."""
        k = self.k
        rot, trans = rot.copy(), trans.copy()
        th = np.array(theta, dtype=float)
        h = 1e-6
        it = 0
        converged = False
        for it in range(1, max_iter + 1):
            tip = self.tip_points(*th)
            du = (self.tip_points(th[0] + h, th[1]) - tip) / h
            df = (self.tip_points(th[0], th[1] + h) - tip) / h
            pc = np.vstack([self.base_pts, tip]) @ rot.T + trans
            r = (self._project(pc) - obs).ravel()
            dpose = pose_perturbation_jacobian(pc)  # (the step turns trans too, trans = dr @ trans + v: all of P)
            dth = np.zeros((8, 3, 2))
            dth[4:, :, 0] = du @ rot.T
            dth[4:, :, 1] = df @ rot.T
            jac = np.einsum("nij,njk->nik", projection_jacobian(pc, k),
                            np.concatenate([dpose, dth], axis=2)).reshape(16, 8)
            a = jac.T @ jac
            a[np.diag_indices(8)] *= 1.0 + 1e-9
            step = -np.linalg.solve(a, jac.T @ r)
            if not np.all(np.isfinite(step)):
                break
            dr = cv2.Rodrigues(step[:3])[0]
            rot = dr @ rot
            trans = dr @ trans + step[3:6]
            th = th + step[6:]
            if float(step @ step) < tol:
                converged = True
                break
        pc = np.vstack([self.base_pts, self.tip_points(*th)]) @ rot.T + trans
        res = self._project(pc) - obs
        rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1)))) if np.all(pc[:, 2] > 0) else math.inf
        return Fit(float(th[0]), float(th[1]), rms, it, converged, rot, trans)
