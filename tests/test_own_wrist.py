"""A wrist like the paper's but not the same: a user's own config through the commands that take it
(the twins built from it, the firmware's tables for it, its mistakes named)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from wristctl import pil
from wristctl.config import builtin_config_path, load_config
from wristctl.link.transport import open_transport


def own_wrist(tmp_path: Path, **replace: str) -> Path:
    """The shipped config with a user's changes (old text -> new text), as a file."""
    text = builtin_config_path().read_text(encoding="utf-8")
    for old, new in {'name = "prisma-wrist"': 'name = "my-wrist"', "spool_radius_m = 0.006": "spool_radius_m = 0.008",
                     **replace}.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "mywrist.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_pil_twin_moves_the_plant_of_the_config_it_is_given(tmp_path, monkeypatch):
    # the harness moved the shipped wrist's plant whatever --config said: an image built for a wrist
    # with an 8 mm spool then drove a 6 mm one (RMSE 1.7 x the virtual device's on ulnar-30)
    path = own_wrist(tmp_path)
    started = {}

    class Started(Exception):
        pass

    def fake_process(args, tmpdir=None):
        started["args"] = args
        raise Started

    monkeypatch.setattr(pil, "build_avr", lambda: tmp_path / "wristctl.elf")
    monkeypatch.setattr(pil, "build_pil", lambda: tmp_path / "wristctl-pil")
    monkeypatch.setattr(pil, "measure_args", lambda elf: [])
    monkeypatch.setattr(pil, "PilProcess", fake_process)
    with pytest.raises(Started):
        open_transport("pil", config_file=str(path))
    mine, shipped = pil.plant_args(load_config(path)), pil.plant_args()
    assert mine != shipped
    i = started["args"].index("--plant")
    assert started["args"][i:i + 4] == mine


