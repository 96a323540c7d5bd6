"""The tracker: one image in, one `Measurement` out (both bend angles, or why not).

Per frame: ArUco detection (ArucoDetector, CORNER_REFINE_SUBPIX) -> both markers present
once, not touching the image edge -> corners refined from the straight sides (edges.py)
and undistorted -> both IPPE solutions of each marker's pose (finite only) -> the pairs of
solutions not clearly worse by reprojection error, each read as a relative rotation
base -> tip and kept only if it is physically a bend (no torsion, within the range) ->
the best of them decomposed into (theta_u, theta_f).

Where that is not decisive, the disc-5 marker's position decides: when two physical bends
remain, or when the predicted angle uncertainty of the rotation alone is too large (the
disc-5 marker faces the camera square-on, near 9 deg ulnar in the default layout, where its
tilt is barely observable and both IPPE solutions are 1-2 deg off), the joint kinematic fit
over both markers (refine.py) gives the angles, started from each remaining solution. With
`kinematic_refinement` it always does. Any failed step gives a lost measurement with a
reason; a missing, cut-off or occluded marker never produces an angle, and neither does a
square-on view the wrist model cannot explain.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .calibration import Calibration, default_calibration
from .edges import refine_corners
from .layout import MarkerLayout, default_layout
from .pose import all_solutions, angle_std_per_px, angles_from_markers, bend_candidates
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


@dataclass(frozen=True)
class TrackerSettings:
    edge_margin_px: float = 3.0  # a corner closer than this to the image edge = cut off
    max_marker_reprojection_px: float = 0.5
    max_fit_rms_px: float = 0.6
    refine_edges: bool = True
    # True: refine the angles jointly over both markers through the kinematics (refine.py);
    # False (default): the relative rotation of the two IPPE poses, model-free, as the issue asks,
    # except where it is not decisive (below).
    kinematic_refinement: bool = False
    # A pair of IPPE solutions is a physical bend only with torsion below this and both angles
    # within the range (the wrist's +-50 deg plus a margin).
    max_torsion_deg: float = 5.0
    max_bend_deg: float = 65.0
    # The relative rotation alone is trusted when its predicted angle standard deviation, for
    # corners good to corner_sigma_px, is at most max_angle_std_deg, and no other physical bend
    # differs from it by more than ambiguity_deg; otherwise the kinematic fit decides.
    corner_sigma_px: float = 0.02
    max_angle_std_deg: float = 0.15
    ambiguity_deg: float = 0.5
    # When the fit decides for an undecided rotation, it must lie within this many predicted
    # standard deviations (at least fit_consistency_min_deg) of the physical bends (of a point
    # on the segment between two of them: near square-on the two IPPE flips straddle it): the
    # position may choose along the ill-determined direction, not overrule the rotation (a
    # flag mounted 4 mm off would otherwise move the answer by several degrees unnoticed; below
    # ~1.5 mm such an error passes, at ~1.4 deg per mm: the square-on band is only as good as
    # the mount in the layout).
    fit_consistency_sigmas: float = 8.0
    fit_consistency_min_deg: float = 0.3


def _distance_to_bends(bends, theta_u: float, theta_f: float) -> float:
    """Distance (rad) in the (theta_u, theta_f) plane from a bend to the nearest point on a
    segment between two candidate bends (or to a candidate itself)."""
    p = np.array([theta_u, theta_f])
    pts = [np.array([c.theta_u, c.theta_f]) for c in bends]
    best = math.inf
    for i, a in enumerate(pts):
        for b in pts[i:]:
            d = b - a
            dd = float(d @ d)
            w = 0.0 if dd == 0 else min(1.0, max(0.0, float((p - a) @ d) / dd))
            best = min(best, float(np.linalg.norm(p - a - w * d)))
    return best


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
        if not any(found.get(mid) for mid in names):
            return lost(f"no marker detected (base id {lay.base_id}, disc-5 id {lay.tip_id})")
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
        cands = bend_candidates(lay, sols[lay.base_id], sols[lay.tip_id])
        max_tors, max_bend = math.radians(st.max_torsion_deg), math.radians(st.max_bend_deg)
        bends = [c for c in cands if c.plausible(max_tors, max_bend)]
        if not bends:
            c = min(cands, key=lambda c: c.torsion) if cands else None
            detail = (f": torsion {math.degrees(c.torsion):.1f} deg, angles {math.degrees(c.theta_u):.1f}, "
                      f"{math.degrees(c.theta_f):.1f} deg" if c else "")
            if c is not None and c.torsion <= max_tors:  # (a bend, but past the range the wrist can reach)
                return lost(f"the markers' relative rotation is a bend beyond {st.max_bend_deg:g} deg" + detail, **q)
            return lost("the markers' relative rotation is not a bend of the wrist" + detail, **q)
        best = bends[0]
        tu, tf = best.theta_u, best.theta_f
        q.update(theta_u_rotation=tu, theta_f_rotation=tf, base_reprojection_px=best.base[2],
                 tip_reprojection_px=best.tip[2])
        std = math.degrees(angle_std_per_px(lay, self.k, best)) * st.corner_sigma_px
        spread = max(math.degrees(math.hypot(c.theta_u - tu, c.theta_f - tf)) for c in bends)
        decisive = std <= st.max_angle_std_deg and spread <= st.ambiguity_deg
        if not st.kinematic_refinement and decisive:
            return Measurement(capture_time, True, tu, tf, **q)
        why = "" if decisive else (
            f"disc-5 marker square-on (rotation alone good to {std:.2f} deg only)" if std > st.max_angle_std_deg
            else f"two physical bends {spread:.1f} deg apart explain the markers")
        # camera pose of the base frame from the base marker: T_cb = T_c,bm * T_bm,base
        rb, tb, _ = best.base
        r_bm, t_bm = lay.base_marker_pose()
        r_cb = rb @ r_bm.T
        t_cb = tb - r_cb @ t_bm
        obs = np.vstack([sel[lay.base_id], sel[lay.tip_id]])
        tip_best = sols[lay.tip_id][0][2]
        starts = [(best.theta_u, best.theta_f)]
        for c in bends[1:]:
            if c.base[0] is rb and all(math.hypot(c.theta_u - a, c.theta_f - b) > 1e-6 for a, b in starts):
                starts.append((c.theta_u, c.theta_f))
        for r_tip, _, err in sols[lay.tip_id]:
            if err > 10 * tip_best + 0.5:
                continue  # a clearly wrong flip: not worth a start
            th0 = angles_from_markers(lay, rb, r_tip)
            if all(math.hypot(th0[0] - a, th0[1] - b) > 1e-6 for a, b in starts):
                starts.append(th0)
        fit = None
        for th0 in starts:
            f = self.fitter.fit(obs, r_cb, t_cb, th0)
            if fit is None or f.rms_px < fit.rms_px:
                fit = f
        q.update(fit_rms_px=fit.rms_px)
        prefix = f"{why}, and the " if why else "the "
        if not (math.isfinite(fit.theta_u) and math.isfinite(fit.theta_f)) or not math.isfinite(fit.rms_px):
            return lost(prefix + "kinematic fit diverged", **q)
        if fit.rms_px > st.max_fit_rms_px:
            return lost(f"{prefix}markers disagree with the wrist model: fit residual {fit.rms_px:.2f} px above "
                        f"{st.max_fit_rms_px:.2f} px", **q)
        if not st.kinematic_refinement:
            gap = math.degrees(_distance_to_bends(bends, fit.theta_u, fit.theta_f))
            tol = max(st.fit_consistency_sigmas * std, st.fit_consistency_min_deg)
            if gap > tol:
                return lost(f"{prefix}markers disagree with the wrist model: its fit ({math.degrees(fit.theta_u):.2f}, "
                            f"{math.degrees(fit.theta_f):.2f} deg) is {gap:.2f} deg from the markers' rotation, "
                            f"more than {tol:.2f} deg", **q)
        return Measurement(capture_time, True, fit.theta_u, fit.theta_f, **q)
