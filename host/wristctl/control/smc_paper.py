"""The paper's sliding mode controller (Sulaiman et al.), as the paper states it.

e = theta - theta_b, sigma = P1 e + P2 theta'; L_f sigma = P1 theta', L_g sigma = P2 / m;
U = -(U_eq + U_sw) = -(m / P2) (P1 theta' + P3 s(sigma)), s = tanh or sgn; U clipped to
+-force_max. The reference's velocity is not used (the paper's surface has theta', not e').
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def sgn(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@dataclass
class SmcPaper:
    p1: float
    p2: float
    p3: float
    inertia: float
    force_max: float
    switching: str = "tanh"
    sigma: float = 0.0

    def update(self, ref: float, ref_vel: float, ref_acc: float, theta: float, omega: float, dt: float) -> float:
        e = theta - ref
        self.sigma = self.p1 * e + self.p2 * omega
        s = math.tanh(self.sigma) if self.switching == "tanh" else sgn(self.sigma)
        u = -(self.inertia / self.p2) * (self.p1 * omega + self.p3 * s)
        return max(-self.force_max, min(self.force_max, u))
