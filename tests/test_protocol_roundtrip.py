"""Hypothesis round trips of every message through the Python codec, scaling and range
errors, and the parameter table."""
from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wristctl.link import frame, messages, params
from wristctl.link.scaling import round_away

SPECS = messages.specs()


def _raw_field(f):
    if f.enum:
        return st.sampled_from(sorted(messages.enum_values(f.enum).values()))
    lo, hi = f.raw_range
    return st.integers(lo, hi)


def raw_fields(s):
    parts = {f.name: (st.lists(_raw_field(f), min_size=f.count, max_size=f.count) if f.array else _raw_field(f))
             for f in s.fields}
    if s.var_name:
        parts[s.var_name] = st.lists(st.tuples(*[_raw_field(f) for f in s.var_fields]),
                                     min_size=s.var_min, max_size=s.var_max)
    return st.fixed_dictionaries(parts)


@pytest.mark.parametrize("s", SPECS, ids=lambda s: s.name)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), seq=st.integers(0, 255))
def test_round_trip_every_message(s, data, seq):
    raw = data.draw(raw_fields(s))
    payload = messages.pack_raw(s.name, **raw)
    assert messages.unpack_raw(s.name, payload) == raw
    si = messages.unpack(s.name, payload)
    assert messages.pack(s.name, **si) == payload  # raw -> SI -> raw is exact
    wire = messages.encode(s.name, seq, **si)
    assert len(wire) == messages.wire_size(s.name, len(raw[s.var_name]) if s.var_name else None) <= frame.MAX_WIRE
    assert b"\x00" not in wire[:-1] and wire[-1] == 0
    [msg] = messages.MessageDecoder("both").feed(wire)
    assert (msg.name, msg.seq, msg.fields) == (s.name, seq, si)


SCALED = [(s, f) for s in SPECS for f in s.fields if f.scale]


@pytest.mark.parametrize("s, f", SCALED, ids=lambda x: getattr(x, "name", ""))
@settings(max_examples=40, deadline=None)
@given(u=st.floats(0.0, 1.0))
def test_si_values_round_to_half_an_lsb(s, f, u):
    lo, hi = f.raw_range
    x = (lo + u * (hi - lo)) / f.scale
    raw = {g.name: ([0] * g.count if g.array else (min(messages.enum_values(g.enum).values()) if g.enum else 0))
           for g in s.fields}
    si = messages.unpack_raw(s.name, messages.pack_raw(s.name, **raw))
    si = messages.unpack(s.name, messages.pack_raw(s.name, **si))
    si[f.name] = [x] * f.count if f.array else x
    back = messages.unpack(s.name, messages.pack(s.name, **si))[f.name]
    back = back[0] if f.array else back
    assert abs(back - x) <= 0.5 / f.scale + 1e-12


def test_rounding_is_symmetric():
    assert [round_away(v) for v in (0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 0.49, -0.49)] == [1, 2, 3, -1, -2, -3, 0, 0]


def test_range_errors_are_clear():
    with pytest.raises(messages.ProtocolError, match=r"feedback.ulnar_radial = 2.5 rad is out of range -2 .. 1.99994 rad"):
        messages.encode("feedback", 0, capture_us=0, ulnar_radial=2.5, flexion_extension=0.0, quality=1.0)
    with pytest.raises(messages.ProtocolError, match="quality = 1.5 1 is out of range 0 .. 1"):
        messages.encode("feedback", 0, capture_us=0, ulnar_radial=0.0, flexion_extension=0.0, quality=1.5)
    with pytest.raises(messages.ProtocolError, match="must be finite"):
        messages.encode("feedback", 0, capture_us=0, ulnar_radial=math.nan, flexion_extension=0.0, quality=1.0)
    with pytest.raises(messages.ProtocolError, match="14 entries, allowed 1 .. 13"):
        messages.encode("targets", 0, t0_us=0, dt_us=1, points=[(0.0, 0.0)] * 14)
    with pytest.raises(messages.ProtocolError, match="not a controller; known: smc-paper, smc-sgn, smc, pid"):
        messages.encode("start_trajectory", 0, controller="lqr")
    with pytest.raises(messages.ProtocolError, match="unknown field.*quality2.*missing field.*quality"):
        messages.encode("feedback", 0, capture_us=0, ulnar_radial=0.0, flexion_extension=0.0, quality2=1.0)
    with pytest.raises(messages.ProtocolError, match="unknown message 'helo'"):
        messages.encode("helo", 0)
    with pytest.raises(messages.ProtocolError, match="payload of 3 bytes, expected 9"):
        messages.unpack("feedback", b"abc")
    with pytest.raises(frame.FrameError, match="seq"):
        messages.encode("arm", 256)


def test_enums_decode_to_names_and_flags_to_bits():
    wire = messages.encode("nack", 1, req_seq=1, req_id=4, error="out_of_range", detail=0x0501)
    [m] = messages.MessageDecoder().feed(wire)
    assert m["error"] == "out_of_range"
    mask = (1 << 0) | (1 << 6)
    assert messages.flag_names("fault", mask) == ["feedback_watchdog", "estop"]
    # a value from a newer firmware stays a number instead of failing the frame
    [m] = messages.MessageDecoder().feed(messages.encode_raw("nack", 1, req_seq=1, req_id=4, error=200, detail=0))
    assert m["error"] == 200


@given(st.sampled_from(sorted(params.PARAMS)), st.floats(0.0, 1.0))
@settings(max_examples=200, deadline=None)
def test_params_round_trip_within_range(name, u):
    p = params.param(name)
    v = p.min + u * (p.max - p.min)
    if p.type == "int":
        v = round(v)
    raw = p.to_raw(v)
    assert p.min_raw <= raw <= p.max_raw
    assert abs(p.from_raw(raw) - v) <= 0.5 / p.scale + 1e-9
    assert p.to_raw(p.from_raw(raw)) == raw


def test_param_errors_are_clear():
    with pytest.raises(params.ParamError, match=r"watchdog.feedback_ms = 5 ms is out of range 10 .. 10000 ms"):
        params.param("watchdog.feedback_ms").to_raw(5)
    with pytest.raises(params.ParamError, match="expected an integer"):
        params.param("watchdog.feedback_ms").to_raw(20.5)
    with pytest.raises(params.ParamError, match="did you mean .*smc_paper.p1"):
        params.param("smc_paper.pl")
    with pytest.raises(params.ParamError, match="unknown parameter id 0x9999"):
        params.param(0x9999)
    assert params.param(0x0101).name == "smc_paper.p1"
