"""Dense sweeps over the range: narrow bands of bad poses that a 10 deg grid misses.

The disc-5 marker faces the camera square-on near 9 deg ulnar (zero flexion): there its tilt
is barely observable, both IPPE solutions were 1-2 deg off (8.25 deg read +1.87 deg) and
the relative rotation alone cannot be right; the tracker then lets the marker's position
decide (kinematic fit). 22.25 deg ulnar gave NaN from OpenCV's IPPE (a marker edge exactly
perpendicular to the line of sight) and was lost.
"""
import math

import cv2
import numpy as np
import pytest

from wristctl.model.kinematics import rotation_from_angles
from wristctl.sim.camera import CameraRenderer
from wristctl.vision.bench import sweep_poses
from wristctl.vision.layout import MarkerLayout, default_layout, marker_object_points
from wristctl.vision.pose import (all_solutions, angle_std_per_px, bend_candidates, bend_torsion, ippe_square,
                                  relative_tip_rotation)
from wristctl.vision.tracker import Tracker

R = CameraRenderer()
T = Tracker(R.calibration, R.layout)


def steps(dense_lo, dense_hi, limit=50.0, dense=0.25, coarse=1.0):
    """Degrees over +-limit: `dense` steps in [dense_lo, dense_hi], `coarse` elsewhere."""
    d = set(np.round(np.arange(dense_lo, dense_hi + 1e-9, dense), 4))
    c = set(np.round(np.arange(-limit, limit + 1e-9, coarse), 4))
    return sorted(d | c)


def sweep_errors(poses_deg):
    worst, lost = (0.0, None), []
    for ud, fd in poses_deg:
        u, f = math.radians(ud), math.radians(fd)
        m = T.process(R.render(u, f), 0.0)
        if not m.ok:
            lost.append((ud, fd, m.reason))
            continue
        e = math.degrees(max(abs(m.theta_u - u), abs(m.theta_f - f)))
        worst = max(worst, (e, (ud, fd)))
    return worst, lost


@pytest.mark.parametrize("name, poses", [
    # the square-on band (5-12 deg ulnar) and the former NaN pose (22.25) at 0.25 deg
    ("ulnar", [(d, 0.0) for d in steps(-3.0, 25.0)]),
    ("flexion", [(0.0, d) for d in steps(-12.0, 12.0)]),
    ("diagonal", [(d, d) for d in steps(-3.0, 12.0)]),
    ("anti-diagonal", [(d, -d) for d in steps(-3.0, 12.0)]),
])
def test_dense_sweep_max_error(name, poses):
    (worst, at), lost = sweep_errors(poses)
    assert not lost, lost[:3]
    assert worst <= 0.5, f"{name}: {worst:.3f} deg at {at}"


def test_square_on_patch_around_9_deg_ulnar():
    (worst, at), lost = sweep_errors([(u, f) for u in np.arange(6.0, 12.01, 0.5) for f in np.arange(-2.0, 2.01, 1.0)])
    assert not lost, lost[:3]
    assert worst <= 0.5, f"{worst:.3f} deg at {at}"


def test_the_reported_pose_and_how_it_is_resolved():
    u = math.radians(8.25)
    m = T.process(R.render(u, 0.0), 0.0)
    assert m.ok
    assert abs(math.degrees(m.theta_u - u)) <= 0.2 and abs(math.degrees(m.theta_f)) <= 0.2
    # the rotation alone is still off there; the kinematic fit (position) decided
    assert math.isfinite(m.fit_rms_px) and m.fit_rms_px < 0.1
    # well away from square-on the model-free relative rotation is used as before
    m = T.process(R.render(math.radians(30), math.radians(-20)), 0.0)
    assert m.ok and math.isnan(m.fit_rms_px) and m.theta_u == m.theta_u_rotation


def test_square_on_frame_the_model_cannot_explain_is_lost_with_a_reason():
    # the tracker believes the flag sits 4 mm further along the tip axis than it does
    lay = default_layout()
    wrong = MarkerLayout(**{**lay.__dict__, "tip_marker_offset_m": (0.010, 0.0, 0.014)})
    t = Tracker(R.calibration, wrong)
    m = t.process(R.render(math.radians(8.25), 0.0), 0.0)
    assert not m.ok and math.isnan(m.theta_u)
    assert "square-on" in m.reason and "wrist model" in m.reason
    # an oblique view is still measured from the rotation alone (the offset does not matter)
    m = t.process(R.render(math.radians(30), math.radians(-20)), 0.0)
    assert m.ok and abs(math.degrees(m.theta_u) - 30) < 0.3


