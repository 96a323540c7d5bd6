"""The reference plant's RK4 against scipy's adaptive integrator."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wristctl.sim.plant import Plant, PlantOptions


def _rk4_run(plant, x0, u_of_t, duration, dt, tendon=False):
    x = np.array(x0, dtype=float)
    n = int(round(duration / dt))
    for i in range(n):
        x = plant.rk4(x, u_of_t(i * dt), dt, tendon=tendon)
    return x


def _scipy_run(plant, x0, u_of_t, duration, tendon=False):
    f = plant.derivative_tendon if tendon else plant.derivative
    sol = solve_ivp(lambda t, x: f(x, u_of_t(t)), (0, duration), x0, method="DOP853", rtol=1e-11, atol=1e-13)
    return sol.y[:, -1]


@pytest.mark.parametrize("options", [
    PlantOptions(),
    PlantOptions(stiffness_scale=0.7),
    PlantOptions(payload_kg=0.05),
    PlantOptions(coulomb_friction_n=0.05),
])
def test_force_mode_matches_scipy(cfg, options):
    plant = Plant(cfg, options)
    u = lambda t: np.array([0.3, -0.1])  # noqa: E731  constant input: the ZOH is exact
    x_rk4 = _rk4_run(plant, [0.0, 0.1, 0.0, 0.0], u, 3.0, 1e-4)
    x_ref = _scipy_run(plant, [0.0, 0.1, 0.0, 0.0], u, 3.0)
    assert np.max(np.abs(x_rk4[:2] - x_ref[:2])) < 1e-6


def test_tendon_mode_matches_scipy(cfg):
    plant = Plant(cfg)
    spools = np.array([0.0, 0.0, 0.004, 0.004])  # wind tendons 4 and 5 in by 4 mm: ulnar
    x_rk4 = _rk4_run(plant, [0.0, 0.0, 0.0, 0.0], lambda t: spools, 2.0, 1e-4, tendon=True)
    x_ref = _scipy_run(plant, [0.0, 0.0, 0.0, 0.0], lambda t: spools, 2.0, tendon=True)
    assert np.max(np.abs(x_rk4[:2] - x_ref[:2])) < 1e-6
    assert x_rk4[0] > 0.05 and abs(x_rk4[1]) < 1e-9  # pulls ulnar, not flexion


def test_static_equilibrium_is_the_spring(cfg):
    plant = Plant(cfg)
    x = np.zeros(4)
    for _ in range(20000):
        x = plant.rk4(x, np.array([0.3075, 0.0]), 1e-3)
    assert x[0] == pytest.approx(0.3075 / cfg.dynamics.stiffness_n_per_rad, rel=1e-6)


def test_tendons_pull_only(cfg):
    plant = Plant(cfg)
    t = plant.tensions(np.zeros(4), [-0.01, 0.0, 0.0, 0.0])  # paid out far past the pretension
    assert t[0] == 0.0 and t[1] == pytest.approx(cfg.actuation.pretension_n)
    rest = plant.generalised_force(plant.tensions(np.zeros(4), np.zeros(4)))
    assert np.allclose(rest, 0.0, atol=1e-12)  # pretension alone moves nothing


def test_payload_gravity_opposes_ulnar(cfg):
    plant = Plant(cfg, PlantOptions(payload_kg=0.05))
    m, g = plant.inertia_and_gravity(0.3, 0.0)
    assert g[0] < 0 and abs(g[1]) < 1e-12 and m[0] > cfg.dynamics.effective_inertia_kg


def test_bad_options_refused(cfg):
    with pytest.raises(ValueError, match="stiffness"):
        Plant(cfg, PlantOptions(stiffness_scale=0.0))
    with pytest.raises(ValueError, match="payload"):
        Plant(cfg, PlantOptions(payload_kg=-1))
