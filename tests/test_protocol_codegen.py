"""The protocol table is the one truth: generated files match it, and it agrees with the
wrist config and the spec."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from wristctl.config import GAIN_SCHEMA, HOST_ONLY_CONTROLLERS, SCHEMA, load_config
from wristctl.link import codegen, frame, messages, params, table_gen

REPO = Path(__file__).resolve().parents[1]


def test_generated_files_match_the_table():
    stale = [str(p.relative_to(REPO)) for p in codegen.stale()]
    assert not stale, f"run `python -m wristctl.link.codegen`: stale {stale}"


def test_table_hash_and_version_reach_both_sides():
    t = codegen.load_table()
    assert table_gen.PROTOCOL_HASH == t["hash"]
    header = (REPO / "firmware/core/protocol_gen.h").read_text()
    assert f"kProtocolHash = 0x{t['hash']:08X}UL" in header
    assert f"kProtocolVersion = {t['version']};" in header


def test_every_message_fits_the_frame_limit():
    for s in messages.specs():
        assert messages.wire_size(s.name) <= frame.MAX_WIRE, s.name
        assert s.max_size <= frame.MAX_PAYLOAD
    assert frame.MAX_WIRE == 64


def test_directions_replies_and_acks():
    for s in messages.specs():
        assert (s.id < 0x80) == (s.dir == "host->mcu"), s.name
        if s.reply:
            assert s.dir == "host->mcu" and messages.spec(s.reply).dir == "mcu->host"
    acked = {s.name for s in messages.specs() if s.acked}
    assert {"set_param", "param_save", "param_load", "arm", "disarm", "start_trajectory", "targets",
            "stop", "estop", "clear_fault"} <= acked
    assert not messages.spec("feedback").reply


def test_config_backed_params_name_real_config_keys():
    cfg = load_config()
    for p in params.PARAMS.values():
        if p.config is None:
            assert p.default is not None and p.min <= p.default <= p.max, p.name
            continue
        section, _, key = p.config.rpartition(".")
        if section.startswith("controller."):
            assert key in GAIN_SCHEMA[section.split(".", 1)[1]], p.config
        else:
            assert key in SCHEMA[section], p.config
    for name, value in params.defaults(cfg).items():
        params.param(name).to_raw(value)  # the shipped config's values are accepted by the firmware


def test_every_controller_of_the_config_has_its_gains():
    firmware_controllers = set(GAIN_SCHEMA) - set(HOST_ONLY_CONTROLLERS)
    covered = {p.config.split(".")[1] for p in params.PARAMS.values() if p.config and p.config.startswith("controller.")}
    assert covered == firmware_controllers
    assert set(messages.enum_values("controller")) == firmware_controllers
    for ctrl, gains in GAIN_SCHEMA.items():
        if ctrl in HOST_ONLY_CONTROLLERS:
            continue
        for key in gains:
            assert f"controller.{ctrl}.{key}" in {p.config for p in params.PARAMS.values()}


def test_readme_names_the_crc_and_every_message():
    text = (REPO / "protocol/README.md").read_text()
    assert frame.CRC_NAME in text
    for s in messages.specs():
        assert re.search(rf"`{s.name}`", text), f"protocol/README.md does not mention `{s.name}`"
    vectors = json.loads((REPO / "protocol/vectors/frames.json").read_text())
    assert vectors["crc"]["name"] == frame.CRC_NAME


@pytest.mark.parametrize("patch, error", [
    ('id = 0x02\n', "duplicate"),
    ('id = 0x90\n', "outside"),
])
def test_table_errors_are_caught(tmp_path, patch, error):
    src = (REPO / "protocol/messages.toml").read_text()
    bad = src.replace("id = 0x01\n", patch, 1)
    p = tmp_path / "m.toml"
    p.write_text(bad)
    with pytest.raises(codegen.TableError, match=error):
        codegen.load_table(p)


def test_oversized_message_is_refused(tmp_path):
    src = (REPO / "protocol/messages.toml").read_text().replace("max_count = 13", "max_count = 14")
    p = tmp_path / "m.toml"
    p.write_text(src)
    with pytest.raises(codegen.TableError, match="exceeds 58"):
        codegen.load_table(p)
