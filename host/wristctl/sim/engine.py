"""The reference engine: float controllers driving the reference plant in lockstep.

Control at 1 kHz (zero-order hold), the plant integrated by RK4 `substeps` times per tick.
The controller sees the true angle and rate (an ideal camera); the firmware engine, which
sees camera samples through its estimator, lives in wristctl.sil.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import WristConfig
from ..control import make_controller
from ..trajectories import Trajectory
from .plant import Plant, PlantOptions


@dataclass
class RunResult:
    """Time series of one run; arrays have one row per control tick."""

    t: np.ndarray
    ref: np.ndarray  # (N, 2) rad
    theta: np.ndarray  # (N, 2) true output angle, rad
    omega: np.ndarray  # (N, 2) rad/s
    u: np.ndarray  # (N, 2) control force, N
    sigma: np.ndarray  # (N, 2)
    measured: np.ndarray | None = None  # (N, 2) what the camera delivered (NaN: no sample)
    estimate: np.ndarray | None = None  # (N, 2) the firmware's estimate
    tensions: np.ndarray | None = None  # (N, 4) N
    motor_steps: np.ndarray | None = None  # (N, 4)
    info: dict = field(default_factory=dict)

    def columns(self) -> dict[str, np.ndarray]:
        """Flat named columns for the CSV (axis suffixes _u ulnar, _f flexion)."""
        cols = {"t_s": self.t}
        for base, unit, arr in (
            ("ref", "rad", self.ref),
            ("theta", "rad", self.theta),
            ("omega", "rad_s", self.omega),
            ("u", "n", self.u),
            ("sigma", "", self.sigma),
            ("measured", "rad", self.measured),
            ("estimate", "rad", self.estimate),
        ):
            if arr is not None:
                for k, axis in enumerate("uf"):
                    cols[f"{base}_{axis}" + (f"_{unit}" if unit else "")] = arr[:, k]
        for base, unit, arr in (("tension", "_n", self.tensions), ("motor", "_steps", self.motor_steps)):
            if arr is not None:
                for k, tendon in enumerate((1, 2, 4, 5)):
                    cols[f"{base}{tendon}{unit}"] = arr[:, k]
        return cols


def run_reference(
    cfg: WristConfig,
    traj: Trajectory,
    controller: str = "smc-paper",
    gains: dict[str, float] | None = None,
    plant_options: PlantOptions | None = None,
    dt: float = 1e-3,
    substeps: int = 10,
) -> RunResult:
    plant = Plant(cfg, plant_options or PlantOptions())
    ctrls = [make_controller(controller, cfg, gains) for _ in range(2)]
    n = int(round(traj.duration_s / dt)) + 1
    t = np.arange(n) * dt
    ref, ref_vel, ref_acc = traj.evaluate(t)
    theta = np.zeros((n, 2))
    omega = np.zeros((n, 2))
    u = np.zeros((n, 2))
    sigma = np.zeros((n, 2))
    x = np.zeros(4)
    h = dt / substeps
    for i in range(n):
        theta[i], omega[i] = x[:2], x[2:]
        for a in range(2):
            u[i, a] = ctrls[a].update(float(ref[i, a]), float(ref_vel[i, a]), float(ref_acc[i, a]), float(x[a]), float(x[2 + a]), dt)
            sigma[i, a] = ctrls[a].sigma
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"the plant diverged at t = {t[i]:.3f} s")
        for _ in range(substeps):
            x = plant.rk4(x, u[i], h)
    return RunResult(t=t, ref=ref, theta=theta, omega=omega, u=u, sigma=sigma,
                     info={"engine": "reference", "controller": controller, "dt_s": dt, "substeps": substeps})
