"""PID with a first-order filtered derivative (on the measurement, so no kick on a reference
step) and clamping anti-windup: the integrator only moves when the output is not saturated in
the direction the error pushes it."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Pid:
    kp: float
    ki: float
    kd: float
    tf: float
    force_max: float
    integral: float = 0.0
    d_state: float = 0.0
    prev_theta: float | None = None
    sigma: float = 0.0  # the error, reported like an SMC's sliding variable

    def update(self, ref: float, ref_vel: float, ref_acc: float, theta: float, omega: float, dt: float) -> float:
        e = ref - theta
        self.sigma = e
        if self.prev_theta is None:
            self.prev_theta = theta
        raw_d = -(theta - self.prev_theta) / dt
        self.prev_theta = theta
        a = dt / (self.tf + dt)
        self.d_state += a * (raw_d - self.d_state)
        u_unsat = self.kp * e + self.ki * self.integral + self.kd * self.d_state
        u = max(-self.force_max, min(self.force_max, u_unsat))
        if u == u_unsat or (u_unsat > 0) != (e > 0):
            self.integral += e * dt
        return u
