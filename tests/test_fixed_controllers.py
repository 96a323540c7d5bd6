"""The firmware's control laws (fixed point) against the float oracles, and their limits."""
import math

import numpy as np
import pytest

from wristctl import sil
from wristctl.config import load_config
from wristctl.control import make_controller
from wristctl.firmware import tables as fwt
from wristctl.control.smc import Smc

CFG = load_config()
L = sil.lib()
FMAX = CFG.limits.force_max_n
LIM = CFG.limits.angle_max_rad


class Law:
    def __init__(self, name):
        self.params = np.ascontiguousarray(fwt.derive(CFG, name).params_array(), dtype=np.int32)
        self.h = L.wr_law_new(fwt.CONTROLLER_IDS[name], sil.ptr(self.params))
        self.inp = np.zeros(5, dtype=np.int32)
        self.out = np.zeros(3, dtype=np.int32)

    def __del__(self):
        L.wr_law_free(self.h)

    def step(self, ref, vel, acc, theta, omega):
        self.inp[:] = [round(ref * 2**28), round(vel * 2**24), round(acc * 2**20), round(theta * 2**28), round(omega * 2**24)]
        L.wr_law_step(self.h, sil.ptr(self.inp), sil.ptr(self.out))
        return self.out[0] / 2**24, self.out[1] / 2**20, bool(self.out[2])

    def step_raw(self, raw):
        self.inp[:] = raw
        L.wr_law_step(self.h, sil.ptr(self.inp), sil.ptr(self.out))
        return int(self.out[0]), int(self.out[1])


def _states(n, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-LIM, LIM, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n),
                            rng.uniform(-LIM, LIM, n), rng.uniform(-3, 3, n)])


@pytest.mark.parametrize("name", ["smc-paper", "smc-sgn"])
def test_paper_laws_match_the_oracle(name):
    fx, fl = Law(name), make_controller(name, CFG)
    worst = 0.0
    for ref, vel, acc, th, om in _states(3000, 1):
        u, s, _ = fx.step(ref, vel, acc, th, om)
        uf = fl.update(ref, vel, acc, th, om, 1e-3)
        assert s == pytest.approx(fl.sigma, abs=2e-5)
        if name == "smc-sgn" and abs(fl.sigma) < 1e-4:
            continue
        worst = max(worst, abs(u - uf))
    assert worst <= 1e-3, worst


def _smc_against_its_oracle(n: int, seed: int, amp: float, freq: float, rate_amp: float) -> dict:
    """The default law and its float oracle over a run of ulnar-30's reference with an error of
    amp sin(freq t) (rate_amp cos(freq t)) plus noise: per tick |du|, |dsigma|, the clip flag and
    the errors e, e'."""
    fx, fl = Law("smc"), Smc.from_config(CFG)
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    ref, vel, acc = 0.5 * (1 - np.exp(-t / 0.5)), 0.5 / 0.5 * np.exp(-t / 0.5), -0.5 / 0.25 * np.exp(-t / 0.5)
    th = ref + amp * np.sin(freq * t) + rng.normal(0, 1e-3, n)
    om = vel + rate_amp * np.cos(freq * t) + rng.normal(0, 1e-2, n)
    du, ds, clipped = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    for i in range(n):
        u, s, clipped[i] = fx.step(ref[i], vel[i], acc[i], th[i], om[i])
        uf = fl.update(ref[i], vel[i], acc[i], th[i], om[i], 1e-3)
        du[i], ds[i] = abs(u - uf), abs(s - fl.sigma)
    return {"du": du, "ds": ds, "clipped": clipped, "e": th - ref, "ed": om - vel}


def test_default_smc_matches_its_oracle_over_a_run():
    r = _smc_against_its_oracle(4000, 2, 0.01, 7.0, 0.07)
    assert r["du"].max() <= 2e-3 and r["ds"].max() <= 2e-4, (r["du"].max(), r["ds"].max())


def test_default_smc_with_large_errors_stays_within_its_coarse_scale():
    """Beyond 0.031 rad and 0.49 rad/s of error the law takes e, e' at its coarse scale (2^-12 rad,
    2^-8 rad/s; control.cpp, two_scale16): the sigma error is then of the order of the half-LSBs,
    lam 1.2e-4 + 2e-3 = 5.7e-3 (7.3e-3 measured here, with the other terms' rounding), the force's
    that times m eta plus the error terms' share (7.1e-3 N measured) on the ticks it is not clipped:
    0.1 % of force_max."""
    r = _smc_against_its_oracle(3000, 3, 0.2, 3.0, 2.0)
    coarse = (np.abs(r["e"]) > 0.031) | (np.abs(r["ed"]) > 0.49)
    assert coarse.mean() > 0.5  # (the run is mostly on the coarse scale)
    du = r["du"][~r["clipped"]].max()
    assert du <= 1.5e-2 and r["ds"].max() <= 1e-2, (du, r["ds"].max())


def test_pid_matches_its_oracle_over_a_run():
    fx, fl = Law("pid"), make_controller("pid", CFG)
    t = np.arange(3000) * 1e-3
    th = 0.4 * (1 - np.exp(-t / 0.3))
    worst = 0.0
    for i in range(len(t)):
        u, _, _ = fx.step(0.5, 0.0, 0.0, th[i], 0.0)
        uf = fl.update(0.5, 0.0, 0.0, th[i], 0.0, 1e-3)
        worst = max(worst, abs(u - uf))
    assert worst <= 2e-3, worst


@pytest.mark.parametrize("name", list(fwt.CONTROLLER_IDS))
def test_saturation_at_the_range_and_force_limits(name):
    fx = Law(name)
    cases = [(LIM, -LIM, -10.0), (-LIM, LIM, 10.0)]
    if name in ("smc", "pid"):  # the paper's law is bounded by m P3/P2 at rest, the others are not
        cases += [(LIM, -LIM, 0.0), (-LIM, LIM, 0.0)]
    for ref, th, om in cases:
        for _ in range(50):
            u, _, sat = fx.step(ref, 0.0, 0.0, th, om)
        assert abs(u) == pytest.approx(FMAX, abs=1e-6) and sat


@pytest.mark.parametrize("name", list(fwt.CONTROLLER_IDS))
def test_no_overflow_on_extreme_raw_inputs(name):
    fx = Law(name)
    lim = int(FMAX * 2**24)
    rng = np.random.default_rng(4)
    for _ in range(2000):
        raw = rng.choice([-(2**31), 2**31 - 1, 0, 1, -1], size=5)
        u, _ = fx.step_raw(raw.astype(np.int32))
        assert -lim <= u <= lim


def test_no_windup_in_the_smc_integral():
    fx = Law("smc")
    for _ in range(5000):  # saturated for 5 s, far below the reference
        u, _, sat = fx.step(LIM, 0.0, 0.0, -LIM, 0.0)
        assert sat
    # once at the reference, the output leaves saturation at once (no stored integral to unwind)
    u, _, sat = fx.step(0.3, 0.0, 0.0, 0.3, 0.0)
    assert not sat and abs(u) < 1.0
