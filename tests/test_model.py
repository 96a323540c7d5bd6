"""The Timoshenko model and the kinematics against textbook formulas and independent constructions."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wristctl.model import Beam, angles_from_rotation, planar_tip, rotation_from_angles, tendon_length_change, tip_position
from wristctl.model.kinematics import TENDONS

# A steel bar, 100 mm x 10 mm diameter: textbook numbers (Roark / Gere).
E, NU, D, L = 200e9, 0.3, 0.01, 0.1
A = math.pi * D**2 / 4
I = math.pi * D**4 / 64
K = 6 * (1 + NU) / (7 + 6 * NU)
G = E / (2 * (1 + NU))


def beam(g=G, length=L):
    return Beam(length_m=length, ei_n_m2=E * I, kag_n=K * A * g)


def test_euler_bernoulli_limit():
    # As G -> infinity the shear term vanishes: the cantilever's F L^3 / (3 E I).
    b = beam(g=1e30)
    assert b.tip_deflection_force(100.0) == pytest.approx(100.0 * L**3 / (3 * E * I), rel=1e-12)


def test_deflection_curve_is_the_textbook_cantilever():
    # Gere: y(x) = F (x^3 - 3 L^2 x + 2 L^3) / (6 E I) with x from the free end, plus shear F (L - x) / (K A G).
    b = beam()
    x = np.linspace(0, L, 11)
    F = 50.0
    expected = F * (x**3 - 3 * L**2 * x + 2 * L**3) / (6 * E * I) + F * (L - x) / (K * A * G)
    assert np.allclose(b.deflection(x, F), expected, rtol=1e-12, atol=1e-18)
    assert b.deflection(L, F) == pytest.approx(0.0, abs=1e-18)  # clamped end
    assert float(b.deflection(0.0, F)) == pytest.approx(b.tip_deflection_force(F), rel=1e-12)


def test_deflection_satisfies_the_timoshenko_equation():
    # With no distributed load q, EI y'''' = 0: the deflection is a cubic, and the slope at the
    # clamp equals the shear angle F/(KAG) (the section rotation is zero there, not y').
    b = beam()
    x = np.linspace(0, L, 201)
    y = b.deflection(x, 10.0)
    coef = np.polyfit(x, y, 4)
    assert abs(coef[0]) < 1e-9 * np.max(np.abs(coef))
    h = 1e-5  # second-order one-sided difference at the clamp
    slope_at_clamp = (3 * b.deflection(L, 10.0) - 4 * b.deflection(L - h, 10.0) + b.deflection(L - 2 * h, 10.0)) / (2 * h)
    assert -slope_at_clamp == pytest.approx(10.0 / (K * A * G), rel=1e-5)


def test_shear_share_of_a_short_thick_beam():
    # Shear/bending = 3 E I / (K A G L^2): negligible for a slender beam, large for a stubby one.
    for length, expected_min, expected_max in ((0.1, 0.0, 0.01), (0.01, 0.3, 0.7)):
        b = beam(length=length)
        share = b.tip_shear_share(1.0) / b.tip_deflection_force(1.0)
        ratio = 3 * E * I / (K * A * G * length**2)
        assert share == pytest.approx(ratio / (1 + ratio), rel=1e-12)
        assert expected_min <= share <= expected_max


def test_tmb_round_trip_and_default_stiffness(cfg):
    b = Beam.from_config(cfg)
    f = np.linspace(-1, 1, 21)
    assert np.allclose(b.tmb_force(b.tmb_angle(f)), f, rtol=1e-12, atol=1e-15)
    assert b.tmb_angle(1.0) == pytest.approx(b.tip_deflection_force(1.0) / cfg.geometry.section_length_m)


def test_default_config_tmb_matches_stiffness(cfg):
    # The equivalent backbone was chosen so that the static TMB agrees with the paper's k.
    b = Beam.from_config(cfg)
    assert 1.0 / b.compliance_rad_per_n == pytest.approx(cfg.dynamics.stiffness_n_per_rad, rel=1e-3)


def test_planar_kinematics():
    xp, yp = planar_tip(math.pi / 2, 0.06)
    r = 0.06 / (math.pi / 2)
    assert float(xp) == pytest.approx(r) and float(yp) == pytest.approx(r)
    xp0, yp0 = planar_tip(0.0, 0.06)
    assert float(xp0) == pytest.approx(0.06) and float(yp0) == 0.0
    # continuous through zero
    xs, ys = planar_tip(1e-8, 0.06)
    assert float(xs) == pytest.approx(0.06) and float(ys) == pytest.approx(0.06 * 1e-8 / 2, rel=1e-6)


def test_signs_of_the_axes():
    p = tip_position(math.radians(30), 0.0, 0.06)
    assert p[0] > 0 and abs(p[1]) < 1e-15  # ulnar tips towards +x
    p = tip_position(0.0, math.radians(30), 0.06)
    assert p[1] > 0 and abs(p[0]) < 1e-15  # flexion towards +y
    r = rotation_from_angles(math.radians(30), 0.0)
    assert r[0, 2] == pytest.approx(math.sin(math.radians(30)))


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.87, 0.87), st.floats(-0.87, 0.87))
def test_rotation_round_trip(tu, tf):
    r = rotation_from_angles(tu, tf)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    back = angles_from_rotation(r)
    assert back[0] == pytest.approx(tu, abs=1e-9) and back[1] == pytest.approx(tf, abs=1e-9)
    # the tip tangent of the rotation is the derivative direction of the tip position along the arc
    length = 0.06
    p1, p0 = tip_position(tu, tf, length), tip_position(tu * (1 - 1e-6), tf * (1 - 1e-6), length * (1 - 1e-6))
    tangent = (p1 - p0) / np.linalg.norm(p1 - p0)
    assert np.allclose(tangent, r[:, 2], atol=1e-4)


def _discrete_tendon_length(tu, tf, tendon, radius, length, n):
    """Independent construction: stack n arc segments, place the holes, sum the straight runs."""
    h = length / n
    theta = math.hypot(tu, tf)
    alpha = TENDONS[tendon]
    hole = np.array([radius * math.cos(alpha), radius * math.sin(alpha), 0.0])
    seg_r = rotation_from_angles(tu / n, tf / n)
    seg_p = tip_position(tu / n, tf / n, h)
    rot, pos = np.eye(3), np.zeros(3)
    total = 0.0
    prev = pos + rot @ hole
    for _ in range(n):
        pos = pos + rot @ seg_p
        rot = rot @ seg_r
        cur = pos + rot @ hole
        total += float(np.linalg.norm(cur - prev))
        prev = cur
    return total - length if theta > 0 else 0.0


@pytest.mark.parametrize("tendon", [1, 2, 4, 5])
@pytest.mark.parametrize("tu,tf", [(0.5, 0.0), (-0.6, 0.2), (0.3, -0.8), (0.0, 0.87), (0.61, 0.61)])
def test_tendon_length_change_matches_the_disc_construction(tendon, tu, tf):
    got = float(tendon_length_change(tu, tf, tendon, 0.008, 0.06, 5))
    assert got == pytest.approx(_discrete_tendon_length(tu, tf, tendon, 0.008, 0.06, 5), abs=1e-12)


def test_tendon_roles_match_the_paper():
    u = [float(tendon_length_change(0.5, 0.0, i, 0.008, 0.06, 5)) for i in (1, 2, 4, 5)]
    assert u[2] < 0 and u[3] < 0 and u[0] > 0 and u[1] > 0  # 4 and 5 shorten for ulnar
    f = [float(tendon_length_change(0.0, 0.5, i, 0.008, 0.06, 5)) for i in (1, 2, 4, 5)]
    assert f[1] < 0 and f[3] < 0 and f[0] > 0 and f[2] > 0  # 2 and 5 shorten for flexion
    small = float(tendon_length_change(1e-4, 0.0, 5, 0.008, 0.06, 5))
    assert small == pytest.approx(-0.008 * math.cos(math.radians(45)) * 1e-4, rel=1e-3)


@pytest.mark.parametrize("tu,tf", [(0.0, 0.0), (1e-4, -2e-4), (0.3, 0.0), (-0.5, 0.6), (0.8, 0.2)])
def test_tip_jacobian_matches_finite_differences(tu, tf):
    from wristctl.model.kinematics import tip_jacobian
    h = 1e-6
    num = np.stack([
        (tip_position(tu + h, tf, 0.06) - tip_position(tu - h, tf, 0.06)) / (2 * h),
        (tip_position(tu, tf + h, 0.06) - tip_position(tu, tf - h, 0.06)) / (2 * h),
    ])
    assert np.allclose(tip_jacobian(tu, tf, 0.06), num, atol=1e-9)
