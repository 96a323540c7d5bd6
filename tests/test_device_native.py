"""The firmware's command layer and safety through the native device, in simulated time:
dispatch, acks/nacks, duplicates, target limits, watchdogs, faults, parameter storage."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wristctl.link import messages as M
from wristctl.link import params as P
from wristctl.link.client import _describe_nack

vdev = pytest.importorskip("wristctl.vdev")


class Dev:
    def __init__(self, observer="realistic"):
        self.d = vdev.NativeDevice(observer=observer)
        self.dec = M.MessageDecoder()
        self.seq = 0
        self.faults: list = []
        self.telemetry: list = []

    def frame(self, name, **f):
        self.seq = (self.seq + 1) & 0xFF
        return M.encode(name, self.seq, **f)

    def feed(self, data: bytes):
        self.d.feed(data)
        return self.collect()

    def collect(self):
        out = []
        for m in self.dec.feed(self.d.read()):
            if m.name == "telemetry":
                self.telemetry.append(m)
            elif m.name == "fault_report":
                self.faults.append(m)
            else:
                out.append(m)
        return out

    def tx(self, name, **f):
        r = self.feed(self.frame(name, **f))
        assert len(r) == 1, r
        return r[0]

    def run(self, n, feedback=False):
        for _ in range(n):
            if feedback:
                x = self.d.pose()
                self.d.feed(M.encode("feedback", 0, capture_us=self.d.now_us, ulnar_radial=float(x[0]),
                                     flexion_extension=float(x[1]), quality=1.0))
            self.d.run(1, trace=False)
        self.collect()

    def targets(self, t0, pts, dt_us=10_000):
        return self.tx("targets", t0_us=t0 & 0xFFFFFFFF, dt_us=dt_us, points=pts)

    def armed_running(self, hold_deg=10.0, seconds=0.5):
        assert self.tx("hello", protocol_version=M.PROTOCOL_VERSION).name == "hello_reply"
        assert self.tx("arm").name == "ack"
        t0 = self.d.now_us + 10_000
        pts = [(math.radians(hold_deg), 0.0)] * 13
        assert self.targets(t0, pts).name == "ack"
        assert self.tx("start_trajectory", controller="smc").name == "ack"
        return t0


def test_hello_and_queries():
    d = Dev()
    r = d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    assert r["state"] == "idle" and r["board"] == "native" and r["target_capacity"] == 64
    assert r["protocol_version"] == M.PROTOCOL_VERSION == 2
    bad = d.tx("hello", protocol_version=99)
    assert bad.name == "nack" and bad["error"] == "version_mismatch"
    v = d.tx("get_param", param_id=P.param("watchdog.host_ms").id)
    assert v["value"] == 500
    assert d.tx("get_param", param_id=0x7777)["error"] == "unknown_param"
    c = d.tx("get_counters")
    assert c["frames_ok"] == 5 and c["bad_crc"] == 0


def test_param_defaults_follow_the_config():
    """Config-backed parameters read back as the config's values (the block is generated from it)."""
    from wristctl.config import load_config

    cfg = load_config()
    d = Dev()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    for name, value in P.defaults(cfg).items():
        p = P.param(name)
        got = p.from_raw(d.tx("get_param", param_id=p.id)["value"])
        assert got == pytest.approx(value, rel=2e-3, abs=2.0 / 65536), name


def test_set_param_ranges_and_state():
    d = Dev()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    kp = P.param("pid.kp")
    assert d.tx("set_param", param_id=kp.id, value=kp.to_raw(70.0)).name == "ack"
    assert P.param("pid.kp").from_raw(d.tx("get_param", param_id=kp.id)["value"]) == 70.0
    r = d.tx("set_param", param_id=kp.id, value=kp.max_raw + 1)
    assert r["error"] == "out_of_range"
    ro = P.param("control.period_us")
    assert d.tx("set_param", param_id=ro.id, value=1000)["error"] == "readonly_param"
    d.armed_running()
    assert d.tx("set_param", param_id=kp.id, value=kp.to_raw(50.0))["error"] == "bad_state"


