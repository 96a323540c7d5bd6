"""Calibration round trip on rendered ChArUco views; bad calibrations are refused."""
import json
import math
import re

import cv2
import numpy as np
import pytest

from wristctl.sim.camera import CameraRenderer, board_plane, charuco_views
from wristctl.vision.calibration import Calibration, CalibrationError, calibrate, default_calibration, detect_board
from wristctl.vision.layout import CharucoSpec

SPEC = CharucoSpec()
TRUE = Calibration(np.array([[650.0, 0, 322.0], [0, 655.0, 236.0], [0, 0, 1]]), np.array([-0.12, 0.05, 0, 0, 0]), (640, 480))


def board_views(cal, n, seed):
    return charuco_views(cal, n, seed, SPEC)


@pytest.fixture(scope="module")
def views():
    return board_views(TRUE, 10, seed=1)


def test_rendered_board_corners_match_projection():
    rvec, tvec = np.array([0.2, -0.3, 0.05]), np.array([-0.08, -0.06, 0.26])
    img = CameraRenderer(calibration=TRUE, supersample=2).render_planes([board_plane(SPEC, rvec, tvec)])
    v = detect_board(img, SPEC)
    assert v is not None and len(v.object_points) == (SPEC.squares_x - 1) * (SPEC.squares_y - 1)
    proj = cv2.projectPoints(v.object_points.astype(float), rvec, tvec, TRUE.camera_matrix, TRUE.dist_coeffs)[0]
    assert np.abs(proj.reshape(-1, 2) - v.image_points).max() < 0.3


def test_calibration_round_trip(views, tmp_path):
    cal = calibrate(views, SPEC, min_views=8)
    assert cal.rms_px < 0.5 and cal.n_views == 10
    assert cal.fx == pytest.approx(650.0, rel=0.01)
    assert cal.fy == pytest.approx(655.0, rel=0.01)
    assert cal.cx == pytest.approx(322.0, abs=3.0)
    assert cal.cy == pytest.approx(236.0, abs=3.0)
    assert cal.dist_coeffs[0] == pytest.approx(-0.12, abs=0.04)
    # the distortion model agrees with the true one where the board was seen
    pts = np.array([[[100.0, 100.0]], [[540.0, 380.0]], [[320.0, 60.0]], [[560.0, 240.0]], [[320.0, 240.0]]])
    a = cv2.undistortPoints(pts, cal.camera_matrix, cal.dist_coeffs)
    b = cv2.undistortPoints(pts, TRUE.camera_matrix, TRUE.dist_coeffs)
    assert np.abs(a - b).max() < 3e-3  # rays within 3 mrad (about 2 px)
    p = cal.save(tmp_path / "camera.json")
    back = Calibration.load(p)
    np.testing.assert_allclose(back.camera_matrix, cal.camera_matrix)
    np.testing.assert_allclose(back.dist_coeffs, cal.dist_coeffs)
    assert back.image_size == (640, 480) and back.rms_px == pytest.approx(cal.rms_px) and back.n_views == 10
    assert json.loads(p.read_text())["rms_reprojection_error_px"] == pytest.approx(cal.rms_px)


def test_too_few_views_refused(views):
    with pytest.raises(CalibrationError, match="need at least 8 views"):
        calibrate(views[:5], SPEC)
    blank = [np.full((480, 640), 128, np.uint8)] * 12
    with pytest.raises(CalibrationError, match="only 0 of 12"):
        calibrate(blank, SPEC)


def test_error_above_threshold_refused(views):
    with pytest.raises(CalibrationError, match="above the limit"):
        calibrate(views, SPEC, max_rms_px=0.01)


def test_views_from_two_different_cameras_refused(views):
    other = Calibration(np.array([[900.0, 0, 300.0], [0, 900.0, 250.0], [0, 0, 1]]), np.zeros(5), (640, 480))
    mixed = views[:5] + board_views(other, 5, seed=2)
    with pytest.raises(CalibrationError, match="refusing"):
        calibrate(mixed, SPEC, max_rms_px=0.5)  # one camera's views give < 0.1 px here


def test_different_image_sizes_refused(views):
    with pytest.raises(CalibrationError, match="one camera mode"):
        calibrate([views[0], cv2.resize(views[1], (320, 240))] + views[2:], SPEC)


def test_bad_files_give_clear_errors(tmp_path):
    p = tmp_path / "c.json"
    p.write_text("{not json")
    with pytest.raises(CalibrationError, match="not valid JSON"):
        Calibration.load(p)
    p.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(CalibrationError, match="not a wristctl camera calibration"):
        Calibration.load(p)
    d = default_calibration().to_json()
    d["camera_matrix"] = [[0, 0, 0], [0, 0, 0], [0, 0, 1]]
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match="positive focal"):
        Calibration.load(p)
    with pytest.raises(CalibrationError, match="cannot read"):
        Calibration.load(tmp_path / "missing.json")


def _good_file_text() -> str:
    return json.dumps(default_calibration().to_json(), indent=2)


@pytest.mark.parametrize("content, message", [
    (lambda: _good_file_text()[:200].encode(), "not valid JSON"),  # (truncated: a copy or a write cut short)
    (lambda: b"\x00\xff\xfe\x89PNG", "not valid JSON"),  # (binary: an image given as the file)
    (lambda: b"[1, 2]", "not a wristctl camera calibration (format 'list'"),
    (lambda: _good_file_text().replace('"rms_reprojection_error_px": 0.0', '"rms_reprojection_error_px": "low"').encode(),
     "malformed calibration file"),
])
def test_a_corrupt_calibration_file_is_one_line_in_track_and_run(tmp_path, content, message):
    from click.testing import CliRunner

    from wristctl.cli import main

    p = tmp_path / "camera.json"
    p.write_bytes(content())
    with pytest.raises(CalibrationError, match=re.escape(message)):
        Calibration.load(p)
    for args in (["track", "-s", "sim", "-n", "1", "-c", str(p)],
                 ["run", "--port", "loop://", "--camera", "0", "--calibration", str(p), "--no-save"]):
        r = CliRunner().invoke(main, args)
        assert r.exit_code == 1 and message in r.output and "Traceback" not in r.output, (args, r.output)
        assert not isinstance(r.exception, (UnicodeDecodeError, AttributeError)) and r.output.startswith("Error: ")


def test_tracker_with_a_distorted_camera():
    """The tracker undistorts corners: accurate angles through a lens with barrel distortion."""
    from wristctl.vision.tracker import Tracker

    cal = Calibration(np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]]), np.array([-0.15, 0.05, 0, 0, 0]), (640, 480))
    r = CameraRenderer(calibration=cal)
    t = Tracker(cal, r.layout)
    for u, f in [(0.4, -0.3), (-0.7, 0.6), (0.0, 0.8)]:
        m = t.process(r.render(u, f), 0.0)
        assert m.ok, m.reason
        assert abs(m.theta_u - u) < math.radians(0.3) and abs(m.theta_f - f) < math.radians(0.3)


def test_views_of_one_pose_refused(views):
    # (ten copies of one view fit a family of intrinsics at a tiny RMS: the pose must vary)
    with pytest.raises(CalibrationError, match="orientation varies by only 0.0 deg"):
        calibrate([views[0]] * 10, SPEC)
