"""Named reference trajectories for both axes, with analytic velocity and acceleration.

A trajectory spec is a name with optional parameters: "sine:freq_hz=1,amp_deg=20".
Every controller is measured on the same named work (the paper does not print its own
trajectory; `ulnar-30` is this project's reading of its figures).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .config import WristConfig

class TrajectoryError(ValueError):
    pass


class TrajectorySpecError(TrajectoryError):
    """The spec itself is wrong (an unknown name or parameter, a value out of its range): a usage
    error, whatever the wrist. A trajectory the wrist's range refuses is a plain TrajectoryError."""


@dataclass(frozen=True)
class Trajectory:
    name: str
    duration_s: float
    # t (array) -> (pos, vel, acc), each of shape (len(t), 2) in rad, rad/s, rad/s^2
    _fn: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    description: str = ""

    def evaluate(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return self._fn(t)

    def stream_positions(self, t, stop_s: float = 0.25) -> np.ndarray:
        """The positions (len(t), 2) a device is given at times t: the trajectory up to its end, then
        a smooth stop where clamping at the end would be a jump to standstill (circle and sine end
        moving: 0.55 and 1.1 rad/s, a 10 ms stop that the tendons feel as a jerk and the MCU as its
        heaviest ticks). Each axis's end velocity v eases to zero over stop_s as v (1 + cos(pi s /
        stop_s)) / 2 (peak deceleration pi |v| / (2 stop_s)), travelling v stop_s / 2 beyond the
        end; shorter where that would leave the angles the trajectory itself spans (checked
        against the wrist's range when it was built), so the stop goes nowhere the user did not ask."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        pos = np.asarray(self.evaluate(np.minimum(t, self.duration_s))[0], dtype=float).reshape(len(t), 2).copy()
        after = t > self.duration_s
        if not after.any() or stop_s <= 0:
            return pos
        end, vel, _ = (np.asarray(x, dtype=float).reshape(2) for x in self.evaluate([self.duration_s]))
        span = np.max(np.abs(self.evaluate(np.linspace(0.0, self.duration_s, 2001))[0]), axis=0)
        s = t[after] - self.duration_s
        for a in range(2):
            v = float(vel[a])
            if v == 0.0:
                continue
            room = max(0.0, float(span[a]) - math.copysign(1.0, v) * float(end[a]))
            ts = min(stop_s, 2.0 * room / abs(v))
            if ts <= 0.0:
                continue
            sc = np.minimum(s, ts)
            pos[after, a] = end[a] + 0.5 * v * (sc + ts / math.pi * np.sin(math.pi * sc / ts))
        return pos

    def peak_angle(self, n: int = 2001) -> float:
        """The angle of largest magnitude the trajectory reaches, with its sign (either axis)."""
        pos, _, _ = self.evaluate(np.linspace(0.0, self.duration_s, n))
        flat = np.asarray(pos).ravel()
        if not np.all(np.isfinite(flat)):
            return math.nan
        return float(flat[np.argmax(np.abs(flat))])


def _first_order(amp: float, tau: float, axis: int):
    """amp (1 - exp(-t/tau)) on one axis: the paper's smooth rise."""

    def fn(t):
        z = np.zeros((len(t), 2))
        pos, vel, acc = z.copy(), z.copy(), z.copy()
        ex = np.exp(-np.clip(t, 0, None) / tau)
        pos[:, axis] = amp * (1 - ex)
        vel[:, axis] = amp * ex / tau
        acc[:, axis] = -amp * ex / tau**2
        return pos, vel, acc

    return fn


def _ramp(final: float, ramp_s: float, axis: int):
    """Constant-velocity ramp to `final`, then hold; the corners' impulsive acceleration is left out."""

    def fn(t):
        tt = np.clip(t, 0.0, ramp_s)
        rate = final / ramp_s
        z = np.zeros((len(t), 2))
        pos, vel, acc = z.copy(), z.copy(), z.copy()
        pos[:, axis] = rate * tt
        vel[:, axis] = np.where((t >= 0) & (t < ramp_s), rate, 0.0)
        return pos, vel, acc

    return fn


def _sine(amp: float, freq: float, axis: int):
    w = 2 * math.pi * freq

    def fn(t):
        z = np.zeros((len(t), 2))
        pos, vel, acc = z.copy(), z.copy(), z.copy()
        pos[:, axis] = amp * np.sin(w * t)
        vel[:, axis] = amp * w * np.cos(w * t)
        acc[:, axis] = -amp * w * w * np.sin(w * t)
        return pos, vel, acc

    return fn


def _circle(amp: float, freq: float, tau: float):
    """A cone: radius rises as amp (1 - exp(-t/tau)) while the bend direction turns at freq."""
    w = 2 * math.pi * freq

    def fn(t):
        ex = np.exp(-t / tau)
        r, dr, ddr = amp * (1 - ex), amp * ex / tau, -amp * ex / tau**2
        c, s = np.cos(w * t), np.sin(w * t)
        pos = np.stack([r * c, r * s], axis=1)
        vel = np.stack([dr * c - r * w * s, dr * s + r * w * c], axis=1)
        acc = np.stack(
            [ddr * c - 2 * dr * w * s - r * w * w * c, ddr * s + 2 * dr * w * c - r * w * w * s], axis=1
        )
        return pos, vel, acc

    return fn


# name -> (defaults, builder(params, cfg) -> (fn, duration), description)
def _axis_step(axis: int, sign: float):
    def build(p, cfg):
        return _first_order(sign * math.radians(p["amp_deg"]), p["tau_s"], axis), p["duration_s"]

    return build


def _force_step(p, cfg):
    # The paper's own input mode: a desired force profile through the TMB to theta_b.
    from .model import Beam

    beam = Beam.from_config(cfg)
    theta = float(beam.tmb_angle(p["force_n"]))
    return _first_order(theta, p["tau_s"], 0), p["duration_s"]


STEP = {"amp_deg": 30.0, "tau_s": 0.5, "duration_s": 6.0}
CATALOGUE: dict[str, tuple[dict, Callable, str]] = {
    "ulnar-30": (STEP, _axis_step(0, +1), "ulnar 30 deg (1 - exp(-t/0.5 s)), 6 s: the benchmark"),
    "radial-30": (STEP, _axis_step(0, -1), "radial 30 deg, same shape"),
    "flexion-30": (STEP, _axis_step(1, +1), "flexion 30 deg, same shape"),
    "extension-30": (STEP, _axis_step(1, -1), "extension 30 deg, same shape"),
    "ramp": (
        {"final_rad": 0.6, "ramp_s": 2.0, "duration_s": 6.0},
        lambda p, cfg: (_ramp(p["final_rad"], p["ramp_s"], 0), p["duration_s"]),
        "ulnar ramp 0 -> 0.6 rad in 2 s, then hold",
    ),
    "sine": (
        {"amp_deg": 20.0, "freq_hz": 0.5, "duration_s": 6.0},
        lambda p, cfg: (_sine(math.radians(p["amp_deg"]), p["freq_hz"], 0), p["duration_s"]),
        "ulnar sine, amplitude 20 deg, 0.5 Hz",
    ),
    "circle": (
        {"amp_deg": 20.0, "freq_hz": 0.25, "tau_s": 0.5, "duration_s": 8.0},
        lambda p, cfg: (_circle(math.radians(p["amp_deg"]), p["freq_hz"], p["tau_s"]), p["duration_s"]),
        "both axes: bend of 20 deg whose direction turns at 0.25 Hz",
    ),
    "force-ulnar": (
        {"force_n": 0.3220, "tau_s": 0.5, "duration_s": 6.0},
        _force_step,
        "the paper's input mode: desired force F (1 - exp(-t/0.5)) through the TMB (0.322 N ~ 30 deg)",
    ),
}


def names() -> list[str]:
    return list(CATALOGUE)


def help_text() -> str:
    """Each trajectory with its parameters' defaults, for --trajectory's help."""
    return "; ".join(f"{n} ({', '.join(f'{k}={v:g}' for k, v in d.items())})" for n, (d, _b, _desc) in CATALOGUE.items())


def parse_spec(spec: str) -> tuple[str, dict[str, float]]:
    name, _, rest = spec.partition(":")
    params: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise TrajectorySpecError(f"trajectory parameter {item!r} in {spec!r} is not key=value")
        try:
            x = float(value)
        except ValueError:
            raise TrajectorySpecError(f"trajectory parameter {key}={value!r} in {spec!r} is not a number") from None
        if not math.isfinite(x):
            raise TrajectorySpecError(f"trajectory parameter {key}={value!r} in {spec!r} is not a finite number")
        params[key.strip()] = x
    return name.strip(), params


DURATION_MAX_S = 3600.0  # a trajectory's longest duration (its spec's duration_s, the commands' --duration)

# A 10 ms target stream holds 10 points a period at 10 Hz (and the wrist follows a few Hz):
# faster is aliased, not followed.
FREQ_MAX_HZ = 10.0


def _check_params(name: str, p: dict[str, float]) -> None:
    for key, x in p.items():
        if key.endswith("_s") and key != "duration_s" and x <= 0:
            raise TrajectorySpecError(f"trajectory {name!r}: {key} = {x:g} must be > 0 (a time constant in s)")
        if key == "freq_hz" and not 0 < x <= FREQ_MAX_HZ:
            raise TrajectorySpecError(f"trajectory {name!r}: freq_hz = {x:g} must be in (0, {FREQ_MAX_HZ:g}] Hz "
                                  "(the targets are streamed every 10 ms)")


def get_trajectory(spec: str, cfg: WristConfig, duration_s: float | None = None) -> Trajectory:
    """Build a trajectory from its spec, refusing one that leaves the wrist's angle range."""
    name, params = parse_spec(spec)
    if name not in CATALOGUE:
        raise TrajectorySpecError(f"unknown trajectory {name!r}; known: {', '.join(CATALOGUE)}")
    defaults, build, desc = CATALOGUE[name]
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise TrajectorySpecError(f"trajectory {name!r} has no parameter(s) {', '.join(unknown)}; it takes {', '.join(defaults)}")
    p = {**defaults, **params}
    if duration_s is not None:
        p["duration_s"] = duration_s
    if not (0.0 < p["duration_s"] <= DURATION_MAX_S):
        raise TrajectorySpecError(f"duration {p['duration_s']} s is out of range (0, {DURATION_MAX_S:g}]")
    _check_params(name, p)
    fn, duration = build(p, cfg)
    traj = Trajectory(name=spec, duration_s=float(duration), _fn=fn, description=desc)
    peak = traj.peak_angle()
    if not abs(peak) <= cfg.limits.angle_max_rad + 1e-12:  # (NaN too)
        raise TrajectoryError(
            f"trajectory {spec!r} reaches {math.degrees(peak):+.1f} deg, beyond the wrist's "
            f"+-{cfg.limits.angle_max_deg:g} deg range"
        )
    return traj
