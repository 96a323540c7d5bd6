"""The tracker: one image in, one `Measurement` out (both bend angles, or why not).

Per frame: ArUco detection (ArucoDetector, CORNER_REFINE_SUBPIX) -> both markers present
once, not touching the image edge -> corners refined from the straight sides (edges.py)
and undistorted -> each marker's pose by IPPE_SQUARE (lower-error solution, finite only)
-> relative rotation base -> tip decomposed into (theta_u, theta_f) -> joint kinematic
refinement over both markers (refine.py). Any failed step gives a lost measurement with a
reason; a missing, cut-off or occluded marker never produces an angle.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from .calibration import Calibration, default_calibration
from .edges import refine_corners
from .layout import MarkerLayout, default_layout
from .pose import all_solutions, angles_from_markers
from .refine import KinematicFit


@dataclass(frozen=True)
class Measurement:
    """One frame's result. Angles in rad; `ok` False means no angle (see `reason`)."""

    capture_time: float
    ok: bool
    theta_u: float = math.nan  # ulnar(+)/radial(-)
    theta_f: float = math.nan  # flexion(+)/extension(-)
    reason: str = ""
    theta_u_rotation: float = math.nan  # from the relative rotation of the two IPPE poses alone
    theta_f_rotation: float = math.nan
    base_reprojection_px: float = math.nan
    tip_reprojection_px: float = math.nan
    fit_rms_px: float = math.nan  # residual of the joint kinematic fit over all 8 corners
    base_size_px: float = math.nan  # longest side of each marker in the image
    tip_size_px: float = math.nan

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class TrackerSettings:
    edge_margin_px: float = 3.0  # a corner closer than this to the image edge = cut off
    max_marker_reprojection_px: float = 0.5
    max_fit_rms_px: float = 0.6
    refine_edges: bool = True
    # True: refine the angles jointly over both markers through the kinematics (refine.py);
    # False (default): the relative rotation of the two IPPE poses, model-free, as the issue asks.
    kinematic_refinement: bool = False


def make_detector(layout: MarkerLayout) -> cv2.aruco.ArucoDetector:
    """ArucoDetector tuned for ~40-90 px markers at 640x480 (fewer threshold scales = faster)."""
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    p.cornerRefinementWinSize = 4
    p.adaptiveThreshWinSizeMin = 11
    p.adaptiveThreshWinSizeMax = 21
    p.adaptiveThreshWinSizeStep = 10
    p.minMarkerPerimeterRate = 0.08
    p.maxMarkerPerimeterRate = 1.0
    return cv2.aruco.ArucoDetector(layout.aruco_dictionary, p)


class Tracker:
    def __init__(self, calibration: Calibration | None = None, layout: MarkerLayout | None = None,
                 settings: TrackerSettings = TrackerSettings()) -> None:
        self.calibration = calibration or default_calibration()
        self.layout = layout or default_layout()
        self.settings = settings
        self.detector = make_detector(self.layout)
        self.k = np.asarray(self.calibration.camera_matrix, dtype=float)
        self.dist = np.asarray(self.calibration.dist_coeffs, dtype=float)
        self._distorted = bool(np.any(self.dist != 0))
        self.fitter = KinematicFit(self.layout, self.k)

    def _undistort(self, pts: np.ndarray) -> np.ndarray:
        if not self._distorted:
            return pts
        return cv2.undistortPoints(np.asarray(pts, np.float64).reshape(-1, 1, 2), self.k, self.dist, P=self.k).reshape(-1, 2)

    def process(self, image: np.ndarray, capture_time: float) -> Measurement:
        lay, st = self.layout, self.settings
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)

        def lost(reason: str, **kw) -> Measurement:
            return Measurement(capture_time, False, reason=reason, **kw)

        corners, ids, _ = self.detector.detectMarkers(gray)
        found: dict[int, list[np.ndarray]] = {}
        if ids is not None:
            for c, i in zip(corners, ids.ravel()):
                found.setdefault(int(i), []).append(c.reshape(4, 2).astype(np.float64))
        names = {lay.base_id: "base", lay.tip_id: "disc-5"}
        h, w = gray.shape[:2]
        sel: dict[int, np.ndarray] = {}
        sizes: dict[int, float] = {}
        for mid, name in names.items():
            cs = found.get(mid, [])
            if not cs:
                return lost(f"{name} marker (id {mid}) not detected")
            if len(cs) > 1:
                return lost(f"{name} marker (id {mid}) seen {len(cs)} times")
            c = cs[0]
            m = st.edge_margin_px
            if c[:, 0].min() < m or c[:, 1].min() < m or c[:, 0].max() > w - 1 - m or c[:, 1].max() > h - 1 - m:
                return lost(f"{name} marker (id {mid}) cut off at the image edge")
            sizes[mid] = float(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1).max())
            if st.refine_edges:
                r = refine_corners(gray, c, cells=lay.cells, undistort=self._undistort if self._distorted else None)
                if r is None:
                    return lost(f"{name} marker (id {mid}) outline not clean (occluded or smeared)",
                                base_size_px=sizes.get(lay.base_id, math.nan), tip_size_px=sizes.get(lay.tip_id, math.nan))
                sel[mid] = r
            else:
                sel[mid] = self._undistort(c)
        q = dict(base_size_px=sizes[lay.base_id], tip_size_px=sizes[lay.tip_id])
        sols = {}
        for mid, name in names.items():
            s = all_solutions(sel[mid], lay.size_of(mid), self.k)
            if not s:
                return lost(f"{name} marker (id {mid}) pose not finite", **q)
            if s[0][2] > st.max_marker_reprojection_px:
                return lost(f"{name} marker (id {mid}) reprojection error {s[0][2]:.2f} px above "
                            f"{st.max_marker_reprojection_px:.2f} px (occluded or bent?)", **q)
            sols[mid] = s
        q.update(base_reprojection_px=sols[lay.base_id][0][2], tip_reprojection_px=sols[lay.tip_id][0][2])
        rb, tb, _ = sols[lay.base_id][0]
        tu, tf = angles_from_markers(lay, rb, sols[lay.tip_id][0][0])
        q.update(theta_u_rotation=tu, theta_f_rotation=tf)
        if not (math.isfinite(tu) and math.isfinite(tf)):
            return lost("relative rotation not finite", **q)
        if not st.kinematic_refinement:
            return Measurement(capture_time, True, tu, tf, **q)
        # camera pose of the base frame from the base marker: T_cb = T_c,bm * T_bm,base
        r_bm, t_bm = lay.base_marker_pose()
        r_cb = rb @ r_bm.T
        t_cb = tb - r_cb @ t_bm
        obs = np.vstack([sel[lay.base_id], sel[lay.tip_id]])
        best = None
        for r_tip, _, err in sols[lay.tip_id]:
            if best is not None and err > 10 * sols[lay.tip_id][0][2] + 0.5:
                continue  # a clearly wrong flip: not worth a start
            th0 = angles_from_markers(lay, rb, r_tip)
            f = self.fitter.fit(obs, r_cb, t_cb, th0)
            if best is None or f.rms_px < best.rms_px:
                best = f
        q.update(fit_rms_px=best.rms_px)
        if not (math.isfinite(best.theta_u) and math.isfinite(best.theta_f)) or not math.isfinite(best.rms_px):
            return lost("kinematic fit diverged", **q)
        if best.rms_px > st.max_fit_rms_px:
            return lost(f"markers disagree with the wrist model: fit residual {best.rms_px:.2f} px above "
                        f"{st.max_fit_rms_px:.2f} px", **q)
        return Measurement(capture_time, True, best.theta_u, best.theta_f, **q)
