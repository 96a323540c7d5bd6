"""Run metrics: RMSE, settling time, steady-state error, overshoot, chattering, peak force.

Conventions (the README states them too):
* error e = theta_o - theta_ref, on both axes; RMSE = sqrt(mean(|e|^2)) with |e| the error
  vector's length, so a one-axis run gives that axis' RMSE.
* means are over time, not over samples: each sample weighs half the interval to each of its
  neighbours (the end ones, outwards, half the usual one), so evenly spaced samples weigh the
  same and a record with gaps (telemetry a device dropped while it ran behind, frames lost on a
  link) is not biased towards the samples that got through.
* settling time: the first time after which the output stays within 2 % of the final
  reference (band = 0.02 |final reference|), on every axis the reference moves (the latest
  of them). For a reference that is still moving at the end (sine, circle) the band is 2 % of
  the peak reference and is applied to the tracking error instead.
* steady-state error: mean |e| over the last 0.5 s.
* overshoot: the largest excursion of the output past the final reference, in rad (>= 0),
  over the axes the reference moves.
* chattering: total variation of the control signal per second, sum |du| / T, in N/s. It
  counts every change of force, the deliberate catch-up at the start included.
* chattering_hf: the same over u minus its 20 ms centred moving average: only the
  oscillation faster than the loop's own motion (what "chattering" means for an SMC).
* peak force: max |u|.
"""
from __future__ import annotations

import math

import numpy as np

KEYS = ("rmse_rad", "settling_time_s", "steady_state_error_rad", "overshoot_rad", "chattering", "chattering_hf",
        "peak_force_n")
HF_WINDOW_S = 0.02

# The paper's SMC simulation figures (Table 2), the reference `wristctl sim` prints beside ours.
PAPER_SMC_SIMULATION = {"rmse_rad": 0.0167, "settling_time_s": 1.9, "steady_state_error_rad": 0.00373}
PAPER_TABLE_2 = {
    "GVSC (paper)": {"rmse_rad": 0.029, "settling_time_s": 3.18, "steady_state_error_rad": 0.014},
    "PID (paper)": {"rmse_rad": 0.266, "settling_time_s": 5.74, "steady_state_error_rad": 1.21},
    "SMC (paper, simulation)": PAPER_SMC_SIMULATION,
    "SMC (paper, experiment)": {"rmse_rad": 0.2, "settling_time_s": 2.95, "steady_state_error_rad": 0.02},
}


def _as2(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a[:, None] if a.ndim == 1 else a


def _moving_axes(y_ref: np.ndarray) -> list[int]:
    """The axes whose reference is not zero throughout (a held axis has nothing to settle)."""
    return [a for a in range(y_ref.shape[1]) if float(np.max(np.abs(y_ref[:, a]))) > 0.0]


def _settling_time_axis(t, ya, yr, band_frac: float, fallback_band: float) -> float:
    tail = yr[t >= t[-1] - 0.1 * (t[-1] - t[0])]
    # 'still moving' = the last 10 % of the reference spans more than a tenth of the band
    step_like = np.ptp(tail) <= 0.1 * band_frac * float(np.max(np.abs(yr)))
    if step_like:
        band = band_frac * abs(yr[-1])
        dev = np.abs(ya - yr[-1])
    else:
        band = band_frac * float(np.max(np.abs(yr)))
        dev = np.abs(ya - yr)
    if band == 0.0:  # this axis comes back to zero: the band of the largest reference
        band = fallback_band
    if band == 0.0:
        return float("nan")
    outside = np.nonzero(dev > band)[0]
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(t) - 1:
        return float("nan")
    return float(t[last + 1])


def settling_time(t, y, y_ref, band_frac: float = 0.02) -> float:
    """First time after which every moving axis stays inside its band (NaN if one never settles).

    Each axis that the reference moves gets its own band (2 % of its final reference, or of its
    peak while it still moves at the end); the run has settled when the last of them has.
    """
    t = np.asarray(t, dtype=float)
    y, y_ref = _as2(y), _as2(y_ref)
    axes = _moving_axes(y_ref)
    if not axes:
        return float("nan")
    fallback = band_frac * float(np.max(np.abs(y_ref)))
    times = [_settling_time_axis(t, y[:, a], y_ref[:, a], band_frac, fallback) for a in axes]
    return float("nan") if any(math.isnan(x) for x in times) else max(times)


def overshoot(y, y_ref) -> float:
    """The largest excursion past the final reference over the moving axes, rad (>= 0)."""
    y, y_ref = _as2(y), _as2(y_ref)
    worst = 0.0
    for a in _moving_axes(y_ref):
        final = y_ref[-1, a]
        # a final reference of zero has no "past" side; one that is zero but for rounding (sin(6 pi)
        # = -7e-16) neither: its sign is noise, and the whole amplitude would count as overshoot
        if abs(final) <= 1e-9 * float(np.max(np.abs(y_ref[:, a]))):
            continue
        past = (y[:, a] - final) * math.copysign(1.0, final)
        worst = max(worst, float(np.max(past)))
    return worst


def chattering_hf(t, u, window_s: float = HF_WINDOW_S) -> float:
    t, u = np.asarray(t, dtype=float), _as2(u)
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:  # no time between the samples: no frequency to speak of
        return float("nan")
    n = max(1, int(round(window_s / dt)))
    if len(t) <= 2 * n + 1:
        return float("nan")
    kernel = np.ones(n) / n
    total = 0.0
    for a in range(u.shape[1]):
        smooth = np.convolve(u[:, a], kernel, mode="same")
        resid = (u[:, a] - smooth)[n:-n]  # edges: the average is cut there
        total += float(np.sum(np.abs(np.diff(resid))))
    return total / float(t[-n - 1] - t[n])


def time_weights(t) -> np.ndarray:
    """Each sample's share of the record's time (see the module's conventions)."""
    # (a time that repeats or steps back, as an edited record may have, adds no time)
    dt = np.clip(np.diff(np.asarray(t, dtype=float)), 0.0, None)
    typical = 0.5 * float(np.median(dt))  # the ends' outer half: the record's usual spacing
    w = np.concatenate([0.5 * dt[:1] + typical, 0.5 * (dt[:-1] + dt[1:]), 0.5 * dt[-1:] + typical])
    return w if np.sum(w) > 0.0 else np.ones_like(w)  # one instant: every sample the same


def compute(t, theta, theta_ref, u, ss_window_s: float = 0.5) -> dict[str, float]:
    t = np.asarray(t, dtype=float)
    theta, theta_ref, u = _as2(theta), _as2(theta_ref), _as2(u)
    if not (len(t) == len(theta) == len(theta_ref) == len(u)) or len(t) < 2:
        raise ValueError("metrics need equally long series of at least 2 samples")
    err = np.linalg.norm(theta - theta_ref, axis=1)
    duration = float(t[-1] - t[0])
    tail = t >= t[-1] - ss_window_s
    w = time_weights(t)
    return {
        "rmse_rad": float(np.sqrt(np.average(err**2, weights=w))),
        "settling_time_s": settling_time(t, theta, theta_ref),
        "steady_state_error_rad": float(np.average(err[tail], weights=w[tail])),
        "overshoot_rad": overshoot(theta, theta_ref),
        "chattering": float(np.sum(np.abs(np.diff(u, axis=0))) / duration) if duration > 0 else 0.0,
        "chattering_hf": chattering_hf(t, u),
        "peak_force_n": float(np.max(np.abs(u))),
    }
