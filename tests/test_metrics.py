"""Metrics against python-control's step_info and hand-made signals."""
import math

import control
import numpy as np
import pytest

from wristctl import metrics


def _second_order(zeta, wn=4.0, T=8.0, dt=1e-3):
    sys = control.tf([wn**2], [1, 2 * zeta * wn, wn**2])
    t = np.arange(0, T + dt / 2, dt)
    resp = control.step_response(sys, T=t)
    return t, np.asarray(resp.outputs).ravel()


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.9, 1.5])
def test_settling_and_overshoot_match_python_control(zeta):
    t, y = _second_order(zeta)
    info = control.step_info(y, T=t, yfinal=1.0, SettlingTimeThreshold=0.02)
    ref = np.ones_like(t)
    u = np.zeros_like(t)
    m = metrics.compute(t, y, ref, u)
    assert m["settling_time_s"] == pytest.approx(info["SettlingTime"], abs=2e-3)
    assert m["overshoot_rad"] * 100.0 == pytest.approx(info["Overshoot"], abs=1e-6)


def test_rmse_steady_state_chattering_peak():
    t = np.linspace(0, 2, 2001)
    ref = np.zeros((len(t), 2))
    theta = np.zeros((len(t), 2))
    theta[:, 0] = 0.01  # constant error of 0.01 on one axis
    u = np.zeros((len(t), 2))
    u[::2, 1] = 1.0  # toggles every sample
    m = metrics.compute(t, theta, ref, u)
    assert m["rmse_rad"] == pytest.approx(0.01)
    assert m["steady_state_error_rad"] == pytest.approx(0.01)
    assert m["chattering"] == pytest.approx(2000 / 2.0)  # 2000 unit jumps over 2 s
    assert m["peak_force_n"] == 1.0


def test_never_settling_is_nan():
    t = np.linspace(0, 1, 101)
    m = metrics.compute(t, np.zeros_like(t), np.ones_like(t), np.zeros_like(t))
    assert math.isnan(m["settling_time_s"])


def test_tracking_reference_uses_the_error_band():
    t = np.linspace(0, 4, 4001)
    ref = 0.3 * np.sin(2 * np.pi * t)
    theta = ref + np.where(t < 1.0, 0.05, 0.001)
    m = metrics.compute(t, theta, ref, np.zeros_like(t))
    assert m["settling_time_s"] == pytest.approx(1.0, abs=2e-3)


def test_lengths_checked():
    with pytest.raises(ValueError):
        metrics.compute([0, 1], [0], [0, 1], [0, 1])


def test_chattering_hf_ignores_a_smooth_transient_and_sees_oscillation():
    t = np.linspace(0, 2, 2001)
    smooth = np.tanh(5 * t)  # a deliberate, smooth change of force
    m = metrics.compute(t, np.zeros_like(t), np.zeros_like(t), smooth)
    assert m["chattering"] == pytest.approx(np.tanh(10.0) / 2, rel=1e-3)
    assert m["chattering_hf"] < 0.01 * m["chattering"]
    toggling = smooth + 0.01 * (-1.0) ** np.arange(len(t))  # 500 Hz chatter of 0.02 N peak to peak
    m2 = metrics.compute(t, np.zeros_like(t), np.zeros_like(t), toggling)
    assert m2["chattering_hf"] == pytest.approx(0.02 * 2000 / 2, rel=0.05)


def test_rmse_is_over_time_so_dropped_samples_do_not_bias_it():
    # the error of a fast move's start, 1 kHz; the record then loses every sample but one in
    # 8 ms from 5 ms on (telemetry a device dropped while it ran behind)
    t = np.arange(0.0, 2.0, 1e-3)
    ref = 0.5 * (1.0 - np.exp(-t / 0.02))
    theta = ref - 0.01 * np.exp(-t / 0.05)
    u = np.zeros_like(t)
    full = metrics.compute(t, theta, ref, u)
    # evenly spaced: the plain mean over the samples
    assert full["rmse_rad"] == pytest.approx(math.sqrt(np.mean((theta - ref) ** 2)), rel=1e-12)
    keep = np.ones_like(t, dtype=bool)
    keep[5:40] = False
    keep[12:40:8] = True
    gappy = metrics.compute(t[keep], theta[keep], ref[keep], u[keep])
    biased = math.sqrt(np.mean((theta - ref)[keep] ** 2))  # what a mean over samples gives
    assert abs(biased / full["rmse_rad"] - 1.0) > 0.05
    assert gappy["rmse_rad"] == pytest.approx(full["rmse_rad"], rel=0.01)


def test_time_weights_of_odd_records():
    # a repeated or backwards time adds no time; a record of one instant weighs its samples alike
    w = metrics.time_weights([0.0, 1.0, 1.0, 0.5, 2.0])
    assert np.all(w >= 0.0)
    assert metrics.time_weights([3.0, 3.0, 3.0]).tolist() == [1.0, 1.0, 1.0]
    m = metrics.compute([3.0, 3.0], [0.1, 0.3], [0.0, 0.0], [0.0, 0.0])
    assert m["rmse_rad"] == pytest.approx(math.sqrt((0.01 + 0.09) / 2))


def test_a_final_reference_that_is_zero_but_for_rounding_has_no_overshoot():
    t = np.linspace(0.0, 6.0, 6001)
    ref = np.column_stack([0.35 * np.sin(np.pi * t), np.zeros_like(t)])  # ends at sin(6 pi) = -7e-16
    assert ref[-1, 0] != 0.0
    assert metrics.overshoot(ref + 1e-4, ref) == 0.0
    assert metrics.overshoot(ref[:3001] * 1.01, ref[:3001]) == 0.0  # (sin(3 pi) too)
    step = np.column_stack([np.minimum(t, 1.0), np.zeros_like(t)])
    assert metrics.overshoot(step * 1.05, step) == pytest.approx(0.05)


def test_two_moving_axes_settle_when_the_later_one_does_and_overshoot_counts_either():
    # each axis a python-control second-order step; the slower (zeta 0.2) one decides
    t, fast = _second_order(0.9)
    _, slow = _second_order(0.2)
    ref = np.column_stack([np.ones_like(t), 0.5 * np.ones_like(t)])
    theta = np.column_stack([fast, 0.5 * slow])
    info = control.step_info(slow, T=t, yfinal=1.0, SettlingTimeThreshold=0.02)
    m = metrics.compute(t, theta, ref, np.zeros_like(theta))
    assert m["settling_time_s"] == pytest.approx(info["SettlingTime"], abs=2e-3)
    assert m["overshoot_rad"] == pytest.approx(0.5 * info["Overshoot"] / 100.0, abs=1e-9)


def test_a_held_axis_does_not_count_for_settling():
    t, y = _second_order(0.5)
    theta = np.column_stack([y, 1e-3 * np.sin(40 * t)])  # the held axis wobbles a little
    ref = np.column_stack([np.ones_like(t), np.zeros_like(t)])
    one = metrics.compute(t, y, np.ones_like(t), np.zeros_like(t))
    two = metrics.compute(t, theta, ref, np.zeros_like(theta))
    assert two["settling_time_s"] == one["settling_time_s"]
    assert two["overshoot_rad"] == one["overshoot_rad"]
