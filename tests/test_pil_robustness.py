"""The protocol robustness tests (bounded subset) against the real AVR image in the PIL twin:
10^4 random bytes and 10^3 corrupted frames through the pty; the firmware neither crashes
nor resets nor acts on any of it, counts the bad pieces exactly as the host's decoder counts
the same bytes (every counter), and answers hello afterwards.
Streams are seeded (the same bytes every run)."""
from __future__ import annotations

import random
import shutil
import sys
import time
from pathlib import Path

import pytest

from wristctl import pil
from wristctl.link.client import Client
from wristctl.link.transport import Transport

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parent / "native"))
import test_protocol_robustness as rob  # noqa: E402

pytestmark = pytest.mark.skipif(
    shutil.which("avr-g++") is None or not Path("/usr/lib/x86_64-linux-gnu/libsimavr.a").exists(),
    reason="needs gcc-avr and libsimavr-dev")


def test_random_bytes_and_corrupted_frames_then_hello():
    elf = pil.build_avr()
    pil.build_pil()
    rng = random.Random(20240612)
    junk = rng.randbytes(10_000) + b"\x00"
    bad = b"".join(rob.bad_frame(rng, rob.KINDS[i % len(rob.KINDS)]) for i in range(1_000))
    with pil.start_pil(elf, pose=False) as p:
        t = Transport(p.port)
        t.open()
        c = Client(t)
        try:
            c.hello(force=True)
            before = c.counters()
            wire = junk + bad
            for i in range(0, len(wire), 256):  # about half the line rate (1 Mbaud: 100 bytes/ms)
                t.write(wire[i:i + 256])
                time.sleep(0.005)
            # all of it reaches the firmware (simavr paces the pty by the baud rate)
            deadline = time.monotonic() + 60
            while p.summary()["uart_bytes_to_mcu"] < len(junk) + len(bad) and time.monotonic() < deadline:
                time.sleep(0.05)
            # Counted exactly as the host's decoder counts the same bytes (frames, bad COBS,
            # lengths, CRCs, overflows, unknown ids), whatever the pieces the UART ring hands on:
            # frames_ok also has the get_counters request itself; no byte lost on the way.
            after = c.counters()
            _, want = rob.python_decode(wire)
            got = {k: after[k] - before[k] for k in want}
            assert got == {**want, "frames_ok": want["frames_ok"] + 1}
            assert after["rx_overrun"] == before["rx_overrun"]
            info = c.hello(force=True)
            assert info["board"] == "avr-mega2560" and info["state"] == "idle"
            _, mcu_us, _ = c.ping()
            assert mcu_us > 0
        finally:
            c.close()
        s = p.summary()
    assert s["boots"] == 1 and not s["reset_cause"] & 0x08    # one boot, no watchdog reset
    assert s["uart_bytes_to_mcu"] >= len(junk) + len(bad)
    assert s["steps_total"] == 0                               # nothing was acted on


# Real time against the simavr twin paced by the wall clock: one more try, never more.
pytestmark = [*(pytestmark if isinstance(pytestmark, list) else [pytestmark]), pytest.mark.flaky(reruns=1, reruns_delay=1)]
