"""A missing, occluded, cut-off or duplicated marker gives no angle, and says why."""
import math

import cv2
import numpy as np
import pytest

from wristctl.sim.camera import CameraRenderer
from wristctl.vision.tracker import Tracker

POSE = (math.radians(15.0), math.radians(-10.0))


@pytest.fixture(scope="module")
def rig():
    r = CameraRenderer()
    return r, Tracker(r.calibration, r.layout)


def assert_lost(m, *words):
    assert not m.ok
    assert math.isnan(m.theta_u) and math.isnan(m.theta_f)
    for w in words:
        assert w in m.reason


def test_clean_frame_is_tracked(rig):
    r, t = rig
    m = t.process(r.render(*POSE), 1.25)
    assert m.ok and m.capture_time == 1.25 and m.reason == ""
    assert m.base_reprojection_px < 0.1 and m.tip_reprojection_px < 0.1
    assert 50 < m.base_size_px < 80 and 50 < m.tip_size_px < 80


@pytest.mark.parametrize("which, name", [("base", "base"), ("tip", "disc-5")])
def test_missing_marker(rig, which, name):
    r, t = rig
    mid = r.layout.base_id if which == "base" else r.layout.tip_id
    assert_lost(t.process(r.render(*POSE, hide=(mid,)), 0.0), name, "not detected")


def test_blank_image(rig):
    _, t = rig
    assert_lost(t.process(np.full((480, 640), 128, np.uint8), 0.0), "no marker detected")


def _box(c):
    return c.min(axis=0), c.max(axis=0)


@pytest.mark.parametrize("fraction", [0.15, 0.35, 0.6])
@pytest.mark.parametrize("side", ["left", "top", "corner"])
def test_partly_occluded_tip_marker_gives_no_angle(rig, fraction, side):
    r, t = rig
    img = r.render(*POSE)
    c = r.marker_corners(*POSE)[r.layout.tip_id]
    (x0, y0), (x1, y1) = _box(c)
    if side == "left":
        xe, ye = x0 + fraction * (x1 - x0), y1 + 5
        cv2.rectangle(img, (int(x0) - 5, int(y0) - 5), (int(xe), int(ye)), 90, -1)
    elif side == "top":
        cv2.rectangle(img, (int(x0) - 5, int(y0) - 5), (int(x1) + 5, int(y0 + fraction * (y1 - y0))), 200, -1)
    else:  # a finger over one corner
        cx, cy = c[2]
        cv2.circle(img, (int(cx), int(cy)), int(fraction * (x1 - x0)), 60, -1)
    m = t.process(img, 0.0)
    assert_lost(m)


def test_cut_off_at_the_image_edge(rig):
    r, t = rig
    img = r.render(*POSE)
    c = r.marker_corners(*POSE)[r.layout.tip_id]
    # shift the picture so that the right edge of the image runs through the disc-5 marker
    cut = int(round(c[:, 0].max() - 0.3 * (c[:, 0].max() - c[:, 0].min())))
    shift = 639 - cut
    moved = cv2.warpAffine(img, np.float32([[1, 0, shift], [0, 1, 0]]), (640, 480), borderValue=140)
    assert_lost(t.process(moved, 0.0), "disc-5")
    # corners 1 px inside the border, quiet zone cut: refused, not measured
    shift = 638.0 - c[:, 0].max()
    touching = cv2.warpAffine(img, np.float32([[1, 0, shift], [0, 1, 0]]), (640, 480), borderValue=140)
    assert_lost(t.process(touching, 0.0))


def test_duplicate_marker_is_refused(rig):
    r, t = rig
    img = r.render(*POSE)
    c = r.marker_corners(*POSE)[r.layout.tip_id]
    (x0, y0), (x1, y1) = _box(c)
    pad = 12
    patch = img[int(y0) - pad:int(y1) + pad, int(x0) - pad:int(x1) + pad].copy()
    img[300:300 + patch.shape[0], 500:500 + patch.shape[1]] = patch
    assert_lost(t.process(img, 0.0), "seen 2 times")


def test_marker_bits_scribbled_over_are_refused_or_exact(rig):
    """Damage inside the marker that still decodes must not shift the angle: either lost or accurate."""
    r, t = rig
    img = r.render(*POSE)
    c = r.marker_corners(*POSE)[r.layout.tip_id]
    mid = c.mean(axis=0)
    cv2.line(img, (int(mid[0]) - 8, int(mid[1])), (int(mid[0]) + 8, int(mid[1]) + 3), 30, 2)
    m = t.process(img, 0.0)
    if m.ok:
        assert abs(m.theta_u - POSE[0]) < math.radians(0.5) and abs(m.theta_f - POSE[1]) < math.radians(0.5)


def test_a_bend_beyond_the_range_is_named_as_such(rig):
    from wristctl.vision.tracker import TrackerSettings

    r, _ = rig
    narrow = Tracker(r.calibration, r.layout, settings=TrackerSettings(max_bend_deg=20.0))
    assert_lost(narrow.process(r.render(math.radians(30.0), 0.0), 0.0), "a bend beyond 20 deg", "angles 30.0")
