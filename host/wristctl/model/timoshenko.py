"""Quasi-static Timoshenko cantilever: bending plus shear, and the TMB map force <-> angle.

x is measured from the free end (as in the paper), the clamp is at x = L.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import WristConfig


@dataclass(frozen=True)
class Beam:
    length_m: float
    ei_n_m2: float  # bending stiffness E I
    kag_n: float  # shear stiffness K A G

    @classmethod
    def from_config(cls, cfg: WristConfig) -> "Beam":
        g, m = cfg.geometry, cfg.material
        return cls(
            length_m=g.section_length_m,
            ei_n_m2=m.youngs_modulus_pa * g.second_moment_m4,
            kag_n=m.shear_coefficient * g.area_m2 * m.shear_modulus_pa,
        )

    def deflection(self, x, force_n):
        """y(x) = F(L-x)/(KAG) - F x (L^2 - x^2/3)/(2EI) + F L^3/(3EI); y(L) = 0 at the clamp."""
        L, EI, KAG = self.length_m, self.ei_n_m2, self.kag_n
        x = np.asarray(x, dtype=float)
        return force_n * (L - x) / KAG - force_n * x * (L**2 - x**2 / 3.0) / (2.0 * EI) + force_n * L**3 / (3.0 * EI)

    def tip_deflection_force(self, force_n):
        """Tip deflection under a tip force: bending F L^3/(3EI) plus shear F L/(KAG)."""
        return self.tip_bending_share(force_n) + self.tip_shear_share(force_n)

    def tip_bending_share(self, force_n):
        return force_n * self.length_m**3 / (3.0 * self.ei_n_m2)

    def tip_shear_share(self, force_n):
        return force_n * self.length_m / self.kag_n

    @property
    def compliance_rad_per_n(self) -> float:
        """d theta_b / d F of the TMB map (it is linear)."""
        return self.tip_deflection_force(1.0) / self.length_m

    def tmb_angle(self, force_n):
        """The TMB output: desired bending angle theta_b = y_des / L for a desired force."""
        return np.asarray(force_n, dtype=float) * self.compliance_rad_per_n

    def tmb_force(self, theta_rad):
        """Inverse TMB: the force whose tip deflection bends the section by theta."""
        return np.asarray(theta_rad, dtype=float) / self.compliance_rad_per_n
