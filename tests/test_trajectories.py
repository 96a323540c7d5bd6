import math

import numpy as np
import pytest

from wristctl.trajectories import TrajectoryError, get_trajectory, names


def test_ulnar_30_is_the_benchmark(cfg):
    tr = get_trajectory("ulnar-30", cfg)
    assert tr.duration_s == 6.0
    pos, _, _ = tr.evaluate([0.0, 0.5, 6.0])
    target = math.radians(30)
    assert pos[0, 0] == 0.0
    assert pos[1, 0] == pytest.approx(target * (1 - math.exp(-1)))
    assert np.all(pos[:, 1] == 0.0)


@pytest.mark.parametrize("name", [n for n in names() if n != "ramp"])
def test_derivatives_are_consistent(cfg, name):
    tr = get_trajectory(name, cfg)
    t = np.linspace(0.01, tr.duration_s - 0.01, 400)
    h = 1e-6
    p1, v1, a1 = tr.evaluate(t + h)
    p0, v0, a0 = tr.evaluate(t - h)
    _, v, a = tr.evaluate(t)
    assert np.allclose((p1 - p0) / (2 * h), v, atol=1e-6)
    assert np.allclose((v1 - v0) / (2 * h), a, atol=1e-4)


def test_ramp_and_directions(cfg):
    pos, vel, _ = get_trajectory("ramp", cfg).evaluate([1.0, 2.0, 5.0])
    assert pos[0, 0] == pytest.approx(0.3) and pos[2, 0] == pytest.approx(0.6) and vel[2, 0] == 0.0
    assert get_trajectory("radial-30", cfg).evaluate([6.0])[0][0, 0] < 0
    assert get_trajectory("flexion-30", cfg).evaluate([6.0])[0][0, 1] > 0
    assert get_trajectory("extension-30", cfg).evaluate([6.0])[0][0, 1] < 0
    circle = get_trajectory("circle", cfg).evaluate(np.linspace(0, 8, 100))[0]
    assert np.max(np.abs(circle[:, 0])) > 0.2 and np.max(np.abs(circle[:, 1])) > 0.2


def test_force_mode_goes_through_the_tmb(cfg):
    from wristctl.model import Beam
    tr = get_trajectory("force-ulnar:force_n=0.2", cfg)
    final = tr.evaluate([60.0])[0][0, 0]
    assert final == pytest.approx(float(Beam.from_config(cfg).tmb_angle(0.2)))


def test_parameters_and_errors(cfg):
    tr = get_trajectory("sine:freq_hz=1,amp_deg=10", cfg, duration_s=3)
    assert tr.duration_s == 3
    assert abs(tr.peak_angle()) == pytest.approx(math.radians(10), rel=1e-3)
    with pytest.raises(TrajectoryError, match="beyond the wrist's"):
        get_trajectory("ulnar-30:amp_deg=60", cfg)
    with pytest.raises(TrajectoryError, match="unknown trajectory"):
        get_trajectory("zigzag", cfg)
    with pytest.raises(TrajectoryError, match="has no parameter"):
        get_trajectory("sine:speed=3", cfg)
    with pytest.raises(TrajectoryError, match="not a number"):
        get_trajectory("sine:freq_hz=fast", cfg)


@pytest.mark.parametrize("name", ["circle", "sine", "ulnar-30"])
def test_the_stream_stops_smoothly_after_the_end(cfg, name):
    """Past its end a trajectory's stream eases each axis to rest (no 10 ms jump to standstill):
    position and velocity continuous at the end, at rest after stop_s, deceleration <= pi |v| / (2 stop_s)."""
    tr = get_trajectory(name, cfg)
    T, stop_s, dt = tr.duration_s, 0.25, 1e-4
    t = np.arange(0.0, T + 0.5, dt)
    pos = tr.stream_positions(t, stop_s)
    before = t <= T
    assert np.array_equal(pos[before], tr.evaluate(t[before])[0])
    v_end = tr.evaluate([T])[1][0]
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    i = int(np.searchsorted(t, T))
    assert np.allclose(vel[i + 2], v_end, atol=1e-3)  # continuous across the end
    rest = t > T + stop_s
    assert np.allclose(pos[rest], pos[rest][0], atol=1e-12) and np.allclose(pos[rest][0], tr.evaluate([T])[0][0] + v_end * stop_s / 2)
    tail = (t > T + 3 * dt) & (t < T + stop_s - 3 * dt)
    assert np.all(np.abs(acc[tail]) <= math.pi * np.abs(v_end) / (2 * stop_s) * (1 + 1e-3) + 1e-6)
    if name != "ulnar-30":
        assert np.max(np.abs(v_end)) > 0.5  # (these do end moving)


def test_the_stop_stays_within_the_trajectory_s_own_angles(cfg):
    """A fast trajectory whose full stop would pass the largest angle it reaches stops shorter, at
    that angle (here a 7 Hz sine that ends at 0 moving at 3.8 rad/s: 0.48 rad of travel > 0.087)."""
    tr = get_trajectory("sine:amp_deg=5,freq_hz=7", cfg, duration_s=1.0)
    t = np.arange(0.0, 1.5, 1e-4)
    pos = tr.stream_positions(t, 0.25)
    peak = math.radians(5)
    assert np.max(np.abs(pos[:, 0])) == pytest.approx(peak, rel=1e-4) and np.all(np.abs(pos[:, 0]) <= peak + 1e-12)
    assert np.all(pos[t > 1.25] == pos[-1]) and pos[-1, 0] == pytest.approx(peak, rel=1e-9)


@pytest.mark.parametrize("spec, message", [
    ("ulnar-30:amp_deg=inf", "not a finite number"),
    ("sine:amp_deg=nan", "not a finite number"),
    ("sine:freq_hz=-1", "freq_hz = -1 must be in"),
    ("sine:freq_hz=0", "freq_hz = 0 must be in"),
    ("sine:freq_hz=1e6", "freq_hz = 1e\\+06 must be in"),
    ("circle:freq_hz=-1", "freq_hz"),
    ("ulnar-30:tau_s=0", "tau_s = 0 must be > 0"),
    ("ramp:ramp_s=0", "ramp_s = 0 must be > 0"),
])
def test_parameters_that_make_no_trajectory_are_refused(cfg, spec, message):
    with pytest.raises(TrajectoryError, match=message):
        get_trajectory(spec, cfg)
