"""Golden frames (protocol/vectors/frames.json) byte for byte in both codecs, and COBS and
CRC against the PyPI packages `cobs` and `crc`."""
from __future__ import annotations

import json
import random
import sys
from pathlib import Path

import crc as crc_pkg
import pytest
from cobs import cobs as cobs_pkg

sys.path.insert(0, str(Path(__file__).parent / "native"))
import protocol_harness as native  # noqa: E402

from wristctl.link import frame, messages  # noqa: E402

VECTORS = json.loads((Path(__file__).parents[1] / "protocol/vectors/frames.json").read_text())
FRAMES = VECTORS["frames"]
IDS = [f"{v['message']}-{v['seq']}" for v in FRAMES]


def _as_lists(d):
    return {k: [list(x) if isinstance(x, (list, tuple)) else x for x in v] if isinstance(v, list) else v
            for k, v in d.items()}


def test_vectors_cover_every_message():
    assert {v["message"] for v in FRAMES} == {s.name for s in messages.specs()}


@pytest.mark.parametrize("v", FRAMES, ids=IDS)
def test_python_encodes_and_decodes_golden_frames(v):
    wire = bytes.fromhex(v["hex"])
    assert messages.encode(v["message"], v["seq"], **v["fields"]) == wire
    assert messages.encode_raw(v["message"], v["seq"], **v["raw"]) == wire
    [msg] = messages.MessageDecoder("both").feed(wire)
    assert (msg.name, msg.seq) == (v["message"], v["seq"])
    assert _as_lists(messages.unpack_raw(msg.id, messages.pack(v["message"], **msg.fields))) == v["raw"]


def test_cpp_decodes_golden_frames():
    stream = b"".join(bytes.fromhex(v["hex"]) for v in FRAMES)
    frames, counters = native.decode(stream, "both")
    assert counters["frames_ok"] == len(FRAMES) and sum(counters.values()) == len(FRAMES)
    for v, (i, seq, _, tokens) in zip(FRAMES, frames):
        assert (i, seq) == (messages.spec(v["message"]).id, v["seq"])
        assert tokens == [v["message"], *map(str, native.flatten_raw(v["message"], v["raw"]))]


def test_cpp_encodes_golden_frames():
    rows = [(messages.spec(v["message"]).id, v["seq"], native.flatten_raw(v["message"], v["raw"])) for v in FRAMES]
    assert [w.hex() if w else None for w in native.encode(rows)] == [v["hex"] for v in FRAMES]


def test_crc_check_value_in_both_codecs_and_the_crc_package():
    data = VECTORS["crc"]["input_ascii"].encode()
    want = int(VECTORS["crc"]["check"], 16)
    calc = crc_pkg.Calculator(crc_pkg.Crc16.IBM_3740)  # the `crc` package's name for CCITT-FALSE
    assert calc.checksum(data) == want == frame.crc16(data) == native.crc(data) == 0x29B1


def test_crc_random_data_against_the_crc_package():
    calc = crc_pkg.Calculator(crc_pkg.Crc16.IBM_3740)
    r = random.Random(4)
    blobs = [r.randbytes(r.randrange(0, 80)) for _ in range(300)]
    for b in blobs:
        assert frame.crc16(b) == calc.checksum(b)
    for b in blobs[:20]:
        assert native.crc(b) == calc.checksum(b)


@pytest.mark.parametrize("c", VECTORS["cobs"], ids=lambda c: c["data"][:12] or "empty")
def test_cobs_vectors(c):
    data, enc = bytes.fromhex(c["data"]), bytes.fromhex(c["encoded"])
    assert cobs_pkg.encode(data) == enc == frame.cobs_encode(data)
    assert frame.cobs_decode(enc) == data == cobs_pkg.decode(enc)


def test_cobs_random_against_the_cobs_package():
    r = random.Random(5)
    for _ in range(2000):
        n = r.randrange(0, 700)
        data = bytes(r.choice((0, 0, 1, 0xFF, r.randrange(256))) for _ in range(n))
        enc = frame.cobs_encode(data)
        assert enc == cobs_pkg.encode(data)
        assert frame.cobs_decode(enc) == data
    for _ in range(3000):  # malformed blocks: refused exactly when the package refuses
        piece = bytes(r.randrange(1, 256) if r.random() > 0.3 else r.randrange(1, 8) for _ in range(r.randrange(1, 64)))
        try:
            want = cobs_pkg.decode(piece)
        except cobs_pkg.DecodeError:
            want = None
        try:
            got = frame.cobs_decode(piece)
        except frame.FrameError:
            got = None
        assert got == want, piece.hex()