def test_params_commands_take_the_config_and_check_its_hash(tmp_path):
    # a user with their own wrist could not ask `params` about it: no --config, and --port sim
    # showed the shipped wrist's parameters (smc.lam 30 where theirs says 25)
    from click.testing import CliRunner

    from wristctl.cli import main

    path = own_wrist(tmp_path, **{"lam = 30.0": "lam = 25.0"})
    r = CliRunner().invoke(main, ["params", "get", "--port", "sim", "--config", str(path), "smc.lam", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout) == {"smc.lam": 25.0}, r.output
    r = CliRunner().invoke(main, ["params", "load", "--port", "sim", "--config", str(path), "--defaults"])
    assert r.exit_code == 0 and "loaded defaults" in r.output, r.output
    from wristctl import vdev

    with vdev.spawn() as v:  # (the shipped wrist's device: refused, saying how to give it mine)
        r = CliRunner().invoke(main, ["params", "get", "--port", v.port, "--config", str(path), "smc.lam"])
        assert r.exit_code == 1 and "wristctl vdev --config" in r.output and "the shipped prisma-wrist's" in r.output, r.output


class _Transport:
    twin, url = None, "/dev/ttyACM0"


def test_a_config_mismatch_says_how_to_put_the_config_into_the_firmware(tmp_path):
    # it said "regenerate and flash": which command, with which file, was left to the user
    from wristctl.link.client import config_mismatch

    mine = load_config(own_wrist(tmp_path))
    msg = config_mismatch({"config_hash": load_config().hash32, "board": "avr-mega2560"}, mine, _Transport())
    assert f"wristctl firmware tables --config {mine.source}" in msg and "wristctl flash --port /dev/ttyACM0" in msg, msg
    assert "(the shipped prisma-wrist's)" in msg and "or pass --config prisma-wrist" in msg, msg


def test_firmware_tables_prints_the_configs_warnings(tmp_path):
    # sim and run printed them; the command that makes the firmware for the config did not
    from click.testing import CliRunner

    from wristctl.cli import main

    path = own_wrist(tmp_path, **{"microsteps = 16": "microsteps = 17"})
    r = CliRunner().invoke(main, ["firmware", "tables", "--config", str(path), "--out", str(tmp_path / "t.h")])
    assert r.exit_code == 0 and "warning: " in r.output and "microsteps = 17 is not a DM542 setting" in r.output, r.output


@pytest.mark.parametrize("replace, needle, fits", [
    # tendon holes 10 mm out, +-85 deg: the tendon-length table's int16 overflows
    ({"tendon_radius_m = 0.008": "tendon_radius_m = 0.010", "angle_max_deg = 50.0": "angle_max_deg = 85.0"},
     "[limits] angle_max_deg = 85 (both axes) reaches 21.5 mm with [geometry] tendon_radius_m = 0.01; the firmware's "
     "tendon table holds 15.6 mm", ("angle_max_deg = 85.0", "angle_max_deg = 60.0")),
    # a beam four times stiffer: the TMB table's +-2 N do not reach the angle limit
    ({"youngs_modulus_pa = 7.4332e5": "youngs_modulus_pa = 3.0e6"},
     "needs a tip force of 2.02 N to bend to [limits] angle_max_deg = 50; the firmware's TMB table holds +-2 N",
     ("angle_max_deg = 50.0", "angle_max_deg = 49.0")),
])
def test_a_table_that_does_not_fit_names_the_keys_and_the_value_that_fits(tmp_path, replace, needle, fits):
    # it said "does not fit the dl table format (int16, 2^-21 m)" or "needs more than 64 table cells":
    # no key, no limit in the config's units, nothing to do
    from wristctl.config import ConfigError
    from wristctl.firmware import tables as fwt

    path = own_wrist(tmp_path, **replace)
    with pytest.raises(ConfigError) as exc:
        fwt.derive(load_config(path))
    assert needle in str(exc.value) and f"at most {fits[1].split()[-1].split('.')[0]}" in str(exc.value), str(exc.value)
    path.write_text(path.read_text().replace(*fits))
    fwt.derive(load_config(path))  # (the value it names fits)


@pytest.mark.parametrize("replace, needle", [
    # a unit given in the other one users often mean: the line names it
    ({"angle_max_deg = 50.0": "angle_max_deg = 0.87"},
     "[limits] angle_max_deg = 0.87: out of range, allowed 1 .. 89: disc 5's range of motion in degrees, not radians "
     "(50 deg = 0.873 rad); the constant-curvature model holds below 90 deg (0.87 looks like radians: that is 49.85 deg)"),
    ({"spool_radius_m = 0.008": "spool_radius_m = 8"},
     "[actuation] spool_radius_m = 8: out of range, allowed 0.0005 .. 0.1: the spool's radius on the motor shaft, in "
     "metres (8 looks like millimetres: that is 0.008 m)"),
    # and why the range is what it is
    ({"tendon_radius_m = 0.008": "tendon_radius_m = -0.008"},
     "[geometry] tendon_radius_m = -0.008: out of range, allowed 0.0005 .. 0.1: the tendon holes' distance from the "
     "central axis, in metres: a positive lever arm"),
    ({"stiffness_n_per_rad = 0.615": "stiffness_n_per_rad = -1"},
     "negative springs would push the wrist away from straight"),
    ({"phi = 1.0": "phi = 0.0"}, "[controller.smc] phi = 0.0: out of range, allowed 0.07 .. 1000: the boundary layer "
                                 "in rad/s: positive, and the firmware holds 1 / phi up to 14.3"),
    ({"disc_count = 5": "disc_count = 6"}, "the discs are spread evenly over the section (disc_pitch_m = 0.01 for these two)"),
])
def test_a_bad_value_is_one_line_naming_the_key_its_range_and_why(tmp_path, replace, needle):
    from click.testing import CliRunner

    from wristctl.cli import main

    path = own_wrist(tmp_path, **replace)
    r = CliRunner().invoke(main, ["sim", "--config", str(path), "-t", "ulnar-30:duration_s=1", "--no-save"])
    assert r.exit_code == 1 and needle in r.output and len(r.output.strip().splitlines()) == 1, r.output


def test_a_stiffness_the_beam_does_not_have_is_a_warning(tmp_path):
    # springs changed (or 0), beam left as shipped: the plant took one stiffness, the TMB another, silently
    from wristctl.model import Beam

    cfg = load_config(own_wrist(tmp_path))
    assert cfg.warnings == ()
    for k, share in ((0.9, "46%"), (0.0, "100%")):
        other = cfg.with_overrides(dynamics={"stiffness_n_per_rad": k})
        assert len(other.warnings) == 1, other.warnings
        beam_k = 1.0 / Beam.from_config(other).compliance_rad_per_n
        assert (f"[dynamics] stiffness_n_per_rad = {k:g} differs from the {beam_k:.4g} N/rad of the Timoshenko beam "
                f"of [geometry] and [material] by {share}") in other.warnings[0]
    assert cfg.with_overrides(dynamics={"stiffness_n_per_rad": 0.65}).warnings == ()  # (within 10 %)


def test_params_set_in_degrees_where_radians_are_expected_says_so():
    from click.testing import CliRunner

    from wristctl.cli import main

    r = CliRunner().invoke(main, ["params", "set", "--port", "sim", "limit.angle_max=50"])
    assert r.exit_code == 2 and "(50 looks like degrees: that is 0.8727 rad)" in r.output, r.output


def test_tune_on_an_own_config_says_to_use_its_gains_with_that_config(tmp_path):
    # it said "use: wristctl sim --gains FILE": on the shipped wrist, not the one they were tuned for
    from click.testing import CliRunner

    from wristctl.cli import main

    path = own_wrist(tmp_path)
    out = tmp_path / "tuned.json"
    r = CliRunner().invoke(main, ["tune", "--config", str(path), "-t", "ulnar-30:duration_s=0.5", "--particles", "3",
                                  "--iterations", "1", "--workers", "1", "--out", str(out), "--quiet"])
    assert r.exit_code == 0 and f"--gains {out} --config {path}" in r.output, r.output
