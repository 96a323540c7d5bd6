"""Constant-curvature kinematics of the bent section and tendon path lengths.

Axes: the wrist axis is +z at the base; +x points ulnar, +y points flexion.
A bend is the vector (theta_ulnar, theta_flexion): total angle theta = |vector|, bending
plane at azimuth beta = atan2(theta_flexion, theta_ulnar). The tip frame is the base frame
rotated by theta about the axis (-sin beta, cos beta, 0), so a positive ulnar angle tips the
end towards +x and a positive flexion angle towards +y. There is no torsion.
"""
from __future__ import annotations

import math

import numpy as np

# Tendon number -> azimuth of its hole in the discs (rad), from the paper's roles:
# 4 and 5 pull ulnar (+x), 1 and 2 radial (-x); 2 and 5 flex (+y), 1 and 4 extend (-y).
TENDONS: dict[int, float] = {
    1: math.radians(225.0),
    2: math.radians(135.0),
    4: math.radians(315.0),
    5: math.radians(45.0),
}


def planar_tip(theta, length_m):
    """Paper eq. 1-2 in the bending plane: Xp = R sin(theta), Yp = R (1 - cos(theta)), R = L/theta."""
    theta = np.asarray(theta, dtype=float)
    small = np.abs(theta) < 1e-9
    safe = np.where(small, 1.0, theta)
    r = length_m / safe
    xp = np.where(small, length_m * (1 - theta**2 / 6), r * np.sin(safe))
    yp = np.where(small, length_m * theta / 2, r * 2.0 * np.sin(safe / 2) ** 2)  # 1 - cos without cancellation
    return xp, yp


def tip_position(theta_u, theta_f, length_m):
    """Tip position (x, y, z) in the base frame for a constant-curvature bend."""
    theta = math.hypot(theta_u, theta_f)
    beta = math.atan2(theta_f, theta_u)
    along, lateral = planar_tip(theta, length_m)
    lateral = float(lateral)
    return np.array([lateral * math.cos(beta), lateral * math.sin(beta), float(along)])


def rotation_from_angles(theta_u, theta_f):
    """Rotation matrix base -> tip for the bend (theta_ulnar, theta_flexion)."""
    theta = math.hypot(theta_u, theta_f)
    if theta < 1e-15:
        return np.eye(3)
    ax = np.array([-theta_f / theta, theta_u / theta, 0.0])  # (-sin beta, cos beta, 0)
    k = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    return np.eye(3) + math.sin(theta) * k + (1 - math.cos(theta)) * (k @ k)


def angles_from_rotation(rot):
    """Inverse of rotation_from_angles from the tip axis; any torsion about it is ignored."""
    t = np.asarray(rot, dtype=float)[:, 2]
    s = math.hypot(float(t[0]), float(t[1]))
    theta = math.atan2(s, float(t[2]))  # not acos: keeps precision for tiny bends
    if s < 1e-15:
        return 0.0, 0.0
    return theta * float(t[0]) / s, theta * float(t[1]) / s


def tendon_length_change(theta_u, theta_f, tendon, radius_m, length_m, disc_count):
    """Change of tendon path length through the section (m; negative = shorter).

    Discs are joined by arcs of the backbone; between two discs the tendon runs straight,
    so each of the n segments bending by theta/n holds a chord 2 (R - delta) sin(theta/2n)
    with R = L / theta and delta = r cos(alpha - beta) the hole's offset towards the centre
    of curvature. For small bends this is -delta * theta.
    """
    alpha = TENDONS[tendon]
    theta_u = np.asarray(theta_u, dtype=float)
    theta_f = np.asarray(theta_f, dtype=float)
    theta = np.hypot(theta_u, theta_f)
    beta = np.arctan2(theta_f, theta_u)
    delta = radius_m * np.cos(alpha - beta)
    n = disc_count
    small = theta < 1e-9
    safe = np.where(small, 1.0, theta)
    chord = 2 * n * np.sin(safe / (2 * n)) * (length_m / safe - delta)
    return np.where(small, -delta * theta, chord - length_m)


def tip_jacobian(theta_u: float, theta_f: float, length_m: float) -> np.ndarray:
    """d tip_position / d (theta_u, theta_f) as a 2x3 array (rows: the two angles), analytic.

    With p = L (theta_u f, theta_f f, g), f = (1 - cos t)/t^2, g = sin t / t, t = |theta|.
    """
    t = math.hypot(theta_u, theta_f)
    if t < 1e-3:  # series: f = 1/2 - t^2/24, f' = -t/12, g' = -t/3 (errors below 1e-13)
        f, fp_t, gp_t = 0.5 - t * t / 24.0, -1.0 / 12.0, -1.0 / 3.0  # fp_t = f'/t, gp_t = g'/t
    else:
        c, s = math.cos(t), math.sin(t)
        f = (1.0 - c) / (t * t)
        fp_t = (t * s - 2.0 * (1.0 - c)) / t**4
        gp_t = (t * c - s) / t**3
    u, v = theta_u, theta_f
    return length_m * np.array([
        [f + u * u * fp_t, u * v * fp_t, u * gp_t],
        [u * v * fp_t, f + v * v * fp_t, v * gp_t],
    ])
