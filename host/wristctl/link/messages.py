"""Messages of the wire protocol, table-driven from table_gen.py (generated from
protocol/messages.toml). SI floats in, SI floats out; the raw integer forms are available
for tests and tools (`pack_raw`, `unpack_raw`).

    wire = encode("feedback", seq, capture_us=123, ulnar_radial=0.1, flexion_extension=0.0, quality=1.0)
    dec = MessageDecoder()                      # accepts mcu->host messages
    for msg in dec.feed(chunk): ...             # Message(name, id, seq, fields, crc)
    dec.counters                                # frames_ok, bad_crc, ... (same as the C++ parser)

Scaled fields: raw = SI * scale rounded to nearest, ties away from zero; out-of-range values
raise ProtocolError naming the field, the value and the allowed range.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from . import frame
from .scaling import round_away
from .table_gen import PROTOCOL_HASH, PROTOCOL_VERSION, TABLE

__all__ = [
    "PROTOCOL_HASH", "PROTOCOL_VERSION", "ProtocolError", "Message", "MessageSpec", "MessageDecoder",
    "spec", "specs", "pack", "pack_raw", "unpack", "unpack_raw", "encode", "encode_raw", "decode_frame",
    "wire_size", "enum_values", "flag_names",
]

_CODES = {"u8": "B", "u16": "H", "u32": "I", "i8": "b", "i16": "h", "i32": "i"}
_RANGES = {"u8": (0, 0xFF), "u16": (0, 0xFFFF), "u32": (0, 0xFFFFFFFF),
           "i8": (-0x80, 0x7F), "i16": (-0x8000, 0x7FFF), "i32": (-0x80000000, 0x7FFFFFFF)}


class ProtocolError(ValueError):
    """A message or field is unknown, missing, of the wrong kind or out of range."""


@dataclass(frozen=True)
class FieldSpec:
    name: str
    type: str
    base: str
    scale: float | None
    unit: str | None
    count: int
    array: bool
    enum: str | None
    flags: str | None

    @property
    def raw_range(self) -> tuple[int, int]:
        return _RANGES[self.base]

    def describe_range(self) -> str:
        lo, hi = self.raw_range
        if self.scale is None:
            return f"{lo} .. {hi} ({self.base})"
        return f"{lo / self.scale:g} .. {hi / self.scale:g} {self.unit} ({self.type}, LSB {1 / self.scale:.3g} {self.unit})"


@dataclass(frozen=True)
class MessageSpec:
    name: str
    id: int
    dir: str
    reply: str | None
    acked: bool
    doc: str
    fields: tuple[FieldSpec, ...]
    var_name: str | None
    var_fields: tuple[FieldSpec, ...]
    var_min: int
    var_max: int
    fixed: struct.Struct
    elem: struct.Struct | None
    min_size: int
    max_size: int

    def field_names(self) -> list[str]:
        return [f.name for f in self.fields] + ([self.var_name] if self.var_name else [])


def _field(d: Mapping[str, Any]) -> FieldSpec:
    return FieldSpec(d["name"], d["type"], d["base"], d["scale"], d["unit"], d["count"], d["array"],
                     d["enum"], d["flags"])


def _build() -> tuple[dict[str, MessageSpec], dict[int, MessageSpec]]:
    by_name, by_id = {}, {}
    for m in TABLE["messages"]:
        fields = tuple(_field(f) for f in m["fields"])
        v = m["var"]
        var_fields = tuple(_field(f) for f in v["fields"]) if v else ()
        s = MessageSpec(
            name=m["name"], id=m["id"], dir=m["dir"], reply=m["reply"], acked=m["acked"], doc=m["doc"],
            fields=fields, var_name=v["name"] if v else None, var_fields=var_fields,
            var_min=v["min_count"] if v else 0, var_max=v["max_count"] if v else 0,
            fixed=struct.Struct("<" + "".join(_CODES[f.base] * f.count for f in fields)),
            elem=struct.Struct("<" + "".join(_CODES[f.base] * f.count for f in var_fields)) if v else None,
            min_size=m["min_size"], max_size=m["max_size"],
        )
        by_name[s.name] = s
        by_id[s.id] = s
    return by_name, by_id


_BY_NAME, _BY_ID = _build()
_ENUMS: dict[str, dict[str, int]] = {k: v["values"] for k, v in TABLE["enums"].items()}
_ENUM_NAMES: dict[str, dict[int, str]] = {k: {i: n for n, i in v.items()} for k, v in _ENUMS.items()}
_FLAGS: dict[str, dict[str, int]] = {k: v["bits"] for k, v in TABLE["flags"].items()}


def spec(name_or_id: str | int) -> MessageSpec:
    s = _BY_NAME.get(name_or_id) if isinstance(name_or_id, str) else _BY_ID.get(name_or_id)
    if s is None:
        what = repr(name_or_id) if isinstance(name_or_id, str) else f"id 0x{name_or_id:02X}"
        raise ProtocolError(f"unknown message {what}; known: {', '.join(_BY_NAME)}")
    return s


def specs() -> list[MessageSpec]:
    return list(_BY_NAME.values())


def enum_values(enum: str) -> dict[str, int]:
    return dict(_ENUMS[enum])


def flag_names(flags: str, value: int) -> list[str]:
    """Names of the bits set in value, e.g. flag_names("fault", telemetry["faults"])."""
    return [n for n, b in _FLAGS[flags].items() if value >> b & 1]


def wire_size(name: str, count: int | None = None) -> int:
    """Bytes on the wire (COBS block + delimiter) of a message; count: variable-array length."""
    s = spec(name)
    n = s.fixed.size + (s.elem.size * (s.var_max if count is None else count) if s.elem else 0)
    return n + frame.OVERHEAD


# ---------------------------------------------------------------- SI <-> raw

def _to_raw(f: FieldSpec, where: str, value: Any) -> int:
    if f.enum is not None and isinstance(value, str):
        try:
            return _ENUMS[f.enum][value]
        except KeyError:
            raise ProtocolError(f"{where} = {value!r}: not a {f.enum}; known: {', '.join(_ENUMS[f.enum])}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProtocolError(f"{where} = {value!r}: expected a number")
    if f.scale is None:
        if isinstance(value, float) and not value.is_integer():
            raise ProtocolError(f"{where} = {value!r}: expected an integer ({f.base})")
        raw = int(value)
    else:
        if not math.isfinite(value):
            raise ProtocolError(f"{where} = {value!r}: must be finite")
        raw = round_away(value * f.scale)
    lo, hi = f.raw_range
    if not lo <= raw <= hi:
        unit = f" {f.unit}" if f.unit else ""
        raise ProtocolError(f"{where} = {value!r}{unit} is out of range {f.describe_range()}")
    if f.enum is not None and raw not in _ENUM_NAMES[f.enum]:
        raise ProtocolError(f"{where} = {value!r}: not a {f.enum}; known: {', '.join(_ENUMS[f.enum])}")
    return raw


def _from_raw(f: FieldSpec, raw: int) -> Any:
    if f.scale is not None:
        return raw / f.scale
    if f.enum is not None:
        return _ENUM_NAMES[f.enum].get(raw, raw)  # a newer firmware's value stays an int
    return raw


def _check_names(s: MessageSpec, fields: Mapping[str, Any]) -> None:
    names = s.field_names()
    unknown = [k for k in fields if k not in names]
    missing = [k for k in names if k not in fields]
    if unknown or missing:
        parts = []
        if unknown:
            parts.append(f"unknown field(s) {', '.join(unknown)}")
        if missing:
            parts.append(f"missing field(s) {', '.join(missing)}")
        raise ProtocolError(f"{s.name}: {'; '.join(parts)}; fields are: {', '.join(names) or '(none)'}")


def _values(f: FieldSpec, where: str, value: Any) -> list[Any]:
    if not f.array:
        return [value]
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != f.count:
        raise ProtocolError(f"{where} = {value!r}: expected a sequence of {f.count} values")
    return list(value)


def _elems(s: MessageSpec, value: Any) -> list[Sequence[Any]]:
    where = f"{s.name}.{s.var_name}"
    if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
        raise ProtocolError(f"{where}: expected a list of {s.var_min} .. {s.var_max} points")
    items = list(value)
    if not s.var_min <= len(items) <= s.var_max:
        raise ProtocolError(f"{where}: {len(items)} entries, allowed {s.var_min} .. {s.var_max}")
    names = [f.name for f in s.var_fields]
    out = []
    for i, item in enumerate(items):
        if isinstance(item, Mapping):
            if set(item) != set(names):
                raise ProtocolError(f"{where}[{i}] = {item!r}: expected keys {', '.join(names)}")
            item = [item[n] for n in names]
        elif not isinstance(item, Sequence) or len(item) != len(names):
            raise ProtocolError(f"{where}[{i}] = {item!r}: expected ({', '.join(names)})")
        out.append(item)
    return out


def _pack(s: MessageSpec, fields: Mapping[str, Any], si: bool) -> bytes:
    _check_names(s, fields)
    conv = _to_raw if si else _to_raw_exact
    flat: list[int] = []
    for f in s.fields:
        for i, v in enumerate(_values(f, f"{s.name}.{f.name}", fields[f.name])):
            flat.append(conv(f, f"{s.name}.{f.name}" + (f"[{i}]" if f.array else ""), v))
    out = s.fixed.pack(*flat)
    if s.var_name:
        parts = [out]
        for i, item in enumerate(_elems(s, fields[s.var_name])):
            raw = [conv(f, f"{s.name}.{s.var_name}[{i}].{f.name}", v) for f, v in zip(s.var_fields, item)]
            parts.append(s.elem.pack(*raw))
        out = b"".join(parts)
    return out


def _to_raw_exact(f: FieldSpec, where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ProtocolError(f"{where} = {value!r}: a raw value must be an int")
    lo, hi = f.raw_range
    if not lo <= value <= hi:
        raise ProtocolError(f"{where} = {value!r} is out of range {lo} .. {hi} ({f.base})")
    return value


def pack(name: str, **fields: Any) -> bytes:
    """Payload bytes of a message from SI values (enums by name or number)."""
    return _pack(spec(name), fields, si=True)


def pack_raw(name: str, **fields: Any) -> bytes:
    """Payload bytes from raw integers (no scaling, no enum check)."""
    return _pack(spec(name), fields, si=False)


def _unpack(s: MessageSpec, payload: bytes, si: bool) -> dict[str, Any]:
    n = len(payload)
    ok = (s.min_size <= n <= s.max_size and (n - s.fixed.size) % s.elem.size == 0) if s.elem else n == s.fixed.size
    if not ok:
        raise ProtocolError(f"{s.name}: payload of {n} bytes, expected "
                            + (f"{s.min_size} .. {s.max_size}" if s.elem else f"{s.fixed.size}"))
    flat = s.fixed.unpack_from(payload)
    out: dict[str, Any] = {}
    k = 0
    for f in s.fields:
        vals = [_from_raw(f, r) if si else r for r in flat[k:k + f.count]]
        k += f.count
        out[f.name] = vals if f.array else vals[0]
    if s.elem:
        out[s.var_name] = [
            tuple(_from_raw(f, r) if si else r for f, r in zip(s.var_fields, raw))
            for raw in s.elem.iter_unpack(payload[s.fixed.size:])
        ]
    return out


def unpack(name_or_id: str | int, payload: bytes) -> dict[str, Any]:
    """Field values in SI (scaled types as float, enums as names) from payload bytes."""
    return _unpack(spec(name_or_id), payload, si=True)


def unpack_raw(name_or_id: str | int, payload: bytes) -> dict[str, Any]:
    return _unpack(spec(name_or_id), payload, si=False)


# ---------------------------------------------------------------- frames

def encode(msg_name: str, seq: int, **fields: Any) -> bytes:
    """A complete wire frame (COBS block + 0x00) of a message with SI field values."""
    s = spec(msg_name)
    return frame.encode_frame(s.id, seq, _pack(s, fields, si=True))


def encode_raw(msg_name: str, seq: int, **fields: Any) -> bytes:
    s = spec(msg_name)
    return frame.encode_frame(s.id, seq, _pack(s, fields, si=False))


@dataclass(frozen=True)
class Message:
    name: str
    id: int
    seq: int
    fields: dict[str, Any] = field(default_factory=dict)
    crc: int = 0

    def __getitem__(self, key: str) -> Any:
        return self.fields[key]


def decode_frame(raw: frame.RawFrame) -> Message:
    return Message(spec(raw.id).name, raw.id, raw.seq, unpack(raw.id, raw.payload), raw.crc)


_ACCEPT = {"mcu->host": {"mcu->host"}, "host->mcu": {"host->mcu"}, "both": {"mcu->host", "host->mcu"}}


def length_check(accept: str = "mcu->host") -> frame.CheckFn:
    """The (id, payload length) check of a receiver: same verdicts as proto::check_payload."""
    if accept not in _ACCEPT:
        raise ProtocolError(f"accept = {accept!r}: expected one of {', '.join(_ACCEPT)}")
    dirs = _ACCEPT[accept]

    def check(msg_id: int, n: int) -> str:
        s = _BY_ID.get(msg_id)
        if s is None or s.dir not in dirs:
            return "unknown_id"
        if s.elem:
            ok = s.min_size <= n <= s.max_size and (n - s.fixed.size) % s.elem.size == 0
        else:
            ok = n == s.fixed.size
        return "ok" if ok else "bad_length"

    return check


class MessageDecoder:
    """Bytes in, checked and decoded messages out. accept: "mcu->host" (a host), "host->mcu"
    (a device twin) or "both" (tools, tests)."""

    def __init__(self, accept: str = "mcu->host") -> None:
        self.frames = frame.FrameDecoder(length_check(accept))

    @property
    def counters(self) -> dict[str, int]:
        return self.frames.counters

    def resync(self) -> None:
        self.frames.resync()

    def feed(self, data: bytes | bytearray) -> list[Message]:
        return [decode_frame(r) for r in self.frames.feed(data)]
