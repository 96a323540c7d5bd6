"""Angle decomposition, sign convention and the choice between the two IPPE solutions."""
import math

import cv2
import numpy as np
import pytest

from wristctl.model.kinematics import rotation_from_angles, tip_position
from wristctl.sim.camera import CameraRenderer
from wristctl.vision.layout import default_layout, marker_object_points
from wristctl.vision.pose import all_solutions, angles_from_markers, relative_tip_rotation

LAY = default_layout()


def rot_axis(axis, angle):
    return cv2.Rodrigues(np.asarray(axis, float) * angle)[0]


def markers_for(r_base_tip, r_cam_base=None):
    """Camera-frame rotations of both markers for a given base->tip rotation."""
    r_cb = rot_axis([0.3, -0.2, 0.9], 2.0) if r_cam_base is None else r_cam_base
    r_bm, _ = LAY.base_marker_pose()
    r_tm, _ = LAY.tip_marker_pose()
    return r_cb @ r_bm, r_cb @ r_base_tip @ r_tm


@pytest.mark.parametrize("axis, angle, expect", [
    ([0, 1, 0], math.radians(30), (math.radians(30), 0.0)),    # about +y: tip towards +x = ulnar
    ([0, 1, 0], math.radians(-20), (math.radians(-20), 0.0)),  # radial
    ([-1, 0, 0], math.radians(25), (0.0, math.radians(25))),   # about -x: tip towards +y = flexion
    ([1, 0, 0], math.radians(40), (0.0, math.radians(-40))),   # extension
    ([0, 0, 1], 0.0, (0.0, 0.0)),
])
def test_decomposition_of_known_rotations(axis, angle, expect):
    rb, rt = markers_for(rot_axis(axis, angle))
    tu, tf = angles_from_markers(LAY, rb, rt)
    assert tu == pytest.approx(expect[0], abs=1e-9)
    assert tf == pytest.approx(expect[1], abs=1e-9)


def test_signs_agree_with_the_kinematics():
    # positive ulnar tips the end to +x, positive flexion to +y (kinematics docstring)
    assert tip_position(0.5, 0.0, 0.06)[0] > 0
    assert tip_position(0.0, 0.5, 0.06)[1] > 0
    rb, rt = markers_for(rotation_from_angles(0.5, 0.0))
    assert angles_from_markers(LAY, rb, rt)[0] == pytest.approx(0.5, abs=1e-9)


def test_decomposition_round_trip_many_bends_and_camera_poses():
    rng = np.random.default_rng(1)
    for _ in range(50):
        u, f = rng.uniform(-0.9, 0.9, 2)
        cam = rot_axis(rng.normal(size=3) / 2, 1.0)
        rb, rt = markers_for(rotation_from_angles(u, f), cam)
        np.testing.assert_allclose(relative_tip_rotation(LAY, rb, rt), rotation_from_angles(u, f), atol=1e-12)
        assert angles_from_markers(LAY, rb, rt) == pytest.approx((u, f), abs=1e-9)


def test_ippe_picks_the_true_pose_of_an_oblique_marker():
    k = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])
    obj = marker_object_points(0.016)
    r_true = rot_axis([1, 0.4, 0], math.radians(40))
    t_true = np.array([0.01, -0.02, 0.2])
    img = cv2.projectPoints(obj, cv2.Rodrigues(r_true)[0], t_true, k, None)[0].reshape(4, 2)
    sols = all_solutions(img, 0.016, k)
    assert len(sols) == 2
    assert sols[0][2] < 1e-6 < sols[1][2]
    np.testing.assert_allclose(sols[0][0], r_true, atol=1e-6)
    # the rejected flip is a genuinely different tilt
    assert np.degrees(np.arccos(np.clip((np.trace(sols[1][0].T @ r_true) - 1) / 2, -1, 1))) > 5


def test_symmetric_trapezoid_gets_a_finite_pose():
    # IPPE_SQUARE returns NaN when the image is mirror-symmetric about the principal column
    r = CameraRenderer()
    c = r.marker_corners(math.radians(20), 0.0)[LAY.tip_id]
    c = c + np.array([[0.0, -0.01], [0.0, -0.01], [0.0, 0.01], [0.0, 0.01]])
    sols = all_solutions(c, LAY.tip_size_m, r.calibration.camera_matrix)
    assert sols and np.all(np.isfinite(sols[0][0])) and sols[0][2] < 0.05