def test_param_save_load_and_bad_block():
    d = Dev()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    hold = P.param("watchdog.hold_ms")
    d.tx("set_param", param_id=hold.id, value=123)
    assert d.tx("param_save").name == "ack"
    d.tx("set_param", param_id=hold.id, value=456)
    assert d.tx("param_load", source="eeprom").name == "ack"
    assert d.tx("get_param", param_id=hold.id)["value"] == 123
    # power cycle: the saved block is loaded, no warning
    d.d.reset()
    d.dec = M.MessageDecoder()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    assert d.tx("get_param", param_id=hold.id)["value"] == 123
    assert d.d.faults == 0
    # corrupt one byte: defaults, and the params_default warning (does not block arming)
    img = d.d.eeprom()
    d.d.eeprom_write(20, bytes([img[20] ^ 0x40]))
    d.d.reset()
    d.dec = M.MessageDecoder()
    d.collect()
    assert d.faults and d.faults[-1]["fault"] == 7
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    assert d.tx("get_param", param_id=hold.id)["value"] == 300
    assert d.d.faults == 1 << 7 and d.d.state == "idle"
    assert d.tx("param_load", source="eeprom")["error"] == "eeprom"
    assert d.tx("arm").name == "ack"


def test_target_beyond_limit_is_refused_with_a_clear_error():
    d = Dev()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    d.tx("arm")
    t0 = d.d.now_us + 50_000
    pts = [(0.1, 0.0), (0.2, 0.0), (math.radians(55.0), 0.0), (0.3, 0.0)]
    r = d.targets(t0, pts)
    assert r.name == "nack" and r["error"] == "out_of_range" and r["detail"] == 2
    assert d.d.targets_buffered == 0  # nothing applied
    msg = _describe_nack("targets", r["error"], r["detail"], {"points": pts})
    assert "target 2" in msg and "+55.0 deg" in msg and "angle limit" in msg
    assert d.targets(t0, [(math.radians(49.9), math.radians(-49.9))]).name == "ack"


def test_lost_ack_never_applies_twice():
    d = Dev()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    d.tx("arm")
    f = d.frame("targets", t0_us=d.d.now_us + 100_000, dt_us=10_000, points=[(0.1, 0.0)] * 5)
    first = d.feed(f)
    assert first[0].name == "ack" and d.d.targets_buffered == 5
    # the ack was lost: the host sends 0x00 and the identical frame again, twice
    again = d.feed(b"\x00" + f)
    again2 = d.feed(b"\x00" + f)
    assert [m.fields for m in again] == [first[0].fields] == [m.fields for m in again2]
    assert d.d.targets_buffered == 5
    assert d.tx("get_counters")["duplicates"] == 2
    # a new command with the next seq is applied
    assert d.targets(d.d.now_us + 200_000, [(0.1, 0.0)]).name == "ack" and d.d.targets_buffered == 6
    # estop twice with the same seq: one latch, one fault report
    e = d.frame("estop")
    d.feed(e)
    d.feed(b"\x00" + e)
    assert sum(1 for m in d.faults if m["fault"] == 6) == 1