def test_predicted_uncertainty_flags_the_square_on_band():
    lay, k = R.layout, R.calibration.camera_matrix

    def std_per_px(ud, fd):
        c = R.marker_corners(math.radians(ud), math.radians(fd))
        cand = bend_candidates(lay, all_solutions(c[lay.base_id], lay.base_size_m, k),
                               all_solutions(c[lay.tip_id], lay.tip_size_m, k))[0]
        return math.degrees(angle_std_per_px(lay, k, cand))

    assert std_per_px(8.5, 0.0) > 12.0  # deg per px of corner noise
    for ud, fd in [(30, 0), (-30, 20), (0, 40), (-45, -45)]:
        assert std_per_px(ud, fd) < 5.0


def test_monte_carlo_agrees_with_predicted_uncertainty_on_an_oblique_view():
    lay, k = R.layout, R.calibration.camera_matrix
    u, f = math.radians(30), math.radians(10)
    c = R.marker_corners(u, f)
    sb, st = all_solutions(c[lay.base_id], lay.base_size_m, k), all_solutions(c[lay.tip_id], lay.tip_size_m, k)
    pred = angle_std_per_px(lay, k, bend_candidates(lay, sb, st)[0])
    rng = np.random.default_rng(2)
    sigma, out = 0.01, []
    for _ in range(300):
        b = all_solutions(c[lay.base_id] + rng.normal(0, sigma, (4, 2)), lay.base_size_m, k)[0]
        t = all_solutions(c[lay.tip_id] + rng.normal(0, sigma, (4, 2)), lay.tip_size_m, k)[0]
        rel = relative_tip_rotation(lay, b[0], t[0])
        out.append(rel[:2, 2])
    mc = math.sqrt(np.linalg.eigvalsh(np.cov(np.array(out).T)).max())  # ~ angle std for 30 deg bends
    assert mc == pytest.approx(pred * sigma * math.cos(math.hypot(u, f)), rel=0.35)


def test_torsion_of_bends_and_twists():
    for u, f in [(0.0, 0.0), (0.4, -0.2), (-0.8, 0.7)]:
        r = rotation_from_angles(u, f)
        assert bend_torsion(r) < 1e-7
        twist = cv2.Rodrigues(np.array([0.0, 0.0, math.radians(7.0)]))[0]
        assert math.degrees(bend_torsion(r @ twist)) == pytest.approx(7.0, abs=1e-6)


def test_candidates_carry_torsion_and_a_twisted_pair_is_implausible():
    lay = R.layout
    r_bm, _ = lay.base_marker_pose()
    r_tm, _ = lay.tip_marker_pose()
    cam = cv2.Rodrigues(np.array([0.3, -0.2, 0.9]) * 2.0)[0]
    twist = cv2.Rodrigues(np.array([0.0, 0.0, math.radians(20.0)]))[0]
    t = np.array([0, 0, 0.2])
    for extra, ok in [(np.eye(3), True), (twist, False)]:
        rb, rt = cam @ r_bm, cam @ rotation_from_angles(0.3, 0.1) @ extra @ r_tm
        (c,) = bend_candidates(lay, [(rb, t, 0.01)], [(rt, t, 0.01)])
        assert c.plausible(math.radians(5), math.radians(65)) is ok


def test_own_ippe_matches_opencv_and_survives_its_nan_cases():
    lay, k = R.layout, R.calibration.camera_matrix
    obj = marker_object_points(lay.tip_size_m)
    rng = np.random.default_rng(0)
    for _ in range(40):
        u, f = rng.uniform(-0.87, 0.87, 2)
        c = R.marker_corners(u, f)[lay.tip_id] + rng.normal(0, 0.02, (4, 2))
        n, rv, tv, errs = cv2.solvePnPGeneric(obj, c.reshape(4, 1, 2), k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if not np.all(np.isfinite(np.asarray(rv))):
            continue
        mine = sorted(ippe_square(c, lay.tip_size_m, k), key=lambda s: s[2])
        for r, tt, e, s in zip(rv, tv, np.asarray(errs).ravel(), mine):
            np.testing.assert_allclose(s[0], cv2.Rodrigues(r)[0], atol=1e-7)
            np.testing.assert_allclose(s[1], np.ravel(tt), atol=1e-9)
            assert s[2] == pytest.approx(float(e), abs=1e-5)
    # an exactly symmetric pure-ulnar view where both OpenCV IPPE variants give NaN
    c = R.marker_corners(math.radians(20), 0.0)[lay.tip_id] + np.array([[0, -0.01], [0, -0.01], [0, 0.01], [0, 0.01]])
    sols = all_solutions(c, lay.tip_size_m, k)
    assert len(sols) == 2 and all(np.all(np.isfinite(s[0])) for s in sols) and sols[0][2] < 0.01


def test_bench_sweep_poses_cover_the_axes_densely():
    p = sweep_poses(0.25)
    ulnar = [u for u, f in p if f == 0.0 and u != 0.0]
    assert len(p) == 2 * 401 + 2 * 101
    assert min(np.diff(sorted(np.degrees(ulnar)))) == pytest.approx(0.25)
    assert any(abs(math.degrees(u) - 8.25) < 1e-9 for u in ulnar)
    assert sweep_poses(0) == []
