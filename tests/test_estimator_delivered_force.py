"""The estimator predicts with the force the motors deliver, not the one the law commands: at a
fast move's start the spool speed and acceleration limits hold the motors back, the plant gets
less force, and an estimate that assumed the commanded force ran ahead of the wrist until the
next camera sample (firmware/core/controller.cpp, act_delivered). Measured against the simulated
plant's true angle (sim/plant.cpp: tensions from the motors' actual steps), with a camera too slow
to hide it."""
import numpy as np

from wristctl import config, sil, trajectories


def test_estimate_follows_the_plant_while_the_motors_are_limited():
    cfg = config.load_config()
    traj = trajectories.get_trajectory("ulnar-30", cfg)
    # one noise-free sample every 100 ms: between samples the estimate is the model's prediction
    cam = sil.camera_model("realistic", rate_hz=10.0, latency_s=0.0, noise_deg=0.0)
    r = sil.run_firmware(cfg, traj, camera=cam, actuation_delay=sil.mega_actuation_delay())
    start = (r.t >= 0.0) & (r.t < 0.1)
    # the motors were held back there: the plant's force fell well short of the commanded one
    assert np.max(np.abs(r.u[start, 0] - r.info["u_plant"][start, 0])) > 1.0
    # (with the commanded force the estimate ran 7.8e-3 rad ahead at most, 6.2e-3 rms)
    err = r.estimate[:, 0] - r.theta[:, 0]
    print(f"\nestimate's error in the first 0.1 s: {np.max(np.abs(err[start])):.2e} rad at most")
    assert np.max(np.abs(err[start])) < 1.5e-3
    assert np.sqrt(np.mean(err[r.t >= 0.0] ** 2)) < 4e-4
