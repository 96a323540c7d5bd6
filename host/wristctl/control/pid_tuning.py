"""How the PID row was tuned: Nelder-Mead on the reference engine, from the same start for
every run, minimising RMSE + w * chattering on one trajectory (the SMC's PSO objective).

    python -m wristctl.control.pid_tuning            # prints the gains as JSON
"""
from __future__ import annotations

import json
import math

import numpy as np
from scipy.optimize import minimize

from .. import metrics
from ..config import WristConfig, load_config
from ..sim.engine import run_reference
from ..trajectories import get_trajectory


def cost(cfg: WristConfig, gains: dict[str, float], trajectory: str = "ulnar-30", chatter_weight: float = 1e-4) -> float:
    traj = get_trajectory(trajectory, cfg)
    try:
        r = run_reference(cfg, traj, "pid", gains)
    except FloatingPointError:
        return math.inf
    m = metrics.compute(r.t, r.theta, r.ref, r.u)
    return m["rmse_rad"] + chatter_weight * m["chattering"]


def tune(cfg: WristConfig, start=(10.0, 1.0, 1.0), trajectory: str = "ulnar-30", maxiter: int = 120) -> dict[str, float]:
    def f(logk):
        kp, ki, kd = np.exp(logk)
        return cost(cfg, {"kp": kp, "ki": ki, "kd": kd}, trajectory)

    res = minimize(f, np.log(start), method="Nelder-Mead", options={"maxiter": maxiter, "xatol": 1e-3, "fatol": 1e-6})
    kp, ki, kd = np.exp(res.x)
    return {"kp": float(kp), "ki": float(ki), "kd": float(kd), "cost": float(res.fun), "evaluations": int(res.nfev)}


if __name__ == "__main__":
    print(json.dumps(tune(load_config())))
