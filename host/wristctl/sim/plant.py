"""The reference plant (double precision): the oracle for sim/'s C++ plant.

Per axis a (0 = ulnar_radial, 1 = flexion_extension), the paper's reduced dynamics

    m_a theta_a'' = u_a + g_a - c theta_a' - s k theta_a - F_c tanh(theta_a' / w_s)

u_a is the generalised "tendon force" of the paper (N): with a tendon at radius r the torque
is r u_a, and m, c, k are the paper's values with that arm absorbed (m = J / r and so on).
s is the stiffness scale (the paper's experiment had softer springs), F_c Coulomb friction.

Payload: a point mass p at the tip. The paper writes its dynamics for a force at the tip
(rho A y'' = F_t with theta = y / L), so a tip load enters through the tip's motion per unit
of angle divided by L: m_add = p |d tip / d theta_a|^2 / L^2 and the gravity force
g_a = p (g_vec . d tip / d theta_a) / L (virtual work); d tip / d theta is
model.kinematics.tip_jacobian (analytic). For small bends |d tip / d theta| = L / 2, so 50 g
adds 12.5 g of effective inertia and up to 0.245 N of load.

Two ways to drive it:
* force mode: u = (u_0, u_1) is applied directly (the reference engine);
* tendon mode: four spool positions (tendon wound in, metres, 0 = pretensioned at rest)
  give tensions T_i = k_t max(0, T_pre / k_t + s_i + dl_i(theta)) through the tendon's
  elasticity; u_0 = sum cos(alpha_i) T_i, u_1 = sum sin(alpha_i) T_i (pull only).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..config import WristConfig
from ..model.kinematics import TENDONS, tendon_length_change, tip_jacobian

TENDON_ORDER = (1, 2, 4, 5)  # motor 1..4 pull tendons 1, 2, 4, 5 (the paper's numbering)
GRAVITY_DEFAULT = (-9.81, 0.0, 0.0)  # towards radial: it opposes ulnar motion


@dataclass(frozen=True)
class PlantOptions:
    stiffness_scale: float = 1.0
    payload_kg: float = 0.0
    gravity_m_s2: tuple[float, float, float] = GRAVITY_DEFAULT
    coulomb_friction_n: float | None = None  # None: the config's value


@dataclass
class Plant:
    cfg: WristConfig
    options: PlantOptions = field(default_factory=PlantOptions)

    def __post_init__(self) -> None:
        d, g, a = self.cfg.dynamics, self.cfg.geometry, self.cfg.actuation
        o = self.options
        if o.stiffness_scale <= 0 or not math.isfinite(o.stiffness_scale):
            raise ValueError(f"stiffness scale {o.stiffness_scale} must be a positive number")
        if o.payload_kg < 0:
            raise ValueError(f"payload {o.payload_kg} kg must not be negative")
        self.m = d.effective_inertia_kg
        self.c = d.damping_n_s_per_rad
        self.k = d.stiffness_n_per_rad * o.stiffness_scale
        self.fc = d.coulomb_friction_n if o.coulomb_friction_n is None else o.coulomb_friction_n
        self.ws = d.friction_smoothing_rad_s
        self.r = g.tendon_radius_m
        self.L = g.section_length_m
        self.n = g.disc_count
        self.kt = a.tendon_stiffness_n_per_m
        self.pre = a.pretension_n
        self.cos = np.array([math.cos(TENDONS[i]) for i in TENDON_ORDER])
        self.sin = np.array([math.sin(TENDONS[i]) for i in TENDON_ORDER])

    # -- payload -----------------------------------------------------------------------
    def inertia_and_gravity(self, tu: float, tf: float) -> tuple[np.ndarray, np.ndarray]:
        p = self.options.payload_kg
        if p == 0.0:
            return np.array([self.m, self.m]), np.zeros(2)
        jac = tip_jacobian(float(tu), float(tf), self.L)
        m_add = p * np.sum(jac * jac, axis=1) / self.L**2
        grav = p * (jac @ np.asarray(self.options.gravity_m_s2)) / self.L
        return self.m + m_add, grav

    # -- tendons -----------------------------------------------------------------------
    def tendon_length_changes(self, tu: float, tf: float) -> np.ndarray:
        return np.array(
            [float(tendon_length_change(tu, tf, i, self.r, self.L, self.n)) for i in TENDON_ORDER]
        )

    def tensions(self, x, spools_m) -> np.ndarray:
        dl = self.tendon_length_changes(x[0], x[1])
        stretch = self.pre / self.kt + np.asarray(spools_m, dtype=float) + dl
        return self.kt * np.maximum(stretch, 0.0)

    def generalised_force(self, tensions) -> np.ndarray:
        t = np.asarray(tensions, dtype=float)
        return np.array([self.cos @ t, self.sin @ t])

    # -- dynamics ----------------------------------------------------------------------
    def derivative(self, x, u) -> np.ndarray:
        tu, tf, wu, wf = x
        m, grav = self.inertia_and_gravity(tu, tf)
        th = np.array([tu, tf])
        w = np.array([wu, wf])
        fric = self.fc * np.tanh(w / self.ws) if self.fc else 0.0
        acc = (np.asarray(u) + grav - self.c * w - self.k * th - fric) / m
        return np.array([wu, wf, acc[0], acc[1]])

    def derivative_tendon(self, x, spools_m) -> np.ndarray:
        return self.derivative(x, self.generalised_force(self.tensions(x, spools_m)))

    def rk4(self, x, u, dt: float, tendon: bool = False) -> np.ndarray:
        f = self.derivative_tendon if tendon else self.derivative
        x = np.asarray(x, dtype=float)
        k1 = f(x, u)
        k2 = f(x + 0.5 * dt * k1, u)
        k3 = f(x + 0.5 * dt * k2, u)
        k4 = f(x + dt * k3, u)
        return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
