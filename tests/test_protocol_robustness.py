"""Robustness of both frame decoders (C++ wrist::FrameParser, Python FrameDecoder): random
bytes and corrupted frames never crash them, never yield a frame, are all counted (the same
way in both), and a valid frame right after is decoded. Full counts in both codecs:
10^6 random bytes, 10^5 corrupted frames. Seeds are fixed, so the streams are the same on
every run."""
from __future__ import annotations

import random
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "native"))
import protocol_harness as native  # noqa: E402

from wristctl.link import frame, messages  # noqa: E402

ERRORS = ("bad_cobs", "bad_length", "bad_crc", "overflow", "unknown_id")
H2M = [s for s in messages.specs() if s.dir == "host->mcu"]
M2H_IDS = [s.id for s in messages.specs() if s.dir == "mcu->host"]
UNUSED_IDS = [i for i in range(1, 256) if i not in {s.id for s in messages.specs()}]


def pieces(data: bytes) -> int:
    """Non-empty pieces that end (at a 0x00, or at their 64th byte): one counter each."""
    n = 0
    for p in data.split(b"\x00")[:-1]:
        if p:
            n += 1
    tail = data.rsplit(b"\x00", 1)[-1]
    return n + (1 if len(tail) >= frame.MAX_WIRE else 0)


def python_decode(data: bytes, chunk: int = 4096):
    dec = messages.MessageDecoder("host->mcu")
    out = []
    for i in range(0, len(data), chunk):  # chunked like a serial reader
        out += dec.feed(data[i:i + chunk])
    return out, dec.counters


def valid_frame(rng: random.Random) -> bytes:
    s = rng.choice(H2M)
    return messages.encode_raw(s.name, rng.randrange(256), **native.random_raw(s.name, rng))


def bad_frame(rng: random.Random, kind: str) -> bytes:
    good = valid_frame(rng)
    body = bytearray(good[:-1])
    if kind == "bitflip":
        i = rng.randrange(len(body))
        body[i] ^= 1 << rng.randrange(8)
        return bytes(body) + b"\x00"
    if kind == "truncate":
        return bytes(body[:rng.randrange(1, len(body))]) + b"\x00"
    if kind == "bad_length":
        s = rng.choice(H2M)
        sizes = set(range(s.min_size, s.max_size + 1, s.elem.size if s.elem else 1))
        n = rng.choice([k for k in range(0, frame.MAX_PAYLOAD + 1) if k not in sizes])
        return frame.encode_frame(s.id, 0, rng.randbytes(n))
    if kind == "unknown_id":
        return frame.encode_frame(rng.choice(UNUSED_IDS + M2H_IDS), 0, rng.randbytes(rng.randrange(0, 20)))
    if kind == "overflow":
        return bytes(rng.randrange(1, 256) for _ in range(rng.randrange(64, 160))) + b"\x00"
    raise AssertionError(kind)


KINDS = ("bitflip", "bitflip", "bitflip", "truncate", "truncate", "bad_length", "unknown_id", "overflow")


@pytest.fixture(scope="module")
def corrupted_stream():
    rng = random.Random(20240611)
    parts, goods, kinds = [], [], {k: 0 for k in KINDS}
    for i in range(100_000):
        kind = KINDS[i % len(KINDS)]
        kinds[kind] += 1
        parts.append(bad_frame(rng, kind))
        g = valid_frame(rng)
        goods.append(g)
        parts.append(g)
    return b"".join(parts), goods, kinds


def test_corrupted_frames_python(corrupted_stream):
    data, goods, kinds = corrupted_stream
    got, counters = python_decode(data)
    want = frame.FrameDecoder().feed(b"".join(goods))
    assert [(m.id, m.seq, m.crc) for m in got] == [(r.id, r.seq, r.crc) for r in want]
    assert counters["frames_ok"] == len(goods)
    assert sum(counters[k] for k in ERRORS) == pieces(data) - len(goods)
    assert counters["unknown_id"] == kinds["unknown_id"]
    assert counters["overflow"] == kinds["overflow"]
    assert counters["bad_length"] >= kinds["bad_length"]


def test_corrupted_frames_cpp_match_python(corrupted_stream):
    data, goods, _ = corrupted_stream
    frames, counters = native.decode(data, "host->mcu")
    want = frame.FrameDecoder().feed(b"".join(goods))
    assert [(i, s, c) for i, s, c, _ in frames] == [(r.id, r.seq, r.crc) for r in want]
    assert all(t[0] != "DECODE_FAIL" for *_, t in frames)
    _, py = python_decode(data)
    assert counters == py


@pytest.mark.parametrize("zero_density", [1 / 256, 1 / 12], ids=["uniform", "many-delimiters"])
def test_random_bytes_both_decoders(zero_density):
    rng = random.Random(7 if zero_density < 0.01 else 8)
    if zero_density < 0.01:
        garbage = rng.randbytes(1_000_000)
    else:
        raw = bytearray(rng.randbytes(1_000_000))
        for i in rng.sample(range(len(raw)), int(len(raw) * zero_density)):
            raw[i] = 0
        garbage = bytes(raw)
    hello = messages.encode("hello", 0, protocol_version=messages.PROTOCOL_VERSION)
    data = garbage + b"\x00" + hello  # the host's leading delimiter ends whatever came before
    got, py = python_decode(data, chunk=65536)
    assert [m.name for m in got] == ["hello"]
    assert py["frames_ok"] == 1
    assert sum(py[k] for k in ERRORS) == pieces(garbage + b"\x00")
    frames, cpp = native.decode(data, "host->mcu")
    assert [(i, s) for i, s, _, _ in frames] == [(0x01, 0)]
    assert cpp == py


def test_a_frame_cut_by_a_restart_costs_only_itself():
    tel = messages.encode_raw("telemetry", 9, **native.random_raw("telemetry", random.Random(1)))
    ack = messages.encode("ack", 10, req_seq=3, req_id=7, target_free=5)
    data = tel[17:] + ack + ack  # the host opened the port in the middle of a telemetry frame
    assert [m.name for m in messages.MessageDecoder().feed(data)] == ["ack", "ack"]
    frames, counters = native.decode(data, "mcu->host")
    assert len(frames) == 2 and counters["frames_ok"] == 2 and sum(counters[k] for k in ERRORS) == 1


def test_resync_drops_the_partial_frame():
    dec = messages.MessageDecoder("host->mcu")
    arm = messages.encode("arm", 1)
    assert dec.feed(arm[:3]) == []
    dec.resync()  # e.g. after a UART framing error
    assert dec.feed(arm[3:]) == []
    assert [m.name for m in dec.feed(arm)] == ["arm"]
