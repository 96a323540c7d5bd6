"""The float reference controllers: the paper's law by hand, PID anti-windup, MPC."""
import math

import numpy as np
import pytest

from wristctl.control import make_controller
from wristctl.metrics import compute
from wristctl.sim.engine import run_reference
from wristctl.sim.plant import PlantOptions
from wristctl.trajectories import get_trajectory


def test_paper_smc_is_the_worked_out_law(cfg):
    c = make_controller("smc-paper", cfg)
    theta, omega, ref = 0.2, 0.5, 0.3
    u = c.update(ref, 0.0, 0.0, theta, omega, 1e-3)
    m = cfg.dynamics.effective_inertia_kg
    sigma = 50 * (theta - ref) + 1 * omega
    assert c.sigma == pytest.approx(sigma)
    assert u == pytest.approx(-(m / 1.0) * (50 * omega + 40 * math.tanh(sigma)))
    s = make_controller("smc-sgn", cfg)
    assert s.update(ref, 0, 0, theta, omega, 1e-3) == pytest.approx(-m * (50 * omega + 40 * -1.0))


def test_paper_smc_offset_is_the_closed_form(cfg):
    # P3 tanh(P1 e) = k theta P2 / m at rest (PAPER.md)
    r = run_reference(cfg, get_trajectory("ulnar-30:duration_s=10", cfg), "smc-paper")
    theta = r.theta[-1, 0]
    d = cfg.dynamics
    e = math.atanh(d.stiffness_n_per_rad * theta / (d.effective_inertia_kg * 40.0)) / 50.0
    assert r.ref[-1, 0] - theta == pytest.approx(e, rel=1e-3)


def test_outputs_are_clipped(cfg):
    for name in ("smc-paper", "smc-sgn", "pid", "mpc"):
        c = make_controller(name, cfg, {"p3": 1e4} if name.startswith("smc") else None)
        u = c.update(0.8, 0.0, 0.0, -0.8, 0.0, 1e-3)
        assert abs(u) <= cfg.limits.force_max_n + 1e-12, name


def test_pid_integrator_does_not_wind_up(cfg):
    c = make_controller("pid", cfg, {"kp": 1.0, "ki": 100.0, "kd": 0.0})
    for _ in range(5000):  # a large error held for 5 s while saturated
        c.update(10.0, 0, 0, 0.0, 0.0, 1e-3)
    assert c.ki * c.integral <= cfg.limits.force_max_n + 1.0  # not 100 * 50 = 5000
    u = c.update(0.0, 0, 0, 0.5, 0.0, 1e-3)  # the error reverses: the output follows at once
    assert u < 0.5 * cfg.limits.force_max_n


def test_mpc_is_offset_free_under_softer_springs(cfg):
    r = run_reference(cfg, get_trajectory("ulnar-30", cfg), "mpc", None, PlantOptions(stiffness_scale=0.7))
    m = compute(r.t, r.theta, r.ref, r.u)
    assert m["steady_state_error_rad"] < 1e-4 and m["rmse_rad"] < 5e-3
