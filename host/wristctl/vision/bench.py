"""`wristctl bench vision`: speed and accuracy of the per-frame pipeline on rendered poses.

Poses: an 11 x 11 grid over +-50 deg in both axes plus random poses in the same square, then
a dense sweep along each axis (0.25 deg steps over +-50 deg) and both diagonals (1 deg steps):
narrow bands of bad poses (e.g. where the disc-5 marker faces the camera square-on, near 9 deg
ulnar, 2 deg wide) fall between the grid's 10 deg steps and are rarely hit at random, so the
sweep is what makes p99 and max cover them. Images are rendered first (not timed); then the tracker runs over them on one OpenCV
thread: detection, corner refinement, both IPPE poses and the angles, as in `wristctl
track`. fps = frames / total pipeline time; latency_ms = median per-frame time (p99 too).
Errors are |measured - true| per axis, in degrees, over all frames with a pose; frames
without one are counted as `lost`.
"""
from __future__ import annotations

import math
import time

import cv2
import numpy as np

from ..sim.camera import CameraRenderer, Effects
from .tracker import Tracker, TrackerSettings


def bench_poses(n_frames: int, seed: int, limit_deg: float = 50.0, grid: int = 11) -> list[tuple[float, float]]:
    """The grid (at most n_frames of it) followed by uniform random poses, in rad."""
    lim = math.radians(limit_deg)
    g = np.linspace(-lim, lim, grid)
    poses = [(float(u), float(f)) for u in g for f in g][:n_frames]
    rng = np.random.default_rng(seed)
    while len(poses) < n_frames:
        u, f = rng.uniform(-lim, lim, 2)
        poses.append((float(u), float(f)))
    return poses


def sweep_poses(step_deg: float = 0.25, limit_deg: float = 50.0, diagonal_step_deg: float = 1.0) -> list[tuple[float, float]]:
    """Ulnar alone, flexion alone (step_deg), then both diagonals (diagonal_step_deg), in rad."""
    if step_deg <= 0:
        return []
    axis = np.radians(np.arange(-limit_deg, limit_deg + 1e-9, step_deg))
    diag = np.radians(np.arange(-limit_deg, limit_deg + 1e-9, diagonal_step_deg))
    poses = [(float(a), 0.0) for a in axis] + [(0.0, float(a)) for a in axis]
    return poses + [(float(a), float(a)) for a in diag] + [(float(a), -float(a)) for a in diag]


def bench_vision(n_frames: int = 600, seed: int = 0, noise_sigma: float = 0.0, blur_sigma_px: float = 0.0,
                 kinematic_refinement: bool = False, repeat: int = 1, sweep_step_deg: float = 0.25) -> dict:
    """One JSON-able dict: fps, latency_ms, median_abs_error_deg, p99_abs_error_deg and context.

    `n_frames` grid and random poses, plus the axis sweep at `sweep_step_deg` (0: none); the
    error figures cover all of them, `sweep_*` the sweep alone."""
    renderer = CameraRenderer(seed=seed)
    effects = Effects(noise_sigma=noise_sigma, blur_sigma_px=blur_sigma_px)
    sweep = sweep_poses(sweep_step_deg)
    poses = bench_poses(n_frames, seed) + sweep
    images = [renderer.render(u, f, effects) for u, f in poses]
    tracker = Tracker(renderer.calibration, renderer.layout, TrackerSettings(kinematic_refinement=kinematic_refinement))
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        tracker.process(images[0], 0.0)  # warm-up
        times = []
        results = []
        for _ in range(max(1, repeat)):
            results = []
            for i, img in enumerate(images):
                t0 = time.perf_counter()
                m = tracker.process(img, i / 60.0)
                times.append(time.perf_counter() - t0)
                results.append(m)
    finally:
        cv2.setNumThreads(threads)
    err, sweep_err = [], []
    lost = 0
    for i, ((u, f), m) in enumerate(zip(poses, results)):
        if not m.ok:
            lost += 1
            continue
        err += [abs(m.theta_u - u), abs(m.theta_f - f)]
        if i >= len(poses) - len(sweep):
            sweep_err += [abs(m.theta_u - u), abs(m.theta_f - f)]
    e = np.degrees(np.array(err)) if err else np.array([math.nan])
    se = np.degrees(np.array(sweep_err)) if sweep_err else np.array([math.nan])
    t = np.array(times)
    return {
        "bench": "vision",
        "frames": len(images),
        "image_px": list(renderer.calibration.image_size),
        "threads": 1,
        "method": "kinematic" if kinematic_refinement else "relative-rotation",
        "fps": float(len(t) / t.sum()),
        "latency_ms": float(np.median(t) * 1e3),
        "latency_p99_ms": float(np.percentile(t, 99) * 1e3),
        "median_abs_error_deg": float(np.median(e)),
        "p99_abs_error_deg": float(np.percentile(e, 99)),
        "max_abs_error_deg": float(np.max(e)),
        "lost": lost,
        "sweep_step_deg": sweep_step_deg,
        "sweep_frames": len(sweep),
        "sweep_p99_abs_error_deg": float(np.percentile(se, 99)) if sweep_err else None,
        "sweep_max_abs_error_deg": float(np.max(se)) if sweep_err else None,
        "noise_sigma": noise_sigma,
        "blur_sigma_px": blur_sigma_px,
        "seed": seed,
    }
