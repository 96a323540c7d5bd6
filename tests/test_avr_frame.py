"""The framing's AVR code paths (frame.h/frame.cpp: the CRC table step and loop, encode_frame's
CRC + COBS loop, FrameParser's copy, in-place COBS and check) give the same bytes, frames and
counters as the host's C++, run cycle by cycle in simavr: a checksum over encode_frame of 3,000
payloads (lengths 0..kMaxPayload, zero-heavy, 0xFF-heavy and random bytes) and the parser fed
those frames whole, split at random points, corrupted (a flipped byte, a truncation, a lost
delimiter, a run of junk), with every counter and every accepted frame's id, seq, payload and
crc mixed in. Also prints the cycles of one FEEDBACK frame through the parser and of one
53-byte encode on the AVR (Timer1 at clk/1), for the record."""
from __future__ import annotations

import re


from avr_check import CORE, needs_avr, run_avr, run_host  # tests/avr_check.py

pytestmark = needs_avr

SRC = r"""
#include "frame_fuzz.h"  // tests/native: the fuzz, and rx, rnd, mix, acc
static void feed_all(const uint8_t* p, uint8_t n) {  // in up to three pieces
  const uint8_t* end = p + n;
  while (p != end) {
    const uint8_t k = static_cast<uint8_t>(rnd() % 3u == 0 ? (rnd() % (end - p)) + 1u : (end - p));
    const uint8_t* piece_end = p + k;
    while (rx.feed(p, piece_end)) got_frame();
  }
}
int main() {
  check_begin();
#ifdef __AVR__
  TCCR1B = _BV(CS10);
#endif
  uint8_t payload[proto::kMaxPayload], out[proto::kMaxWire + 8];
  frame_fuzz(payload, out);
  check_hex32(acc);
  check_put('\n');
  // cycles: one FEEDBACK frame through the parser (whole), one 53-byte encode
  for (uint8_t i = 0; i < 9; ++i) payload[i] = static_cast<uint8_t>(0x31 + 17 * i);
  const uint8_t w = encode_frame(0x0B, 7, payload, 9, out);
  const uint8_t* p = out;
  uint16_t t0 = check_now();
  const bool ok = rx.feed(p, out + w);
  uint16_t t1 = check_now();
  check_put(ok ? 'F' : 'f'); check_put(' '); check_hex32(static_cast<uint16_t>(t1 - t0)); check_put('\n');
  for (uint8_t i = 0; i < 53; ++i) payload[i] = static_cast<uint8_t>(i % 5u ? 0x40 + i : 0);
  t0 = check_now();
  encode_frame(0x86, 9, payload, 53, out);
  t1 = check_now();
  check_put('E'); check_put(' '); check_hex32(static_cast<uint16_t>(t1 - t0)); check_put('\n');
  check_end();
  return 0;
}
"""


def test_avr_framing_matches_the_host_bit_for_bit(tmp_path):
    src = tmp_path / "frame_check.cpp"
    src.write_text(SRC)
    want = run_host([src, CORE / "frame.cpp"], tmp_path / "host").split()[0]
    out = run_avr([src, CORE / "frame.cpp"], tmp_path / "avr.elf")
    got = re.findall(r"[0-9a-f]{8}", out)
    assert re.fullmatch(r"[0-9a-f]{8}", want) and got, (want, out)
    assert got[0] == want
    m = re.search(r"F ([0-9a-f]{8})", out)
    assert m, out  # the FEEDBACK frame was accepted on the AVR
    e = re.search(r"E ([0-9a-f]{8})", out)
    print(f"AVR cycles: feed(FEEDBACK frame) {int(m.group(1), 16)}, encode_frame(53 bytes) {int(e.group(1), 16)}")