def test_run_follows_targets():
    d = Dev(observer="ideal")
    t0 = d.armed_running(hold_deg=0.0)
    # a ramp to 20 deg over 0.5 s, then hold, streamed ahead
    tp = np.arange(0, 1.3, 0.01)
    pos = np.radians(20.0) * np.minimum(tp / 0.5, 1.0)
    for i in range(0, len(tp), 13):
        seg = [(float(p), 0.0) for p in pos[i:i + 13]]
        while (r := d.targets(t0 + 130_000 + i * 10_000, seg)).name == "nack":
            assert r["error"] == "buffer_full"
            d.run(50, feedback=True)
    t_end = t0 + 130_000 + int(tp[-1] * 1e6)
    d.run((t_end - d.d.now_us) // 1000 - 20, feedback=True)
    assert d.d.state == "running", [m.fields for m in d.faults]
    assert d.d.pose()[0] == pytest.approx(math.radians(20.0), abs=math.radians(0.5))
    assert d.telemetry[-1]["reference"][0] == pytest.approx(math.radians(20.0), abs=1e-3)
    assert d.tx("stop").name == "ack" and d.d.state == "armed"


def test_feedback_watchdog_holds_then_relaxes():
    d = Dev()
    d.armed_running(hold_deg=0.0)
    d.run(150, feedback=True)
    assert d.d.state == "running"
    # stream targets so that only the camera is missing
    d.targets(d.d.now_us + 5_000, [(0.0, 0.0)] * 13, dt_us=50_000)
    stop_t = d.d.now_us
    d.run(199)
    assert d.d.state == "running"
    d.run(3)
    assert d.d.state == "fault"
    fr = [m for m in d.faults if m["fault"] == 0]
    assert fr and 0.199 <= fr[0]["value"] <= 0.203 and fr[0]["t_us"] - stop_t <= 202_000
    held = d.d.pins()["position"]
    d.run(250)  # hold_ms = 300
    assert d.d.pins()["position"] == held
    d.run(600)
    assert d.d.pins()["position"] == [0, 0, 0, 0]  # relaxed to the pretensioned rest
    np.testing.assert_allclose(d.d.tensions(), 1.0, atol=0.15)
    # latched until the host clears it; then idle
    assert d.tx("arm")["error"] == "fault_latched"
    assert d.tx("clear_fault", mask=1).name == "ack" and d.d.state == "idle"
    assert d.tx("arm").name == "ack"


def test_host_watchdog_within_its_time():
    d = Dev()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    for name in ("watchdog.feedback_ms", "watchdog.target_underrun_ms"):  # only the host watchdog can trip
        d.tx("set_param", param_id=P.param(name).id, value=10000)
    d.armed_running(hold_deg=5.0)
    for _ in range(50):  # the host alive: feedback every tick
        d.run(1, feedback=True)
    t_last = d.d.now_us
    d.run(500)
    assert d.d.state == "running"  # exactly 500 ms: not yet
    d.run(2)
    assert d.d.state == "fault" and d.d.faults & 2
    fr = [m for m in d.faults if m["fault"] == 1][0]
    assert fr["t_us"] - t_last <= 501_000
    d.run(1200)
    assert d.d.pins()["position"] == [0, 0, 0, 0] and d.d.pins()["enable"] == 1


def test_estop_and_underrun():
    d = Dev()
    d.armed_running(hold_deg=0.0)
    d.run(40, feedback=True)
    assert d.tx("estop").name == "ack" and d.d.state == "fault"
    d.run(400, feedback=True)
    assert d.d.pins()["enable"] == 0  # estop: relaxed, then disabled
    assert d.tx("start_trajectory", controller="smc")["error"] == "fault_latched"
    h = d.tx("hello", protocol_version=M.PROTOCOL_VERSION)  # (a host that comes later learns which fault)
    assert h["state"] == "fault" and M.flag_names("fault", h["faults"]) == ["estop"]
    d.tx("clear_fault", mask=0xFFFF)
    assert d.d.state == "idle" and d.tx("hello", protocol_version=M.PROTOCOL_VERSION)["faults"] == 0
    # underrun: the last target passes and nothing follows
    d.tx("arm")
    t0 = d.d.now_us + 10_000
    d.targets(t0, [(0.0, 0.0)] * 3)
    d.tx("start_trajectory", controller="smc")
    d.run(30 + 50, feedback=True)
    assert d.d.state == "running"
    d.run(10, feedback=True)
    assert d.d.state == "fault" and d.d.faults & (1 << 5)


def test_targets_rules():
    d = Dev()
    d.tx("hello", protocol_version=M.PROTOCOL_VERSION)
    assert d.targets(d.d.now_us + 10_000, [(0.0, 0.0)])["error"] == "bad_state"  # idle
    d.tx("arm")
    d.run(20)
    assert d.targets(d.d.now_us - 5_000, [(0.0, 0.0)])["error"] == "target_late"
    t0 = d.d.now_us + 10_000
    assert d.targets(t0, [(0.0, 0.0)] * 2).name == "ack"
    assert d.targets(t0, [(0.0, 0.0)])["error"] == "bad_field"  # not after the buffered ones
    for i in range(4):
        d.targets(t0 + 20_000 + i * 130_000, [(0.0, 0.0)] * 13)
    r = d.targets(t0 + 20_000 + 4 * 130_000, [(0.0, 0.0)] * 13)
    assert r["error"] == "buffer_full" and r["detail"] == 64 - 54
    assert d.tx("start_trajectory", controller=3).name == "ack"
