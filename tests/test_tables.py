"""The generated firmware tables: header == config (hash), table errors against the double model."""
import json
import math

import numpy as np
import pytest

from wristctl import sil
from wristctl.config import ConfigError, load_config
from wristctl.firmware import tables as fwt
from wristctl.model import Beam
from wristctl.model.kinematics import tendon_length_change
from wristctl.sim.plant import TENDON_ORDER

CFG = load_config()
L = sil.lib()


def test_committed_header_matches_default_config():
    text = fwt.repo_header_path().read_text(encoding="utf-8")
    assert text == fwt.render_header(CFG), "firmware/core/tables_gen.h drifted from the config: run `wristctl firmware tables`"
    assert CFG.hash in text


def test_header_changes_with_the_config():
    other = CFG.with_overrides(dynamics={"stiffness_n_per_rad": 0.5})
    assert fwt.render_header(other) != fwt.render_header(CFG)
    assert other.hash in fwt.render_header(other)


def test_native_library_carries_the_default_tables():
    assert L.wr_config_hash().decode() == CFG.hash
    out = np.zeros(len(fwt.PARAMS), dtype=np.int32)
    L.wr_default_params(sil.ptr(out))
    assert list(out) == list(fwt.derive(CFG).params_array())


def test_tanh_error_over_the_whole_range():
    x = np.linspace(-12.0, 12.0, 240001)
    raw = np.floor(x * 2**20 + 0.5).astype(np.int64)
    got = np.array([L.wr_tanh_q16(int(r), None) for r in raw]) / 65536.0
    err = np.max(np.abs(got - np.tanh(raw / 2**20)))
    assert err <= 2e-4, err
    # extremes of the input format saturate cleanly
    assert L.wr_tanh_q16(2**31 - 1, None) == 65535 and L.wr_tanh_q16(-(2**31), None) == -65535
    assert L.wr_tanh_q16(0, None) == 0


def test_tendon_length_tables_vs_model_over_50_deg():
    g = CFG.geometry
    lim = CFG.limits.angle_max_rad
    rng = np.random.default_rng(3)
    pts = np.concatenate([rng.uniform(-lim, lim, size=(1500, 2)), [[lim, lim], [-lim, lim], [0, 0], [lim, 0], [0, -lim]]])
    out = np.zeros(4, dtype=np.int32)
    worst = 0.0
    for tu, tf in pts:
        L.wr_tendon_dl(int(round(tu * 2**28)), int(round(tf * 2**28)), None, 0, sil.ptr(out))
        for i, t in enumerate(TENDON_ORDER):
            exact = float(tendon_length_change(tu, tf, t, g.tendon_radius_m, g.section_length_m, g.disc_count))
            worst = max(worst, abs(out[i] / 2**28 - exact))
    # 1 um of tendon is 1 mN of tension and 0.08 motor microsteps
    assert worst <= 1e-6, worst


def test_tendon_lengths_clip_outside_the_grid():
    out = np.zeros(4, dtype=np.int32)
    edge = np.zeros(4, dtype=np.int32)
    big = int(3.0 * 2**28)
    L.wr_tendon_dl(big, -big, None, 0, sil.ptr(out))
    h = fwt.dl_grid_half(CFG) * 2 ** (28 - fwt.DL_SHIFT)
    L.wr_tendon_dl(h - 1, -h, None, 0, sil.ptr(edge))
    assert list(out) == list(edge)


def test_tmb_table_vs_beam():
    beam = Beam.from_config(CFG)
    fmax = float(beam.tmb_force(CFG.limits.angle_max_rad))
    for f in np.linspace(-fmax, fmax, 801):
        got = L.wr_tmb_angle(int(round(f * 2**24)), None, 0) / 2**28
        assert abs(got - float(beam.tmb_angle(f))) <= 2e-6
    # beyond the table: clipped to its end (just past the angle range)
    edge = float(beam.tmb_angle(fwt.tmb_half(CFG) / 2**fwt.TMB_SHIFT))
    assert edge >= CFG.limits.angle_max_rad
    assert L.wr_tmb_angle(int(5 * 2**24), None, 0) / 2**28 == pytest.approx(edge, abs=1e-5)
    assert L.wr_tmb_angle(-(2**31), None, 0) / 2**28 == pytest.approx(-edge, abs=1e-5)


