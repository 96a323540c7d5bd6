"""Framing: COBS, CRC-16/IBM-3740 and a resynchronising stream decoder (protocol/README.md).

A frame on the wire is COBS(id, seq, payload, crc16 little-endian) + b"\\x00". This module
knows nothing about message layouts; `FrameDecoder` asks an optional `check(id, len)` (see
messages.py) whether an id and payload length are acceptable. No I/O here.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

from .table_gen import TABLE

MAX_WIRE: int = TABLE["max_wire"]
MAX_PAYLOAD: int = TABLE["max_payload"]
OVERHEAD = 6  # wire bytes beyond the payload: id, seq, crc16, one COBS code byte, delimiter
CRC_NAME: str = TABLE["crc"]
CRC_INIT = 0xFFFF

COUNTERS = ("frames_ok", "bad_cobs", "bad_length", "bad_crc", "overflow", "unknown_id")


class FrameError(ValueError):
    """A frame cannot be built or a COBS block is malformed."""


def _crc_table() -> list[int]:
    out = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) if c & 0x8000 else (c << 1)
        out.append(c & 0xFFFF)
    return out


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = CRC_INIT) -> int:
    """CRC-16/IBM-3740 (a.k.a. CCITT-FALSE): poly 0x1021, init 0xFFFF, no reflection, xorout 0."""
    t = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ t[(crc >> 8) ^ b]
    return crc


def cobs_encode(data: bytes | bytearray) -> bytes:
    """Consistent overhead byte stuffing, without the trailing delimiter."""
    out = bytearray(b"\x00")
    code_pos, code, n = 0, 1, len(data)
    for i, b in enumerate(data):
        if b:
            out.append(b)
            code += 1
        if not b or code == 0xFF:
            out[code_pos] = code
            code, code_pos = 1, len(out)
            if not b or i + 1 < n:  # a full block that ends the data needs no empty block after it
                out.append(0)
    if code_pos < len(out):
        out[code_pos] = code
    return bytes(out)


def _cobs_decode(piece: bytes | bytearray | memoryview) -> bytearray | None:
    """Decode one block (no zeros inside); None if a code byte runs past its end."""
    out = bytearray()
    i, n = 0, len(piece)
    while i < n:
        code = piece[i]
        end = i + code
        if code == 0 or end > n:
            return None
        out += piece[i + 1:end]
        i = end
        if i < n and code != 0xFF:
            out.append(0)
    return out


def cobs_decode(data: bytes | bytearray) -> bytes:
    out = _cobs_decode(data)
    if out is None:
        raise FrameError(f"malformed COBS block {bytes(data).hex()}")
    return bytes(out)


def encode_frame(msg_id: int, seq: int, payload: bytes | bytearray) -> bytes:
    """One complete frame: COBS block and its 0x00 delimiter."""
    if not 0 <= msg_id <= 0xFF or not 0 <= seq <= 0xFF:
        raise FrameError(f"id {msg_id} and seq {seq} must be bytes (0 .. 255)")
    if len(payload) > MAX_PAYLOAD:
        raise FrameError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD} (frames are at most {MAX_WIRE} bytes)")
    body = bytes((msg_id, seq)) + bytes(payload)
    crc = crc16(body)
    return cobs_encode(body + bytes((crc & 0xFF, crc >> 8))) + b"\x00"


@dataclass(frozen=True)
class RawFrame:
    id: int
    seq: int
    payload: bytes
    crc: int


CheckFn = Callable[[int, int], str]  # (id, payload_len) -> "ok" | "unknown_id" | "bad_length"


class FrameDecoder:
    """Stream decoder with the same rules and counters as wrist::FrameParser (frame.cpp).

    feed() accepts any chunking of the byte stream; each non-empty piece between two 0x00
    bytes ends as exactly one of `frames_ok` or one error counter. A piece longer than
    MAX_WIRE - 1 bytes counts once as `overflow` when its 64th byte arrives.
    """

    def __init__(self, check: CheckFn | None = None) -> None:
        self._check = check
        self._pending = bytearray()
        self._skipping = False
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)

    def resync(self) -> None:
        """Drop a partial frame and everything up to the next delimiter."""
        self._pending.clear()
        self._skipping = True

    def feed(self, data: bytes | bytearray | Iterable[int]) -> list[RawFrame]:
        data = bytes(data)
        out: list[RawFrame] = []
        start, n = 0, len(data)
        while start <= n:
            z = data.find(0, start)
            chunk = data[start:] if z < 0 else data[start:z]
            if not self._skipping:
                self._pending += chunk
                if len(self._pending) > MAX_WIRE - 1:
                    self.counters["overflow"] += 1
                    self._pending.clear()
                    self._skipping = True
            if z < 0:
                break
            if self._skipping:
                self._skipping = False
            elif self._pending:
                frame = self._finish(self._pending)
                if frame is not None:
                    out.append(frame)
            self._pending = bytearray()
            start = z + 1
        return out

    def _finish(self, piece: bytearray) -> RawFrame | None:
        c = self.counters
        raw = _cobs_decode(piece)
        if raw is None:
            c["bad_cobs"] += 1
            return None
        if len(raw) < 4:
            c["bad_length"] += 1
            return None
        got = raw[-2] | (raw[-1] << 8)
        if crc16(memoryview(raw)[:-2]) != got:
            c["bad_crc"] += 1
            return None
        plen = len(raw) - 4
        verdict = self._check(raw[0], plen) if self._check else "ok"
        if verdict != "ok":
            c[verdict] += 1
            return None
        c["frames_ok"] += 1
        return RawFrame(raw[0], raw[1], bytes(raw[2:-2]), got)
