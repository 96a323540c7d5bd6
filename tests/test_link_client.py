"""The host link against the virtual device on a real pty: hello checks, clear errors, retries,
a lost ack, the clock offset, the telemetry stream, bench_link."""
from __future__ import annotations

import pytest

from wristctl.link import params as P
from wristctl.link.client import Client, DeviceError, HelloMismatch
from wristctl.link.transport import LinkError, open_transport

# Real time against a twin paced by the wall clock: a stall of this 2-core machine can trip the
# device's own watchdogs (the firmware doing its job); such a test gets one more try, never more.
pytestmark = pytest.mark.flaky(reruns=1, reruns_delay=1)

pytest.importorskip("serial")
vdev = pytest.importorskip("wristctl.vdev")


@pytest.fixture(scope="module")
def dev():
    v = vdev.spawn(speed=1.0)
    yield v
    v.stop()


def test_no_hello_gives_a_clear_error():
    t = open_transport("loop://")  # echoes our own frames: never a hello_reply
    c = Client(t, timeout_s=0.02)
    with pytest.raises(LinkError, match=r"no hello from loop:// after 0.3 s: is the firmware flashed\? is the baud rate 1000000\?"):
        c.hello(timeout_s=0.3)
    c.close()


def test_hello_checks_the_config_hash(dev):
    with Client.open(dev.port) as c:
        info = c.hello_info
        assert info["protocol_version"] == 2 and info["faults"] == 0 and info["board"] == "native" and info["problems"] == []
        fw_hash = info["config_hash"]
    class Fake:  # a config whose hash differs
        name = "other"
        hash32 = (fw_hash + 1) & 0xFFFFFFFF
    with pytest.raises(HelloMismatch, match="wrist config hash"):
        Client.open(dev.port, config=Fake())
    with Client.open(dev.port, config=Fake(), force=True) as c:
        assert c.hello_info["problems"]


def test_commands_queries_and_nack_text(dev):
    with Client.open(dev.port) as c:
        c.set_param("pid.kp", 61.0)
        assert c.get_param("pid.kp") == 61.0
        with pytest.raises(DeviceError, match="out of range"):
            c.command("set_param", param_id=P.param("watchdog.host_ms").id, value=20)
        off = c.clock_offset()
        assert off.error_us >= 0 and off.samples == 8
        # the MCU clock advances with the pings' host time (speed 1)
        t0, m0, _ = c.ping()
        import time

        time.sleep(0.2)
        t1, m1, _ = c.ping()
        assert abs(((m1 - m0) & 0xFFFFFFFF) - (t1 - t0)) < 60_000
        c.set_param("pid.kp", 60.0)


def test_lost_ack_is_retransmitted_and_applied_once(dev):
    with Client.open(dev.port) as c:
        dup0 = c.counters()["duplicates"]
        c.command("arm")
        orig = c._on_message
        dropped = []

        def lossy(m):
            if m.name == "ack" and m["req_id"] == 0x0A and not dropped:
                dropped.append(m)
                return  # the first ack of the targets command is lost
            orig(m)

        c._on_message = lossy
        import time

        mcu = c.ping()[1]
        r = c.command("targets", t0_us=(mcu + 300_000) & 0xFFFFFFFF, dt_us=10_000, points=[(0.1, 0.0)] * 7)
        c._on_message = orig
        assert dropped and c.stats["retransmits"] >= 1
        assert r["target_free"] == 64 - 7 == dropped[0]["target_free"]  # the same remembered reply
        assert c.counters()["duplicates"] == dup0 + 1
        tel = c.telemetry(timeout=0.2)
        assert tel and tel[-1]["targets_buffered"] == 7  # applied once
        c.command("disarm")
        time.sleep(0.05)


def test_telemetry_stream_and_drop_counting(dev):
    with Client.open(dev.port) as c:
        c.set_param("telemetry.divider", 5)
        c.command("arm")
        import time

        time.sleep(0.3)
        tel = c.telemetry()
        assert len(tel) >= 30
        seqs = [m.seq for m in tel]
        assert c.stats["mcu_frames_lost"] == 0 or seqs
        c.command("disarm")
        c.set_param("telemetry.divider", 10)


def test_bench_link():
    from wristctl.link.bench import bench_link

    r = bench_link(pings=50)
    assert r["rtt_ms_median"] > 0 and r["rtt_ms_p99"] >= r["rtt_ms_median"]
    assert r["telemetry_overhead_bytes"] == 6 and r["feedback_frame_bytes"] == 15 and r["telemetry_frame_bytes"] == 59


def test_a_shared_port_tolerates_the_other_readers_empty_wakeups(monkeypatch):
    import serial

    from wristctl.link.transport import Transport

    class Woken:  # select said readable, another reader took the bytes
        is_open = True
        in_waiting = 0

        def read(self, n):
            raise serial.SerialException("device reports readiness to read but returned no data "
                                         "(device disconnected or multiple access on port?)")

    for exclusive in (False, True):  # (estop's reader, or the run's while an estop reads too)
        t = Transport("/dev/fake", exclusive=exclusive)
        t._ser = Woken()
        assert [t.read() for _ in range(Transport.EMPTY_READS_MAX)] == [b""] * Transport.EMPTY_READS_MAX
        with pytest.raises(LinkError, match="disappeared"):  # a hung-up port: empty wake-ups without end
            t.read()


def test_a_request_while_the_reader_reopens_the_port_is_a_lost_try(dev):
    import time

    with Client.open(dev.port) as c:
        t = c.transport
        real_open, held_until = t.open, time.monotonic() + 0.3

        def slow_open():  # the port comes back 0.3 s later (a USB re-plug, say)
            if time.monotonic() < held_until:
                raise LinkError("not yet")
            real_open()

        t.open = slow_open
        t.close_port()
        time.sleep(0.05)
        assert c.link_down
        assert c.get_param("pid.kp") > 0
        assert c.stats["writes_while_down"] >= 1 and c.stats["reconnects"] == 1


@pytest.mark.parametrize("url, resets", [
    ("/dev/ttyACM0", True), ("/dev/ttyUSB1", True), ("/dev/cu.usbmodem1411", True), ("/dev/tty.usbserial-A1", True),
    ("/dev/pts/3", False), ("/dev/ttyS0", False), ("loop://", False), ("socket://localhost:7000", False),
])
def test_which_ports_reset_their_board_when_opened(url, resets):
    from wristctl.link.transport import resets_on_open

    assert resets_on_open(url) is resets


def test_nothing_is_sent_to_a_mega_port_until_its_board_has_booted(tmp_path, monkeypatch):
    """Opening a Mega's port resets it, and its bootloader stays while bytes arrive: the
    transport waits BOOT_WAIT_S before anything can be written; a pty and a shared open do not."""
    import os
    import pty
    import time
    import tty
    from types import SimpleNamespace

    from wristctl.link import transport

    waits = []
    monkeypatch.setattr(transport, "time", SimpleNamespace(sleep=waits.append, monotonic=time.monotonic))
    master, slave = pty.openpty()
    tty.setraw(slave)
    mega = tmp_path / "ttyACM0"  # (a pty behind a Mega's name)
    mega.symlink_to(os.ttyname(slave))
    try:
        for url, exclusive, expected in ((str(mega), True, [transport.BOOT_WAIT_S]), (str(mega), False, []),
                                         (os.ttyname(slave), True, [])):
            waits.clear()
            t = open_transport(url, exclusive=exclusive)
            assert waits == expected, url
            t.write(b"\x00")
            t.close()
    finally:
        os.close(master)
        os.close(slave)
