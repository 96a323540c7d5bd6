"""Device::rx_bytes' receive steps (FrameParser::take for a chunk inside a frame, end_piece for
a chunk that ends with its delimiter, feed for the rest) give the same frames and counters as
feed() alone: test_avr_frame's fuzz (frames whole and split at random points, corrupted,
truncated, junk, resync), fed through those steps on the AVR and on the host, against feed()
alone on the host, every counter and accepted frame's id, seq, payload and crc mixed in."""
from __future__ import annotations

import re


from avr_check import CORE, needs_avr, run_avr, run_host  # tests/avr_check.py

pytestmark = needs_avr

SRC = r"""
#include "frame_fuzz.h"  // tests/native: the fuzz, and rx, rnd, mix, acc
// Device::rx_bytes' steps: take(), end_piece() when the chunk ends with a delimiter, else feed()
static void rx_bytes(const uint8_t* p, uint8_t n) {
#ifdef VIA_TAKE
  const uint8_t k = rx.take(p, n);
  if (k == n) return;
  if (k + 1 == n && p[k] == 0) {
    if (rx.end_piece()) got_frame();
    return;
  }
  p += k;
  n = static_cast<uint8_t>(n - k);
#endif
  const uint8_t* end = p + n;
  while (p != end && rx.feed(p, end)) got_frame();
}
static void feed_all(const uint8_t* p, uint8_t n) {  // in pieces of random sizes
  const uint8_t* end = p + n;
  while (p != end) {
    const uint8_t k = static_cast<uint8_t>(rnd() % 2u == 0 ? (rnd() % (end - p)) + 1u : (end - p));
    rx_bytes(p, k);
    p += k;
  }
}
int main() {
  check_begin();
  uint8_t payload[proto::kMaxPayload], out[proto::kMaxWire + 8];
  frame_fuzz(payload, out);
  check_hex32(acc);
  check_put('\n');
  check_end();
  return 0;
}
"""


def test_take_and_end_piece_match_feed_bit_for_bit(tmp_path):
    src = tmp_path / "take_check.cpp"
    src.write_text(SRC)
    want = run_host([src, CORE / "frame.cpp"], tmp_path / "host").split()[0]
    host = run_host([src, CORE / "frame.cpp"], tmp_path / "host_take", ("-O2", "-DVIA_TAKE")).split()[0]
    out = run_avr([src, CORE / "frame.cpp"], tmp_path / "avr.elf", ("-std=gnu++14", "-Os", "-DVIA_TAKE"))
    got = re.findall(r"[0-9a-f]{8}", out)
    assert re.fullmatch(r"[0-9a-f]{8}", want) and got, (want, out)
    assert host == want
    assert got[0] == want
