"""The device's in-place transmit interface (tx_ring, tx_ready_end, tx_sent_to: what the AVR's
UDRE interrupt uses, no copy) gives the same bytes, in the same order, with the same drops and
the same tx_pending as the copying one (tx_read): two devices fed the same frames and ticks
(telemetry every tick, ping replies, hello/arm), one drained by tx_read(k), the other by a
simulated interrupt reading up to k bytes from the ring up to the published end, k random per
step from 0 (the ring fills: drops) to 120, over 20,000 steps and several seeds."""
from __future__ import annotations

import shutil
import subprocess

import pytest
from avr_check import build_host, core_sources  # tests/avr_check.py

SRC = r"""
#include <stdio.h>
#include <stdlib.h>
#include "device.h"
#include "frame.h"
using namespace wrist;
static uint64_t st;
static uint32_t rnd() { st ^= st << 13; st ^= st >> 7; st ^= st << 17; return static_cast<uint32_t>(st >> 11); }
static Device a, b;
int main(int argc, char** argv) {
  st = 88172645463325252ull + static_cast<uint64_t>(argc > 1 ? atoi(argv[1]) : 0) * 0x9E3779B97F4A7C15ull;
  DeviceBoard board{};
  board.mcu_clock_hz = 16000000u;
  board.board = static_cast<uint8_t>(proto::Board::kNative);
  a.init(board);
  b.init(board);
  uint8_t rd = 0;  // the simulated interrupt's index
  uint8_t end = 0;
  uint32_t now = 1000, bytes = 0, seq = 0;
  uint8_t wire[proto::kMaxWire];
  const auto feed = [&](uint8_t n) { a.rx_bytes(wire, n, now); b.rx_bytes(wire, n, now); };
  proto::Hello h;
  h.protocol_version = proto::kProtocolVersion;
  feed(encode_message(h, static_cast<uint8_t>(++seq), wire));
  feed(encode_message(proto::Arm{}, static_cast<uint8_t>(++seq), wire));
  for (uint32_t step = 0; step < 20000; ++step) {
    const uint32_t r = rnd() % 100u;
    if (r < 40) feed(encode_message(proto::Ping{now}, static_cast<uint8_t>(++seq), wire));
    if (r < 10) feed(encode_message(proto::Ping{rnd()}, static_cast<uint8_t>(++seq), wire));
    if (rnd() % 3u) { a.tick(now); b.tick(now); now += 1000; }
    const bool starved = (step % 700u) >= 600u;  // the link stalls now and then: the ring fills, frames are dropped
    const uint16_t k = starved ? static_cast<uint16_t>(rnd() % 3u) : static_cast<uint16_t>((rnd() & 1u) ? rnd() % 121u : rnd() % 40u);
    uint8_t buf[128];
    const uint16_t n = a.tx_read(buf, k);
    // b: publish, the interrupt sends up to k bytes, then the board's next pass frees them
    const uint8_t e = b.tx_ready_end();
    if (static_cast<uint8_t>(e - rd) < static_cast<uint8_t>(end - rd)) { printf("END BACK %u\n", step); return 1; }
    end = e;
    uint16_t m = 0;
    while (m < k && rd != end) {
      if (m >= n || b.tx_ring()[rd] != buf[m]) { printf("BYTE %u %u\n", step, m); return 1; }
      ++rd;
      ++m;
    }
    b.tx_sent_to(rd);
    if (m != n) { printf("COUNT %u %u %u\n", step, m, n); return 1; }
    if (a.tx_pending() != b.tx_pending() || a.tx_dropped() != b.tx_dropped()) { printf("STATE %u\n", step); return 1; }
    bytes += n;
  }
  printf("ok %u %u\n", bytes, a.tx_dropped());
  return 0;
}
"""


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs g++")
def test_in_place_transmit_matches_tx_read(tmp_path):
    src = tmp_path / "tx_inplace.cpp"
    src.write_text(SRC)
    exe = build_host([src, *core_sources()], tmp_path / "tx_inplace")
    for seed in range(4):
        r = subprocess.run([str(exe), str(seed)], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and r.stdout.startswith("ok"), r.stdout + r.stderr
        _, sent, dropped = r.stdout.split()
        assert int(sent) > 100000 and int(dropped) > 0, r.stdout  # the ring ran full as well as empty
