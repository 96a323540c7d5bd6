"""This project's default SMC in double precision: the float oracle of the firmware's `smc`.

e = theta - theta_r, e' = theta' - theta_r', z = int e dt, sigma = e' + lam e + ki z,
U = k theta + c theta' + m theta_r'' - m lam e' - m ki e - m eta tanh(sigma / phi), clipped to
+-force_max; z holds while the output saturates in the direction the error drives it, and
|z| <= force_max / (m ki). (U_eq makes sigma' = 0 on the nominal model; U_sw drives sigma
into the boundary layer phi; the integral in the surface removes the offset model error leaves.)
The reference engine's "smc" (wristctl.control.make_controller).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..config import WristConfig


@dataclass
class Smc:
    lam: float
    ki: float
    eta: float
    phi: float
    inertia: float
    stiffness: float
    damping: float
    force_max: float
    z: float = 0.0
    sigma: float = 0.0

    @classmethod
    def from_config(cls, cfg: WristConfig, gains: dict[str, float] | None = None) -> "Smc":
        g = cfg.gains_for("smc", gains)
        d = cfg.dynamics
        return cls(lam=g["lam"], ki=g["ki"], eta=g["eta"], phi=g["phi"], inertia=d.effective_inertia_kg,
                   stiffness=d.stiffness_n_per_rad, damping=d.damping_n_s_per_rad, force_max=cfg.limits.force_max_n)

    @property
    def z_max(self) -> float:
        return min(7.9, self.force_max / (self.inertia * self.ki)) if self.ki > 0 else 0.0

    def update(self, ref: float, ref_vel: float, ref_acc: float, theta: float, omega: float, dt: float) -> float:
        m = self.inertia
        e = theta - ref
        ed = omega - ref_vel
        self.sigma = ed + self.lam * e + self.ki * self.z
        u = (self.stiffness * theta + self.damping * omega + m * ref_acc - m * self.lam * ed - m * self.ki * e
             - m * self.eta * math.tanh(self.sigma / self.phi))
        out = max(-self.force_max, min(self.force_max, u))
        hold = (u > self.force_max and e < 0) or (u < -self.force_max and e > 0)
        if not hold:
            self.z = max(-self.z_max, min(self.z_max, self.z + e * dt))
        return out
