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


# ---- what the figures are: settling_kind, steady_state_kind, chattering_sample_ms -------------
def _first_order_step(duration_s, tau=0.5, dt=1e-3):
    """The benchmark's reference, 1 - exp(-t/tau), followed exactly (the output is the reference)."""
    t = np.arange(0.0, duration_s + dt / 2, dt)
    ref = 1.0 - np.exp(-t / tau)
    return t, ref


def test_a_reference_at_rest_settles_as_the_textbook_first_order_step_and_says_rest():
    # a first-order step enters the 2 % band at t = -tau ln(0.02) = 3.91 tau (textbook)
    t, ref = _first_order_step(6.0)
    m = metrics.compute(t, ref, ref, np.zeros_like(t))
    assert m["settling_time_s"] == pytest.approx(-0.5 * math.log(0.02), abs=2e-3)
    assert m["settling_kind"] == "rest" and m["steady_state_kind"] == "rest"
    # and a python-control step response says rest too
    t, y = _second_order(0.5)
    m = metrics.compute(t, y, np.ones_like(t), np.zeros_like(t))
    assert m["settling_kind"] == "rest" and m["steady_state_kind"] == "rest"


def test_a_reference_still_moving_at_the_end_gives_a_tracking_figure_and_says_so():
    # the same step cut at 3 s (`wristctl sim --duration 3`): the reference still rises 0.5 %
    # in the last 0.3 s, so the figure is the tracking band's (0 here: the output is the reference)
    t, ref = _first_order_step(3.0)
    m = metrics.compute(t, ref, ref, np.zeros_like(t))
    assert m["settling_kind"] == "tracking" and m["settling_time_s"] < 1.0
    assert m["steady_state_kind"] == "tracking"
    t = np.linspace(0, 4, 4001)  # a sine never rests
    sine = 0.3 * np.sin(2 * np.pi * t)
    m = metrics.compute(t, sine, sine, np.zeros_like(t))
    assert m["settling_kind"] == "tracking" and m["steady_state_kind"] == "tracking"
    # a circle on two axes; and one moving axis beside a step is enough to make it a tracking figure
    both = np.column_stack([sine, 0.3 * np.cos(2 * np.pi * t)])
    assert metrics.compute(t, both, both, np.zeros_like(both))["settling_kind"] == "tracking"
    mixed = np.column_stack([np.ones_like(t), sine])
    assert metrics.settling(t, mixed, mixed)[1] == "tracking"


def test_a_step_that_rests_only_in_the_last_half_second_is_a_tracking_settling_but_a_resting_sse():
    t = np.arange(0.0, 10.0005, 1e-3)
    ref = np.clip((t - 8.0) / 1.4, 0.0, 1.0)  # a ramp that ends at 9.4 s: inside the last 10 %, not the last 0.5 s
    m = metrics.compute(t, ref, ref, np.zeros_like(t))
    assert m["settling_kind"] == "tracking" and m["steady_state_kind"] == "rest"


def test_the_labels_say_what_the_figures_are():
    from wristctl.cmd_sim import format_table

    t, ref = _first_order_step(3.0)
    tracking = metrics.compute(t, ref, ref, np.zeros_like(t))
    table = format_table(tracking, {})
    assert "settling time (tracking band) (s)" in table and "steady-state error (tracking, last 0.5 s) (rad)" in table
    t, ref = _first_order_step(6.0)
    rest = metrics.compute(t, ref, ref, np.zeros_like(t))
    table = format_table(rest, metrics.PAPER_SMC_SIMULATION)
    assert "settling time (s)" in table and "tracking" not in table and "steady-state error (rad)" in table
    assert "chattering at 1 ms (N/s)" in table
    assert "chattering, >50 Hz at 1 ms (N/s)" in table  # (a total variation too: it depends on the interval)


def test_chattering_says_its_sample_interval_and_keeps_its_value():
    # sum |du| / T of a force that toggles every ms (textbook total variation): 1000 N/s at 1 ms;
    # the same signal kept every 2nd sample has no toggles left (a coarser record skips reversals)
    t = np.arange(0.0, 1.0005, 1e-3)
    u = np.where(np.arange(len(t)) % 2 == 0, 0.0, 0.5)
    zero = np.zeros_like(t)
    m = metrics.compute(t, zero, zero, u)
    assert m["chattering"] == pytest.approx(0.5 * 1000 / 1.0) and m["chattering_sample_ms"] == 1.0
    m2 = metrics.compute(t[::2], zero[::2], zero[::2], u[::2])
    assert m2["chattering"] == 0.0 and m2["chattering_sample_ms"] == 2.0
    m5 = metrics.compute(t[::5], zero[::5], zero[::5], u[::5])
    assert m5["chattering_sample_ms"] == 5.0  # (the median: no float dust, 5.000000000000001)


def test_mixed_sample_intervals_are_a_warning():
    assert metrics.mixed_sample_intervals({"a": 1.0, "b": 1.0, "old": None}) is None
    w = metrics.mixed_sample_intervals({"a": 1.0, "b": 2.0, "c": float("nan")})
    assert w and "different sample intervals (1, 2 ms)" in w and "not comparable" in w


def test_non_finite_series_give_nan_not_numpy_warnings():
    import warnings

    t = np.linspace(0, 1, 101)
    u = np.zeros_like(t)
    u[50] = np.inf
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = metrics.compute(t, np.zeros_like(t), np.ones_like(t), u)
    assert not math.isfinite(m["chattering"])  # (null in JSON; the report skips such rows, with a warning)
