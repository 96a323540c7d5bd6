"""Corner refinement by straight-edge fitting, on top of ArUco's CORNER_REFINE_SUBPIX.

Why: cornerSubPix looks at an ~11x11 px window around each corner and on a 60 px marker
leaves errors of ~0.15 px, which is ~1 deg of marker tilt. A marker's black square has four
straight sides of ~60 px each: locating each side to sub-pixel precision at many points
(the centroid of the intensity gradient across the edge) and intersecting the fitted lines
uses the whole outline and brings corners to a few hundredths of a pixel.

Edge points can be undistorted before the line fit (sides are straight only in the
undistorted image), so the corners come out in undistorted pixel coordinates.
"""
from __future__ import annotations

import cv2
import numpy as np


def refine_corners(
    gray: np.ndarray,
    corners: np.ndarray,
    cells: int = 6,
    samples: int = 18,
    undistort=None,
    max_shift_px: float = 1.5,
    max_residual_px: float = 0.25,
) -> np.ndarray | None:
    """Corners (4x2, ArUco order) refined from the four sides, or None when a side is not a
    clean straight edge (occluded, cut off, smeared) or the result moved implausibly.

    `undistort`: optional callable mapping (n, 2) raw pixels to undistorted pixels; the result
    is then in undistorted pixel coordinates.
    """
    c = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    centre = c.mean(axis=0)
    nxt = np.roll(c, -1, axis=0)
    edge = nxt - c
    sides = np.linalg.norm(edge, axis=1)
    if sides.min() < 8:
        return None
    cell = sides.min() / cells
    half = float(np.clip(0.45 * cell, 1.5, 4.0))
    offs = np.arange(-half, half + 1e-9, 0.5)
    t = np.linspace(0.18, 0.82, samples)
    d = edge / sides[:, None]
    n = np.column_stack([-d[:, 1], d[:, 0]])
    flip = np.sum(n * ((c + nxt) / 2 - centre), axis=1) < 0
    n[flip] = -n[flip]  # outward: dark inside, bright quiet zone outside
    base = c[:, None, :] + t[None, :, None] * edge[:, None, :]  # (4, S, 2)
    grid = base[:, :, None, :] + offs[None, None, :, None] * n[:, None, None, :]  # (4, S, K, 2)
    mx = grid[..., 0].reshape(4 * samples, -1).astype(np.float32)
    my = grid[..., 1].reshape(4 * samples, -1).astype(np.float32)
    prof = cv2.remap(gray, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
    g = np.clip(np.diff(prof, axis=1), 0.0, None)
    gsum = g.sum(axis=1)
    good = ((prof[:, -1] - prof[:, 0]) > 20.0) & (gsum > 0)
    mid = (offs[:-1] + offs[1:]) / 2
    s = (g @ mid) / np.where(gsum > 0, gsum, 1.0)
    pts = base.reshape(-1, 2) + s[:, None] * np.repeat(n, samples, axis=0)
    if undistort is not None:
        pts = undistort(pts)
    w = good.reshape(4, samples).astype(np.float64)
    p = pts.reshape(4, samples, 2)
    if np.any(w.sum(axis=1) < samples * 0.7):
        return None
    for _ in range(2):  # weighted total least squares per side, then one outlier pass
        sw = w.sum(axis=1)
        m = (w[..., None] * p).sum(axis=1) / sw[:, None]
        dx, dy = p[..., 0] - m[:, None, 0], p[..., 1] - m[:, None, 1]
        cxx, cyy, cxy = (w * dx * dx).sum(1), (w * dy * dy).sum(1), (w * dx * dy).sum(1)
        ang = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
        dirv = np.column_stack([np.cos(ang), np.sin(ang)])
        res = -dx * dirv[:, None, 1] + dy * dirv[:, None, 0]
        rms = np.sqrt((w * res * res).sum(1) / sw)
        keep = (np.abs(res) <= np.maximum(3.0 * rms, 0.05)[:, None]) & (w > 0)
        if np.array_equal(keep, w > 0):
            break
        w = keep.astype(np.float64)
        if np.any(w.sum(axis=1) < samples * 0.6):
            return None
    if rms.max() > max_residual_px:
        return None
    # corner i = intersection of side i-1 and side i
    m0, d0 = np.roll(m, 1, axis=0), np.roll(dirv, 1, axis=0)
    den = d0[:, 0] * dirv[:, 1] - d0[:, 1] * dirv[:, 0]
    if np.any(np.abs(den) < 1e-6):
        return None
    diff = m - m0
    s0 = (diff[:, 0] * dirv[:, 1] - diff[:, 1] * dirv[:, 0]) / den
    out = m0 + s0[:, None] * d0
    ref = c if undistort is None else undistort(c)
    if np.max(np.linalg.norm(out - ref, axis=1)) > max_shift_px:
        return None
    return out
