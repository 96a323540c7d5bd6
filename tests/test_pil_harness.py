"""The PIL twin: the real AVR image in simavr, a pty per run, bytes and steps measured in cycles."""
from __future__ import annotations

import os
import shutil
import termios
import time
import tty
from pathlib import Path

import pytest

from wristctl import pil
from wristctl.link import frame, messages


def ping(seq: int, t: int) -> bytes:
    return frame.encode_frame(messages.spec("ping").id, seq, messages.pack("ping", host_time_us=t))

pytestmark = pytest.mark.skipif(
    shutil.which("avr-g++") is None or not Path("/usr/lib/x86_64-linux-gnu/libsimavr.a").exists(),
    reason="needs gcc-avr and libsimavr-dev")


@pytest.fixture(scope="module")
def elf() -> Path:
    e = pil.build_avr()
    pil.build_pil()
    return e


def open_pty(path: str) -> int:
    fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    tty.setraw(fd)
    attrs = termios.tcgetattr(fd)
    attrs[3] &= ~termios.ECHO
    termios.tcsetattr(fd, termios.TCSANOW, attrs)
    return fd


def read_until(fd: int, n: int, timeout: float = 20.0) -> bytes:
    got = b""
    deadline = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        try:
            got += os.read(fd, 4096)
        except BlockingIOError:
            time.sleep(0.002)
    return got


def pong_of(got: bytes) -> list[dict]:
    dec = messages.MessageDecoder("mcu->host")
    return [m.fields for m in dec.feed(got) if m.name == "pong"]


def test_publishes_its_own_pty_and_the_device_answers(elf):
    with pil.start_pil(elf) as p:
        assert p.port == p.pty and p.pty.startswith("/dev/pts/") and os.path.exists(p.pty)
        assert not (os.path.islink("/tmp/simavr-uart0") and os.readlink("/tmp/simavr-uart0") == p.pty)
        assert p.pose_socket and os.path.exists(p.pose_socket)
        fd = open_pty(p.pty)
        try:
            time.sleep(0.05)  # the firmware enables RX a few ms into the simulation
            frames = [ping(seq, 0x00FF0100 + seq) for seq in range(5)]
            garbage = b"\x11\x22\x00"  # a bad frame in between is counted and dropped
            wire = frames[0] + garbage + b"".join(frames[1:])
            os.write(fd, wire)
            got = b""
            deadline = time.monotonic() + 20
            while len(pong_of(got)) < 5 and time.monotonic() < deadline:
                got += read_until(fd, 1, timeout=0.2)
            pongs = pong_of(got)
            assert [q["host_time_us"] for q in pongs] == [0x00FF0100 + s for s in range(5)]
        finally:
            os.close(fd)
        s = p.summary()
    assert s["uart_bytes_to_mcu"] >= len(wire) and s["uart_bytes_from_mcu"] >= len(got)
    final = p.final
    assert final and final["boots"] == 1 and final["plant"] is True


def test_two_harnesses_in_parallel_do_not_collide(elf):
    a = pil.start_pil(elf)
    b = pil.start_pil(elf)
    try:
        assert a.pty != b.pty and a.pose_socket != b.pose_socket
        fa, fb = open_pty(a.pty), open_pty(b.pty)
        time.sleep(0.05)
        os.write(fa, ping(1, 111))
        os.write(fb, ping(2, 222))
        ga = gb = b""
        deadline = time.monotonic() + 20
        while (not pong_of(ga) or not pong_of(gb)) and time.monotonic() < deadline:
            ga += read_until(fa, 1, timeout=0.1)
            gb += read_until(fb, 1, timeout=0.1)
        assert [q["host_time_us"] for q in pong_of(ga)] == [111]
        assert [q["host_time_us"] for q in pong_of(gb)] == [222]
        os.close(fa)
        os.close(fb)
    finally:
        a.close()
        b.close()


def test_idle_image_ram_and_ticks(elf):
    s = pil.run_pil(100, elf=elf)
    assert s["boots"] == 1 and s["control_ticks"] >= 90 and s["tick_overruns"] == 0
    assert s["steps_total"] == 0 and s["dm542_violations"] == 0
    assert 0 < s["stack_max_bytes"] < 1024
    assert s["ram_bytes_max"] == s["ram_static_bytes"] + s["stack_max_bytes"] <= 4096
    assert s["tick_isr_cycles_max"] <= 60


# Real time against the simavr twin paced by the wall clock: one more try, never more.
pytestmark = [*(pytestmark if isinstance(pytestmark, list) else [pytestmark]), pytest.mark.flaky(reruns=1, reruns_delay=1)]
