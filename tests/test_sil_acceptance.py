"""Issue 3's acceptance figures in the firmware engine (SIL), plus the estimator under latency and noise."""
import numpy as np
import pytest

from wristctl import metrics, sil
from wristctl.config import load_config
from wristctl.sim.engine import run_reference
from wristctl.sim.plant import PlantOptions
from wristctl.trajectories import get_trajectory

CFG = load_config()
TRAJ = get_trajectory("ulnar-30", CFG)


def M(r):
    return metrics.compute(r.t, r.theta, r.ref, r.u)


@pytest.fixture(scope="module")
def paper_runs():
    return {
        "ref": run_reference(CFG, TRAJ, "smc-paper"),
        "ideal": sil.run_firmware(CFG, TRAJ, "smc-paper", camera="ideal"),
        "realistic": sil.run_firmware(CFG, TRAJ, "smc-paper", camera="realistic"),
    }


def test_firmware_paper_smc_matches_the_reference(paper_runs):
    ref, fw = paper_runs["ref"], paper_runs["ideal"]
    assert np.max(np.abs(fw.theta - ref.theta)) <= 1e-3
    mr, mf = M(ref), M(fw)
    for k in ("rmse_rad", "settling_time_s", "steady_state_error_rad"):
        assert mf[k] == pytest.approx(mr[k], rel=0.05), k
    # the firmware result is filled in completely
    assert fw.measured is not None and fw.estimate is not None and fw.tensions.shape == (len(fw.t), 4)
    assert np.all(fw.tensions >= 0.0) and np.any(fw.motor_steps != 0)


def test_default_smc_ideal_camera(paper_runs):
    m = M(sil.run_firmware(CFG, TRAJ, "smc", camera="ideal"))
    assert m["rmse_rad"] <= 2e-3 and m["steady_state_error_rad"] <= 1e-3 and m["settling_time_s"] <= 2.1, m


@pytest.mark.parametrize("seed", [1, 2])
def test_default_smc_realistic_camera(paper_runs, seed):
    cam = sil.camera_model("realistic", seed=seed)
    m = M(sil.run_firmware(CFG, TRAJ, "smc", camera=cam))
    assert m["rmse_rad"] <= 5e-3 and m["steady_state_error_rad"] <= 2e-3, m
    mp = M(sil.run_firmware(CFG, TRAJ, "smc-paper", camera=cam))
    assert m["chattering"] <= mp["chattering"], (m["chattering"], mp["chattering"])


@pytest.mark.parametrize("camera", ["ideal", "realistic"])
def test_default_smc_softer_springs(camera):
    r = sil.run_firmware(CFG, TRAJ, "smc", camera=camera, plant_options=PlantOptions(stiffness_scale=0.7))
    assert M(r)["steady_state_error_rad"] <= 3e-3


def test_forces_and_tensions_stay_in_their_limits():
    traj = get_trajectory("circle:amp_deg=45", CFG)  # both axes, near the range
    for ctrl in ("smc", "smc-sgn", "pid"):
        r = sil.run_firmware(CFG, traj, ctrl, camera="ideal")
        assert np.all(np.isfinite(r.theta))
        assert np.max(np.abs(r.u)) <= CFG.limits.force_max_n + 1e-9
        cmd = r.info["tensions_cmd"]
        assert np.min(cmd) >= CFG.actuation.min_tension_n - 1e-6 and np.max(cmd) <= CFG.limits.tension_max_n + 1e-6


def test_speed_and_acceleration_limits_of_the_motors():
    r = sil.run_firmware(CFG, TRAJ, "smc-sgn", camera="ideal")  # the most demanding law
    spm, dt = CFG.actuation.steps_per_m, 1e-3
    v = np.diff(r.motor_steps, axis=0)
    vmax = CFG.limits.tendon_speed_max_m_s * spm * dt
    amax = CFG.limits.tendon_accel_max_m_s2 * spm * dt * dt
    assert np.max(np.abs(v)) <= vmax + 1.0  # + rounding to whole steps
    assert np.max(np.abs(np.diff(v, axis=0))) <= amax + 2.0


