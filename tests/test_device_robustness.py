"""10^6 random bytes and 10^5 corrupted command frames into the native device: no crash, no
command applied, every bad piece counted (the same counts as the Python decoder), hello right after."""
from __future__ import annotations

import random

import pytest

from wristctl.link import messages as M
from wristctl.link import params as P

vdev = pytest.importorskip("wristctl.vdev")


def _snapshot(d):
    return (d.state, d.faults, d.targets_buffered, d.eeprom(), [d.param_raw(p.id) for p in P.PARAMS.values()])


def _check_after(d, py, stream_counters_before):
    dec = M.MessageDecoder()
    d.read()
    d.feed(b"\x00" + M.encode("hello", 7, protocol_version=M.PROTOCOL_VERSION))
    r = dec.feed(d.read())
    assert [m.name for m in r] == ["hello_reply"] and r[0]["req_seq"] == 7


def test_random_bytes():
    rng = random.Random(4)
    d = vdev.NativeDevice()
    before = _snapshot(d)
    data = bytes(rng.getrandbits(8) for _ in range(1_000_000))
    py = M.MessageDecoder("host->mcu")
    valid = py.feed(data)
    assert valid == []  # (fixed seed: the stream holds no valid frame)
    for i in range(0, len(data), 4096):
        d.feed(data[i:i + 4096])
        if i % 65536 == 0:
            d.run(1, trace=False)
    c = d.counters()
    for k, v in py.counters.items():
        assert c[k] == v, k
    assert sum(c[k] for k in ("bad_cobs", "bad_length", "bad_crc", "overflow", "unknown_id")) > 3000
    d.feed(b"\x00")
    assert _snapshot(d) == before
    _check_after(d, py, c)


def _corrupt(rng, frame: bytes) -> bytes:
    kind = rng.randrange(4)
    body = bytearray(frame[:-1])  # without the delimiter
    if kind == 0:  # single bit flip (not into a zero: that would split the frame in two valid pieces)
        i = rng.randrange(len(body))
        body[i] ^= 1 << rng.randrange(8)
        if body[i] == 0:
            body[i] = 0x55
    elif kind == 1:  # truncation
        body = body[: rng.randrange(1, len(body))]
    elif kind == 2:  # bad length with a valid CRC: re-frame a payload with a byte more or less
        from wristctl.link.frame import cobs_decode, encode_frame

        raw = cobs_decode(bytes(body))
        payload = raw[2:-2]
        grow = (rng.random() < 0.5 or not payload) and len(payload) < 58
        payload = payload + b"\x01" if grow else payload[:-1]
        return encode_frame(raw[0], raw[1], payload)
    else:  # a wrong-direction id with a valid CRC
        from wristctl.link.frame import encode_frame

        return encode_frame(rng.choice([0x81, 0x84, 0x86, 0x99, 0x00 + 0x70]), 1, b"\x00" * 4)
    return bytes(body) + b"\x00"


def test_corrupted_frames():
    rng = random.Random(5)
    d = vdev.NativeDevice()
    before = _snapshot(d)
    kp = P.param("pid.kp")
    cmds = [
        M.encode("arm", 1), M.encode("estop", 2), M.encode("set_param", 3, param_id=kp.id, value=kp.to_raw(99.0)),
        M.encode("param_save", 4), M.encode("start_trajectory", 5, controller="pid"),
        M.encode("targets", 6, t0_us=1000, dt_us=1000, points=[(0.1, 0.0)] * 13),
        M.encode("clear_fault", 7, mask=0xFFFF), M.encode("param_load", 8, source="defaults"),
    ]
    chunks = [_corrupt(rng, rng.choice(cmds)) for _ in range(100_000)]
    data = b"".join(chunks)
    py = M.MessageDecoder("host->mcu")
    assert py.feed(data) == []  # none of them is a valid frame
    for i in range(0, len(data), 8192):
        d.feed(data[i:i + 8192])
    d.run(5, trace=False)
    c = d.counters()
    bad = sum(c[k] for k in ("bad_cobs", "bad_length", "bad_crc", "overflow", "unknown_id"))
    for k, v in py.counters.items():
        assert c[k] == v, k
    assert bad >= 99_000 and c["frames_ok"] == 0
    assert _snapshot(d) == before  # nothing applied: idle, no fault, no targets, EEPROM and params unchanged
    _check_after(d, py, c)
