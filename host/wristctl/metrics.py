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
  the peak reference and is applied to the tracking error instead. `settling_kind` says which:
  "rest" or "tracking" (any moving axis still moving: the run's figure is a tracking one).
* steady-state error: mean |e| over the last 0.5 s; `steady_state_kind` "tracking" when the
  reference still moves in that window (the figure is then a tracking error), else "rest".
* overshoot: the largest excursion of the output past the final reference, in rad (>= 0),
  over the axes the reference moves.
* chattering: total variation of the control signal per second, sum |du| / T, in N/s. It
  counts every change of force, the deliberate catch-up at the start included. It grows with
  the sampling rate (a coarser record skips reversals), so `chattering_sample_ms`, the median
  sample interval it was taken at, goes with it: two figures compare only at the same interval.
* chattering_hf: the same over u minus its 20 ms centred moving average: only the
  oscillation faster than the loop's own motion (what "chattering" means for an SMC). A total
  variation too, it grows with the sampling rate in the same way: it goes with
  `chattering_sample_ms` as well.
* peak force: max |u|.
"""
from __future__ import annotations

import math

import numpy as np

LABELS = {  # each figure's key and its label in the tables of sim and report
    "rmse_rad": "RMSE (rad)",
    "settling_time_s": "settling time (s)",
    "steady_state_error_rad": "steady-state error (rad)",
    "overshoot_rad": "overshoot (rad)",
    "chattering": "chattering (N/s)",
    "chattering_hf": "chattering, >50 Hz (N/s)",
    "peak_force_n": "peak force (N)",
}
KEYS = tuple(LABELS)
HF_WINDOW_S = 0.02
SS_WINDOW_S = 0.5  # the steady-state error's window: the last 0.5 s
KIND_KEYS = ("settling_kind", "steady_state_kind")  # their values: "rest" or "tracking"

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


def _rests(t, yr, t_from: float, band_frac: float) -> bool:
    """Whether one axis' reference is at rest from t_from on: it spans no more than a tenth of
    the band there (the band: band_frac of the axis' peak reference)."""
    return bool(np.ptp(yr[t >= t_from]) <= 0.1 * band_frac * float(np.max(np.abs(yr))))


def _settling_time_axis(t, ya, yr, band_frac: float, fallback_band: float) -> tuple[float, str]:
    # 'still moving' = the last 10 % of the reference spans more than a tenth of the band
    if _rests(t, yr, t[-1] - 0.1 * (t[-1] - t[0]), band_frac):
        kind, band, dev = "rest", band_frac * abs(yr[-1]), np.abs(ya - yr[-1])
    else:
        kind, band, dev = "tracking", band_frac * float(np.max(np.abs(yr))), np.abs(ya - yr)
    if band == 0.0:  # this axis comes back to zero: the band of the largest reference
        band = fallback_band
    if band == 0.0:
        return float("nan"), kind
    outside = np.nonzero(dev > band)[0]
    if len(outside) == 0:
        return float(t[0]), kind
    last = outside[-1]
    if last == len(t) - 1:
        return float("nan"), kind
    # (a sample time: to the nanosecond, so that i * 1e-3's float noise stays out of the JSON)
    return round(float(t[last + 1]), 9), kind


def settling(t, y, y_ref, band_frac: float = 0.02) -> tuple[float, str]:
    """The settling time (NaN if an axis never settles) and its kind: "rest" when every moving
    axis' reference has come to rest (2 % of its final reference), "tracking" when one still
    moves at the end (that axis: 2 % of its peak, about the reference itself).

    Each axis that the reference moves gets its own band; the run has settled when the last of
    them has."""
    t = np.asarray(t, dtype=float)
    y, y_ref = _as2(y), _as2(y_ref)
    axes = _moving_axes(y_ref)
    if not axes:
        return float("nan"), "rest"
    fallback = band_frac * float(np.max(np.abs(y_ref)))
    per_axis = [_settling_time_axis(t, y[:, a], y_ref[:, a], band_frac, fallback) for a in axes]
    times = [x for x, _ in per_axis]
    kind = "tracking" if any(k == "tracking" for _, k in per_axis) else "rest"
    return (float("nan") if any(math.isnan(x) for x in times) else max(times)), kind


def steady_state_kind(t, y_ref, window_s: float, band_frac: float = 0.02) -> str:
    """"tracking" when a moving axis' reference still moves in the last window_s, else "rest"."""
    t, y_ref = np.asarray(t, dtype=float), _as2(y_ref)
    moving = [a for a in _moving_axes(y_ref) if not _rests(t, y_ref[:, a], t[-1] - window_s, band_frac)]
    return "tracking" if moving else "rest"


def sample_interval_ms(t) -> float:
    """The record's median sample interval, ms (NaN for fewer than 2 samples)."""
    dt = np.diff(np.asarray(t, dtype=float))
    return round(float(np.median(dt)) * 1e3, 6) if len(dt) else float("nan")  # (to the ns: no float dust)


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


def compute(t, theta, theta_ref, u, ss_window_s: float = SS_WINDOW_S) -> dict:
    t = np.asarray(t, dtype=float)
    theta, theta_ref, u = _as2(theta), _as2(theta_ref), _as2(u)
    if not (len(t) == len(theta) == len(theta_ref) == len(u)) or len(t) < 2:
        raise ValueError("metrics need equally long series of at least 2 samples")
    # (a series the caller did not clean of NaN or inf gives NaN metrics, not numpy's warnings)
    with np.errstate(all="ignore"):
        err = np.linalg.norm(theta - theta_ref, axis=1)
        duration = float(t[-1] - t[0])
        tail = t >= t[-1] - ss_window_s
        w = time_weights(t)
        settle, settle_kind = settling(t, theta, theta_ref)
        return {
            "rmse_rad": float(np.sqrt(np.average(err**2, weights=w))),
            "settling_time_s": settle,
            "settling_kind": settle_kind,
            "steady_state_error_rad": float(np.average(err[tail], weights=w[tail])),
            "steady_state_kind": steady_state_kind(t, theta_ref, ss_window_s),
            "overshoot_rad": overshoot(theta, theta_ref),
            "chattering": float(np.sum(np.abs(np.diff(u, axis=0))) / duration) if duration > 0 else 0.0,
            "chattering_sample_ms": sample_interval_ms(t),
            "chattering_hf": chattering_hf(t, u),
            "peak_force_n": float(np.max(np.abs(u))),
        }


# ---- how the figures are labelled (sim's and run's table, report, compare) ---------------------
NOT_SETTLED = "not settled"


def _missing(v) -> bool:
    return v is None or (isinstance(v, float) and not math.isfinite(v))


def never_settled(m: dict) -> bool:
    """The run has an RMSE but its output never stayed within the settling band: a figure that does not
    exist, where n/a would read as a run that did not run (compare's rows n/a by design)."""
    return _missing(m.get("settling_time_s")) and not _missing(m.get("rmse_rad"))


def settling_label(m: dict) -> str:
    return "settling time (tracking band)" if m.get("settling_kind") == "tracking" else "settling time"


def steady_state_label(m: dict) -> str:
    if m.get("steady_state_kind") == "tracking":
        return f"steady-state error (tracking, last {SS_WINDOW_S:g} s)"
    return "steady-state error"


def sample_ms_text(ms) -> str:
    """' at 2 ms' for a chattering or chattering_hf figure, '' when the interval is not known (an old record)."""
    return f" at {ms:.3g} ms" if isinstance(ms, (int, float)) and math.isfinite(ms) else ""


SAMPLED_KEYS = ("chattering", "chattering_hf")  # the figures that go with chattering_sample_ms


def mixed_sample_intervals(intervals: dict[str, float]) -> str | None:
    """A warning when the runs' chattering figures were taken at different sample intervals
    (label -> ms; unknown ones left out), None when they share one."""
    known = {k: v for k, v in intervals.items() if isinstance(v, (int, float)) and math.isfinite(v)}
    distinct = sorted({round(v, 6) for v in known.values()})
    if len(distinct) < 2:
        return None
    return (f"the runs' chattering was taken at different sample intervals ({', '.join(f'{v:.3g}' for v in distinct)} ms): "
            "their chattering figures are not comparable")