@pytest.mark.parametrize("rate,latency", [(30, 0.010), (60, 0.030), (120, 0.060), (30, 0.060)])
def test_estimator_converges_under_latency_and_noise(rate, latency):
    cam = sil.CameraModel(rate_hz=rate, latency_s=latency, noise_deg=0.1, seed=7)
    r = sil.run_firmware(CFG, TRAJ, "smc", camera=cam)
    err = np.abs(r.estimate[:, 0] - r.theta[:, 0])
    late = r.t >= 3.0
    assert np.sqrt(np.mean(err[late] ** 2)) <= 2e-3  # about the 1.75e-3 rad camera noise of one sample
    assert np.max(err[late]) <= 6e-3
    delivered = ~np.isnan(r.measured[:, 0])
    assert abs(delivered.sum() - rate * (TRAJ.duration_s - latency)) <= 2


def test_estimator_from_a_wrong_start_converges():
    """A unit test of the fixed-point observer: the true model driven by a known force, seen by
    a 60 Hz camera with 30 ms latency and noise, the estimate starting 0.1 rad off."""
    from wristctl.firmware import tables as fwt
    from wristctl.sim.plant import Plant

    L = sil.lib()
    params = np.ascontiguousarray(fwt.derive(CFG, "smc", camera_rate_hz=60).params_array(), dtype=np.int32)
    h = L.wr_est_new(sil.ptr(params))
    plant = Plant(CFG)
    rng = np.random.default_rng(1)
    x = np.array([0.1, 0.0, 0.0, 0.0])
    history, st, errs = [], np.zeros(2, dtype=np.int32), []
    for k in range(3000):
        u = 0.3 + 0.1 * np.sin(2 * np.pi * 0.5 * k * 1e-3)
        history.append(x[0])
        if k % 17 == 0 and k >= 30:  # 60 Hz, 30 ms old
            y = history[k - 30] + rng.normal(0, np.radians(0.1))
            assert L.wr_est_correct(h, int(round(y * 2**28)), 30000) == 1
        L.wr_est_state(h, sil.ptr(st))
        errs.append(abs(st[0] / 2**28 - x[0]))
        x = plant.rk4(x, [u, 0.0], 1e-3)
        L.wr_est_predict(h, int(round(u * 2**24)))
    L.wr_est_free(h)
    errs = np.array(errs)
    late = errs[2000:]
    assert errs[0] > 0.09 and np.max(late) <= 4e-3 and np.sqrt(np.mean(late**2)) <= 1.5e-3


def test_bench_sil_reports_a_realtime_factor():
    b = sil.bench_sil(simulated_s=2.0, repeats=1)
    assert b["realtime_factor"] > 0 and b["axes"] == 1 and b["ticks"] == 2001


def test_a_wrist_with_ten_times_stiffer_springs_fits_the_firmware_and_tracks_as_the_default_one():
    # (k dt/m in K<20> once refused k above 1.37 N/rad; the prediction now takes the law's model
    # term, s_k in K<12>: up to 8 N/rad). The law cancels k theta: the same tracking as at 0.615.
    stiff = CFG.with_overrides(dynamics={"stiffness_n_per_rad": 6.0})
    mf = M(sil.run_firmware(stiff, get_trajectory("ulnar-30", stiff), "smc", camera="ideal"))
    m0 = M(sil.run_firmware(CFG, TRAJ, "smc", camera="ideal"))
    assert mf["rmse_rad"] == pytest.approx(m0["rmse_rad"], rel=0.05)
    assert mf["settling_time_s"] == pytest.approx(m0["settling_time_s"], rel=0.05)
    assert mf["steady_state_error_rad"] < np.radians(0.01)
