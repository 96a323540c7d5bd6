"""The C++ plant (sim/) against the Python reference plant (the oracle), same equations."""
import ctypes

import numpy as np
import pytest

from wristctl import sil
from wristctl.config import load_config
from wristctl.sim.plant import Plant, PlantOptions

CFG = load_config()
L = sil.lib()
OPTIONS = [PlantOptions(), PlantOptions(stiffness_scale=0.7), PlantOptions(payload_kg=0.05, coulomb_friction_n=0.02)]


def _arr(*v):
    return np.ascontiguousarray(np.array(v, dtype=float))


@pytest.mark.parametrize("opt", OPTIONS)
def test_plant_matches_the_oracle(opt):
    py = Plant(CFG, opt)
    c = sil.plant_struct(CFG, opt)
    rng = np.random.default_rng(5)
    lim = CFG.limits.angle_max_rad
    out4, out2 = np.zeros(4), np.zeros(2)
    for _ in range(300):
        x = _arr(*rng.uniform(-lim, lim, 2), *rng.uniform(-3, 3, 2))
        u = _arr(*rng.uniform(-5, 5, 2))
        sp = _arr(*rng.uniform(-3e-3, 3e-3, 4))
        L.wr_plant_dl(ctypes.byref(c), x[0], x[1], sil.ptr(out4))
        assert np.allclose(out4, py.tendon_length_changes(x[0], x[1]), rtol=0, atol=1e-15)
        L.wr_plant_tensions(ctypes.byref(c), sil.ptr(x), sil.ptr(sp), sil.ptr(out4))
        assert np.allclose(out4, py.tensions(x, sp), rtol=1e-12, atol=1e-11)
        dx = np.zeros(4)
        L.wr_plant_derivative(ctypes.byref(c), sil.ptr(x), sil.ptr(u), sil.ptr(dx))
        tol = 1e-7 if opt.payload_kg else 1e-10  # finite-difference vs analytic tip Jacobian
        assert np.allclose(dx, py.derivative(x, u), rtol=tol, atol=1e-9)
        L.wr_plant_derivative_tendon(ctypes.byref(c), sil.ptr(x), sil.ptr(sp), sil.ptr(dx))
        assert np.allclose(dx, py.derivative_tendon(x, sp), rtol=tol, atol=1e-9)


def test_rk4_runs_agree():
    py = Plant(CFG, PlantOptions(stiffness_scale=0.8))
    c = sil.plant_struct(CFG, PlantOptions(stiffness_scale=0.8))
    xc = _arr(0.0, 0.0, 0.0, 0.0)
    xp = xc.copy()
    sp = _arr(-1e-3, -1e-3, 2e-3, 2e-3)  # wind in the ulnar tendons
    for _ in range(2000):
        L.wr_plant_rk4(ctypes.byref(c), sil.ptr(xc), sil.ptr(sp), 1e-4, 1)
        xp = py.rk4(xp, sp, 1e-4, tendon=True)
    assert xp[0] > 0.05
    assert np.allclose(xc, xp, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("opt", OPTIONS)
def test_one_axis_step_is_the_two_axis_step_restricted(opt):
    """The SIL's one-axis RK4 (its own grouping of the sums, tautness checked once per step)
    against the general RK4 with the flexion at rest and paired spools: taut and slack tendons,
    small and large bends."""
    f = L.wr_plant_rk4_axis0
    f.argtypes = [ctypes.POINTER(sil._Plant), ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double]
    f.restype = None
    c = sil.plant_struct(CFG, opt)
    rng = np.random.default_rng(11)
    worst = 0.0
    for i in range(3000):
        th = rng.uniform(-0.2, 0.2) if i % 3 == 0 else rng.uniform(-1.4, 1.4)
        x1 = _arr(th, 0.0, rng.uniform(-5, 5), 0.0)
        x2 = x1.copy()
        s01, s23 = rng.uniform(-3e-3, 3e-3, 2)
        sp = _arr(s01, s01, s23, s23)
        f(ctypes.byref(c), sil.ptr(x1), sil.ptr(sp), 1e-3)
        L.wr_plant_rk4(ctypes.byref(c), sil.ptr(x2), sil.ptr(sp), 1e-3, 1)
        worst = max(worst, abs(x1[0] - x2[0]) + abs(x1[2] - x2[2]) * 1e-3)
        assert x1[1] == 0.0 and x1[3] == 0.0
    tol = 1e-9 if opt.payload_kg else 1e-13  # with payload: finite-difference Jacobian per path
    assert worst <= tol, worst
