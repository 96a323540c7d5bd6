"""Accuracy of the whole pipeline on rendered images over +-50 deg in both axes."""
import math

import numpy as np
import pytest

from wristctl.sim.camera import CameraRenderer, Effects
from wristctl.vision.bench import bench_poses
from wristctl.vision.tracker import Tracker, TrackerSettings


def errors_deg(poses, effects=Effects(), settings=TrackerSettings(), seed=0):
    r = CameraRenderer(seed=seed)
    t = Tracker(r.calibration, r.layout, settings)
    err, lost = [], 0
    for u, f in poses:
        m = t.process(r.render(u, f, effects), 0.0)
        if not m.ok:
            lost += 1
            continue
        err += [abs(m.theta_u - u), abs(m.theta_f - f)]
    return np.degrees(err), lost


def poses(grid=7, n_random=30, seed=3):
    return bench_poses(grid * grid, seed, grid=grid) + bench_poses(121 + n_random, seed)[121:]


def test_grid_and_random_poses_meet_the_acceptance_tolerances():
    e, lost = errors_deg(poses())
    assert lost == 0
    assert np.median(e) <= 0.2
    assert np.percentile(e, 99) <= 0.5


def test_noise_and_blur_still_within_tolerance():
    e, lost = errors_deg(poses(5, 20, seed=4), Effects(noise_sigma=2.0, blur_sigma_px=0.7), seed=4)
    assert lost == 0
    assert np.median(e) <= 0.2
    assert np.percentile(e, 99) <= 0.5


def test_kinematic_refinement_is_at_least_as_accurate():
    e, lost = errors_deg(poses(5, 10, seed=5), settings=TrackerSettings(kinematic_refinement=True))
    assert lost == 0
    assert np.median(e) <= 0.1
    assert np.percentile(e, 99) <= 0.3


@pytest.mark.parametrize("effects", [
    Effects(gain=0.45, offset=10.0),
    Effects(gradient=0.35),
    Effects(motion_rad=(math.radians(1.0), math.radians(-1.0))),
])
def test_lighting_and_motion_blur(effects):
    ps = [(0.3, -0.2), (-0.6, 0.5), (0.8, 0.8), (0.0, -0.85)]
    e, lost = errors_deg(ps, effects)
    assert lost == 0
    assert np.max(e) <= 0.5


def test_markers_are_about_60_px_and_inside_the_image_over_the_range():
    r = CameraRenderer()
    w, h = r.calibration.image_size
    for u, f in bench_poses(121, 0):
        for c in r.marker_corners(u, f).values():
            side = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1).max()
            assert 45 <= side <= 80
            assert c.min() > 10 and c[:, 0].max() < w - 10 and c[:, 1].max() < h - 10


def test_rendering_is_deterministic_with_a_seed():
    eff = Effects(noise_sigma=3.0)
    a = CameraRenderer(seed=7).render(0.2, 0.1, eff)
    b = CameraRenderer(seed=7).render(0.2, 0.1, eff)
    c = CameraRenderer(seed=8).render(0.2, 0.1, eff)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert a.shape == (480, 640) and a.dtype == np.uint8
