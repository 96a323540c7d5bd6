"""Device::tick(now, behind): a tick the board ran behind its period (firmware/avr/main.cpp) drops
the telemetry frame due at it, counted in tx_dropped, and changes nothing else: two devices fed the
same frames and ticks, one told `behind` on random ticks, give the same step targets every tick,
and the second sends exactly the telemetry frames it counted as dropped less."""
from __future__ import annotations

import shutil
import subprocess

import pytest
from avr_check import build_host, core_sources  # tests/avr_check.py

SRC = r"""
#include <stdio.h>
#include "device.h"
#include "frame.h"
using namespace wrist;
static Device a, b;
int main() {
  DeviceBoard board{};
  board.mcu_clock_hz = 16000000u;
  board.board = static_cast<uint8_t>(proto::Board::kNative);
  a.init(board);
  b.init(board);
  uint8_t wire[proto::kMaxWire], buf[256];
  uint32_t now = 1000, seq = 0, st = 12345u, behind_ticks = 0, bytes_a = 0, bytes_b = 0;
  const auto feed = [&](uint8_t n) { a.rx_bytes(wire, n, now); b.rx_bytes(wire, n, now); };
  proto::Hello h;
  h.protocol_version = proto::kProtocolVersion;
  feed(encode_message(h, static_cast<uint8_t>(++seq), wire));
  feed(encode_message(proto::Arm{}, static_cast<uint8_t>(++seq), wire));
  for (uint32_t k = 0; k < 3000; ++k) {
    if (k % 100u == 0) feed(encode_message(proto::Ping{now}, static_cast<uint8_t>(++seq), wire));  // the host watchdog
    st = st * 1664525u + 1013904223u;
    const bool behind = (st >> 28) < 3u;  // about one tick in five
    a.tick(now);
    b.tick(now, behind);
    behind_ticks += behind;
    for (int m = 0; m < 4; ++m)
      if (a.steps()[m] != b.steps()[m]) { printf("STEPS %u\n", k); return 1; }
    bytes_a += a.tx_read(buf, sizeof buf);
    bytes_b += b.tx_read(buf, sizeof buf);
    now += 1000;
  }
  // a telemetry frame on the wire: its payload and the framing's 6 bytes (frame.h)
  const unsigned wire_len = proto::Telemetry::kMaxSize + 6u;
  printf("%u %u %u %u %u %u\n", behind_ticks, a.tx_dropped(), b.tx_dropped(), bytes_a, bytes_b, wire_len);
  return 0;
}
"""


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_a_tick_behind_drops_its_telemetry_frame_and_nothing_else(tmp_path):
    src = tmp_path / "behind.cpp"
    src.write_text(SRC)
    exe = build_host([src, *core_sources()], tmp_path / "behind")
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60).stdout.split()
    assert len(out) == 6, out
    behind, dropped_a, dropped_b, bytes_a, bytes_b, telemetry_wire = map(int, out)
    # only a behind tick at which telemetry was due drops a frame (every telemetry.divider-th tick)
    assert behind > 300 and dropped_a == 0 and 0 < dropped_b <= behind
    assert bytes_a - bytes_b == dropped_b * telemetry_wire