def test_unrepresentable_gain_is_refused():
    with pytest.raises(ConfigError, match="sp_p1"):
        fwt.derive(CFG, "smc-paper", {"p1": 5000.0})


def test_commands_tables(tmp_path):
    from click.testing import CliRunner
    from wristctl.firmware.commands import firmware

    out = tmp_path / "t.h"
    r = CliRunner().invoke(firmware, ["tables", "--config", CFG.source, "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_text() == fwt.render_header(CFG)
    r = CliRunner().invoke(firmware, ["tables", "--check", "--out", str(out)])
    assert r.exit_code == 0, r.output
    out.write_text("x")
    r = CliRunner().invoke(firmware, ["tables", "--check", "--out", str(out)])
    assert r.exit_code != 0 and "regenerate" in r.output


def test_commands_tables_json(tmp_path):
    from click.testing import CliRunner
    from wristctl.firmware.commands import firmware

    out = tmp_path / "t.h"
    r = CliRunner().invoke(firmware, ["tables", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout) == {"out": str(out), "config": CFG.name, "config_hash": CFG.hash, "written": True}
    r = CliRunner().invoke(firmware, ["tables", "--check", "--out", str(out), "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["up_to_date"] is True, r.output
    out.write_text("x")
    r = CliRunner().invoke(firmware, ["tables", "--check", "--out", str(out), "--json"])
    assert r.exit_code == 1 and json.loads(r.stdout)["up_to_date"] is False  # (stdout: the object alone)
    assert "does not match config" in r.stderr


@pytest.mark.parametrize("microsteps, fits", [(8, False), (10, True), (40, True), (64, False)])
def test_microsteps_the_formats_cannot_hold_name_the_settings_they_can(microsteps, fits):
    cfg = load_config().with_overrides(actuation={"microsteps": microsteps})
    if fits:
        fwt.derive(cfg)
        return
    with pytest.raises(ConfigError, match=rf"comes from .*\[actuation\].*microsteps.*microsteps = {microsteps} now; .* "
                                          r"holds the DM542 settings 10, 16, 20, 25, 32, 40\)"):
        fwt.derive(cfg)


def test_a_config_value_the_formats_cannot_hold_names_its_config_keys():
    # springs 13 x the default: beyond s_k's K<12> (8 N/rad), the one format the stiffness goes into
    cfg = load_config().with_overrides(dynamics={"stiffness_n_per_rad": 8.5})
    with pytest.raises(ConfigError, match=r"s_k = 8.5 .* comes from \[dynamics\] stiffness_n_per_rad"):
        fwt.derive(cfg)


def test_stiffer_springs_fit_since_the_prediction_takes_the_laws_model_term():
    # k dt/m (K<20>) held k below 1.37 N/rad; the unused slots it left are 0 and check nothing
    data = fwt.derive(load_config().with_overrides(dynamics={"stiffness_n_per_rad": 6.0}))
    assert data.raw["s_k"] == 6 * 4096 and data.raw["spare_2"] == data.raw["spare_4"] == 0


@pytest.mark.parametrize("section, values, needle", [
    ("limits", {"force_max_n": 50.0}, "[limits] force_max_n = 50 is beyond the firmware's parameter limit.force_max, "
                                      "which holds 0.001 .. 30 N"),
    ("controller", {"pid": {"kp": 22.6, "ki": 38.16, "kd": 0.25, "derivative_filter_s": 5e-5}},
     "[controller.pid] derivative_filter_s = 5e-05 is beyond the firmware's parameter pid.derivative_filter_s, "
     "which holds 0.0001 .. 1 s"),
])
def test_a_config_value_the_device_would_clamp_is_refused(section, values, needle):
    # the fixed-point block holds force_max up to 128 N, but the device's parameter limit.force_max
    # (protocol/messages.toml) only 30 N: the firmware clamped the config's 50 N to 30 N at boot,
    # so the device ran with another limit than the config and the SIL said
    cfg = load_config().with_overrides(**{section: values})
    with pytest.raises(ConfigError) as exc:
        fwt.derive(cfg)
    assert needle in str(exc.value) and "clamp it to" in str(exc.value)
