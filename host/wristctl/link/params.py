"""Firmware parameters (get_param / set_param), from the protocol table.

On the wire a value is an i32 raw: type "q16_16" is SI * 65536, type "int" is the SI value.
Defaults of config-backed parameters come from the wrist config (`defaults(cfg)`); the
others have their default in protocol/messages.toml.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

from .scaling import round_away
from .table_gen import TABLE


class ParamError(ValueError):
    """Unknown parameter or a value it does not accept."""


@dataclass(frozen=True)
class Param:
    id: int
    name: str
    type: str
    unit: str
    min: float
    max: float
    min_raw: int
    max_raw: int
    default: float | None
    config: str | None
    config_unit: str | None
    readonly: bool
    doc: str

    @property
    def scale(self) -> float:
        return 65536.0 if self.type == "q16_16" else 1.0

    def to_raw(self, value: float) -> int:
        where = f"parameter {self.name} = {value!r}"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParamError(f"{where}: expected a finite number")
        if self.type == "int" and not float(value).is_integer():
            raise ParamError(f"{where}: expected an integer")
        raw = round_away(value * self.scale)
        if not self.min_raw <= raw <= self.max_raw:
            hint = (f" ({value:g} looks like degrees: that is {math.radians(value):.4g} rad)"
                    if self.unit == "rad" and self.min <= math.radians(value) <= self.max else "")
            raise ParamError(f"{where} {self.unit} is out of range {self.min:g} .. {self.max:g} {self.unit}{hint}")
        return raw

    def from_raw(self, raw: int) -> float | int:
        return raw / self.scale if self.type == "q16_16" else int(raw)


PARAMS: dict[str, Param] = {p["name"]: Param(**p) for p in TABLE["params"]}
BY_ID: dict[int, Param] = {p.id: p for p in PARAMS.values()}


def param(name_or_id: str | int) -> Param:
    if isinstance(name_or_id, int) and not isinstance(name_or_id, bool):
        if name_or_id in BY_ID:
            return BY_ID[name_or_id]
        raise ParamError(f"unknown parameter id 0x{name_or_id:04X}")
    if name_or_id in PARAMS:
        return PARAMS[name_or_id]
    close = difflib.get_close_matches(str(name_or_id), PARAMS, n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else f"; known: {', '.join(PARAMS)}"
    raise ParamError(f"unknown parameter {name_or_id!r}{hint}")


def _config_value(raw: Any, key: str) -> Any:
    node = raw
    for part in key.split("."):
        node = node[part]
    return node


def defaults(cfg: Any) -> dict[str, float | int]:
    """Default SI value of every parameter: from the wrist config (a WristConfig) where the
    table names a config key, else the table's own default. Controller sections absent from
    the config fall back to the config schema's defaults (WristConfig.gains_for)."""
    out: dict[str, float | int] = {}
    for p in PARAMS.values():
        if p.config is None:
            out[p.name] = p.default
            continue
        section, _, key = p.config.rpartition(".")
        if section.startswith("controller."):
            value = cfg.gains_for(section.split(".", 1)[1])[key]
        else:
            value = _config_value(cfg.raw, p.config)
        if p.config_unit == "deg":
            value = math.radians(value)
        out[p.name] = value
    return out
