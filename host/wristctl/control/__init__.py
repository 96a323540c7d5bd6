"""Reference controllers in double precision: the oracles the firmware's fixed point is checked against.

Each controller acts on one axis; `make_controller(name, cfg)` builds one per axis.
"""
from __future__ import annotations

from ..config import WristConfig
from .pid import Pid
from .smc import Smc
from .smc_paper import SmcPaper

CONTROLLERS = {
    "smc-paper": "the paper's SMC: sigma = P1 e + P2 theta', U = -(m/P2)(P1 theta' + P3 tanh(sigma))",
    "smc-sgn": "the paper's SMC with sgn(sigma) in place of tanh",
    "smc": "this project's default SMC: error-derivative surface with an integral, model U_eq, boundary layer",
    "pid": "PID on the angle error, filtered derivative, clamping anti-windup",
    "mpc": "box-constrained MPC on the reduced model with a disturbance estimate (host-only)",
}


def make_controller(name: str, cfg: WristConfig, gains: dict[str, float] | None = None):
    g = cfg.gains_for(name, gains)
    umax = cfg.limits.force_max_n
    m = cfg.dynamics.effective_inertia_kg
    if name in ("smc-paper", "smc-sgn"):
        return SmcPaper(p1=g["p1"], p2=g["p2"], p3=g["p3"], inertia=m, force_max=umax, switching="tanh" if name == "smc-paper" else "sgn")
    if name == "smc":
        return Smc.from_config(cfg, gains)
    if name == "pid":
        return Pid(kp=g["kp"], ki=g["ki"], kd=g["kd"], tf=g["derivative_filter_s"], force_max=umax)
    if name == "mpc":
        from .mpc import Mpc

        d = cfg.dynamics
        return Mpc(inertia=m, stiffness=d.stiffness_n_per_rad, damping=d.damping_n_s_per_rad, force_max=umax,
                   period=g["period_s"], horizon=int(g["horizon"]), q=g["q"], q_v=g["q_v"], rho=g["rho"])
    raise ValueError(f"no reference controller {name!r}; known: {', '.join(CONTROLLERS)}")
