"""Config files: the shipped default, and clear errors naming key, value and range."""
import pytest

from wristctl.config import ConfigError, builtin_config_path, load_config, parse_config


def _raw(cfg):
    import json
    return json.loads(json.dumps(cfg.raw))


def test_default_config_carries_the_paper_values(cfg):
    assert cfg.name == "prisma-wrist"
    assert cfg.dynamics.stiffness_n_per_rad == 0.615
    assert cfg.dynamics.damping_n_s_per_rad == 0.105
    assert cfg.gains_for("smc-paper") == {"p1": 50.0, "p2": 1.0, "p3": 40.0}
    assert cfg.limits.angle_max_deg == 50.0
    assert cfg.geometry.disc_count == 5


def test_every_value_says_where_it_comes_from():
    lines = builtin_config_path().read_text().splitlines()
    # each value, or the block of values it stands in, follows a comment naming its source
    for i, line in enumerate(lines):
        if "=" in line and not line.lstrip().startswith("#") and not line.startswith("name"):
            j = i - 1
            while j >= 0 and "=" in lines[j] and not lines[j].lstrip().startswith("#"):
                j -= 1
            assert j >= 0 and lines[j].lstrip().startswith("#"), f"line {i + 1} {line!r} has no source comment"


def test_hash_is_stable_and_sensitive(cfg):
    again = load_config()
    assert again.hash == cfg.hash and len(cfg.hash) == 16
    changed = cfg.with_overrides(dynamics={"stiffness_n_per_rad": 0.6})
    assert changed.hash != cfg.hash


@pytest.mark.parametrize("section,key,value,needle", [
    ("geometry", "section_length_m", -1.0, "[geometry] section_length_m = -1.0: out of range, allowed 0.005 .. 1"),
    ("limits", "angle_max_deg", 120.0, "angle_max_deg = 120.0: out of range, allowed 1 .. 89"),
    ("actuation", "microsteps", 2.5, "expected an integer"),
    ("dynamics", "damping_n_s_per_rad", "soft", "expected a number"),
    ("material", "density_kg_m3", float("nan"), "must be finite"),
])
def test_bad_values_name_key_value_and_range(cfg, section, key, value, needle):
    raw = _raw(cfg)
    raw[section][key] = value
    with pytest.raises(ConfigError) as exc:
        parse_config(raw, source="bad.toml")
    assert needle in str(exc.value) and "bad.toml" in str(exc.value)


def test_missing_unknown_and_inconsistent(cfg):
    raw = _raw(cfg)
    del raw["dynamics"]["stiffness_n_per_rad"]
    with pytest.raises(ConfigError, match="lacks required key stiffness_n_per_rad"):
        parse_config(raw)
    raw = _raw(cfg)
    raw["dynamics"]["stifness"] = 1.0
    with pytest.raises(ConfigError, match="unknown key"):
        parse_config(raw)
    raw = _raw(cfg)
    raw["geometry"]["disc_pitch_m"] = 0.02
    with pytest.raises(ConfigError, match="disc_pitch_m"):
        parse_config(raw)
    raw = _raw(cfg)
    raw["controller"]["lqr"] = {"q": 1.0}
    with pytest.raises(ConfigError, match="unknown controller section"):
        parse_config(raw)


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\nx = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    cut = tmp_path / "cut.toml"
    cut.write_text(builtin_config_path().read_text()[:400])  # a truncated file
    with pytest.raises(ConfigError):
        load_config(cut)


def test_a_microstep_count_the_dm542_does_not_have_is_a_warning_not_an_error(cfg, tmp_path):
    from click.testing import CliRunner

    from wristctl.cli import main

    assert cfg.warnings == ()
    raw = _raw(cfg)
    raw["actuation"]["microsteps"] = 17
    odd = parse_config(raw, source="odd.toml")
    assert len(odd.warnings) == 1 and "microsteps = 17 is not a DM542 setting" in odd.warnings[0]
    raw["actuation"]["microsteps"] = 25  # (one of its decimal settings: 5,000 pulses a turn)
    assert parse_config(raw).warnings == ()
    path = tmp_path / "odd.toml"
    path.write_text(builtin_config_path().read_text().replace("microsteps = 16", "microsteps = 17"))
    res = CliRunner().invoke(main, ["sim", "--config", str(path), "--duration", "0.2", "--no-save"])
    assert res.exit_code == 0 and "warning:" in res.output and "DM542" in res.output, res.output  # (output: stdout and stderr)


def test_more_microsteps_per_metre_than_the_mega_keeps_up_with_is_a_warning(cfg):
    # (the limit is per metre of tendon: 32 microsteps on the 6 mm spool overran on --port pil, on a
    # 9 mm spool they are 113,177 a metre, fewer than 25 on the 6 mm one, which ran)
    from wristctl.config import STEPS_PER_M_MEGA

    raw = _raw(cfg)
    raw["actuation"]["microsteps"] = 32
    many = parse_config(raw, source="m32.toml")
    assert len(many.warnings) == 1 and many.actuation.steps_per_m > STEPS_PER_M_MEGA
    assert "32 microsteps on a 6 mm spool are 169,765 microsteps per metre" in many.warnings[0]
    assert "expect tick_overrun" in many.warnings[0] and many.warnings[0].endswith("on this spool: 25")
    raw["actuation"]["spool_radius_m"] = 0.009
    assert parse_config(raw).warnings == ()
    raw["actuation"]["spool_radius_m"] = 0.006
    raw["actuation"]["microsteps"] = 25
    assert parse_config(raw).warnings == ()
