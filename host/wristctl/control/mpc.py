"""Model predictive control on the paper's reduced model (host-only: see below).

Per axis: m theta'' = u + d - c theta' - k theta, discretised exactly (zero-order hold) at the
MPC period. Every period it solves the box-constrained QP

    min  sum_j q (theta_j - r_j)^2 + q_v (theta'_j - r'_j)^2 + rho (u_j - u_ff,j)^2
    s.t. |u_j| <= force_max,   j = 1 .. N

with u_ff = m r'' + c r' + k r - d (the force that would hold the reference), by projected
gradient descent, warm-started from the previous solution. d is an input disturbance
estimated from the one-step prediction error of the rate (offset-free MPC), which is what
removes the steady-state error under a model mismatch (softer springs, payload).

Host-only: 40 decision variables and 30 gradient iterations are ~50,000 multiply-adds per
solve; at 100 Hz that is beyond an ATmega2560's budget next to the 1 kHz loop, so this
controller runs in the reference engine and is marked host-only in `wristctl compare`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm


@dataclass
class Mpc:
    inertia: float
    stiffness: float
    damping: float
    force_max: float
    period: float = 0.01
    horizon: int = 40
    q: float = 1.0e4
    q_v: float = 10.0
    rho: float = 1.0
    disturbance_gain: float = 0.2
    iterations: int = 30
    sigma: float = 0.0
    _u_plan: np.ndarray | None = field(default=None, repr=False)
    _since: float = 0.0
    _u: float = 0.0
    _d: float = 0.0
    _pred_omega: float | None = None

    def __post_init__(self) -> None:
        m, k, c, h, n = self.inertia, self.stiffness, self.damping, self.period, self.horizon
        a = np.array([[0.0, 1.0], [-k / m, -c / m]])
        b = np.array([[0.0], [1.0 / m]])
        big = expm(np.block([[a, b], [np.zeros((1, 3))]]) * h)
        self.ad, self.bd = big[:2, :2], big[:2, 2:]
        phi = np.zeros((2 * n, 2))
        gam = np.zeros((2 * n, n))
        p = np.eye(2)
        for i in range(n):
            p = self.ad @ p
            phi[2 * i:2 * i + 2] = p
            for j in range(i + 1):
                gam[2 * i:2 * i + 2, j] = (np.linalg.matrix_power(self.ad, i - j) @ self.bd).ravel()
        self.phi, self.gam = phi, gam
        self.qbar = np.tile([self.q, self.q_v], n)
        self.hess = gam.T @ (self.qbar[:, None] * gam) + self.rho * np.eye(n)
        self.step = 1.0 / float(np.max(np.linalg.eigvalsh(self.hess)))

    def _solve(self, x0: np.ndarray, ref_fn) -> np.ndarray:
        n, h = self.horizon, self.period
        r, rv, ra = ref_fn(np.arange(1, n + 1) * h)
        xref = np.column_stack([r, rv]).ravel()
        u_ff = self.inertia * ra + self.damping * rv + self.stiffness * r - self._d
        free = self.phi @ x0 + self.gam @ np.full(n, self._d)
        f = self.gam.T @ (self.qbar * (free - xref)) - self.rho * u_ff
        u = np.clip(self._u_plan if self._u_plan is not None else u_ff, -self.force_max, self.force_max)
        for _ in range(self.iterations):
            u = np.clip(u - self.step * (self.hess @ u + f), -self.force_max, self.force_max)
        return u

    def update(self, ref: float, ref_vel: float, ref_acc: float, theta: float, omega: float, dt: float,
               preview=None) -> float:
        """preview(t_ahead array) -> (r, r', r'') over the horizon; without it the reference is
        extrapolated with its current rate and acceleration."""
        self._since += dt
        if self._pred_omega is not None and self._since + 1e-12 >= self.period:
            self._d += self.disturbance_gain * self.inertia * (omega - self._pred_omega) / self.period
        if self._u_plan is None or self._since + 1e-12 >= self.period:
            self._since = 0.0
            if preview is None:
                def preview(ta):
                    return ref + ref_vel * ta + 0.5 * ref_acc * ta**2, ref_vel + ref_acc * ta, np.full_like(ta, ref_acc)
            x0 = np.array([theta, omega])
            plan = self._solve(x0, preview)
            self._u = float(plan[0])
            self._u_plan = np.append(plan[1:], plan[-1])
            self._pred_omega = float((self.ad @ x0 + self.bd.ravel() * (self._u + self._d))[1])
        self.sigma = theta - ref
        return self._u
