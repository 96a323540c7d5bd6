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
#include "frame.h"
#include "check_io.h"
using namespace wrist;
static CheckXorshift st{2463534242u};
static uint32_t rnd() { return st.next(); }
static uint32_t acc = 0;
static void mix(uint32_t v) { acc = ((acc << 5) | (acc >> 27)) ^ v; acc *= 2654435761u; }

static FrameParser rx(proto::Accept::kBoth);
static void mix_counters() {
  const FrameCounters& c = rx.counters();
  mix(c.frames_ok); mix(c.bad_cobs); mix(c.bad_length); mix(c.bad_crc); mix(c.overflow); mix(c.unknown_id);
}
static void got_frame() {
  mix(rx.id()); mix(rx.seq()); mix(rx.payload_len()); mix(rx.crc());
  for (uint8_t i = 0; i < rx.payload_len(); ++i) mix(rx.payload()[i]);
}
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
static const uint8_t kIds[] = {0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x0A, 0x0B, 0x0B, 0x0B, 0x0E, 0x81, 0x86, 0x86, 0x88, 0x42};
static uint8_t payload_len_for(uint8_t id) {
  switch (id) {
    case 0x01: case 0x03: case 0x0E: return 2;
    case 0x02: return 4;
    case 0x04: return 6;
    case 0x06: return 1;
    case 0x0A: return static_cast<uint8_t>(10 + 4 * (rnd() % 13u));
    case 0x0B: return 9;
    case 0x81: return 27;
    case 0x86: return 53;
    case 0x88: return 37;
    default: return static_cast<uint8_t>(rnd() % (proto::kMaxPayload + 1u));
  }
}
int main() {
  check_begin();
#ifdef __AVR__
  TCCR1B = _BV(CS10);
#endif
  uint8_t payload[proto::kMaxPayload], out[proto::kMaxWire + 8];
  // check value of the CRC
  const uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  mix(crc16(check, 9));
  for (unsigned b = 0; b < 256; ++b) mix(crc16_update(static_cast<uint16_t>(b * 257u), static_cast<uint8_t>(b)));
  for (uint16_t n = 0; n < 3000; ++n) {
    const uint8_t id = kIds[rnd() & 15u];
    uint8_t len = payload_len_for(id);
    if (rnd() % 16u == 0) len = static_cast<uint8_t>(rnd() % 64u);  // wrong for the id, or too long
    const uint8_t kind = static_cast<uint8_t>(rnd() & 3u);
    for (uint8_t i = 0; i < len && i < proto::kMaxPayload; ++i) {
      const uint32_t r = rnd();
      payload[i] = kind == 0 ? static_cast<uint8_t>(r) : kind == 1 ? static_cast<uint8_t>((r & 3u) ? 0 : r)
                 : kind == 2 ? static_cast<uint8_t>((r & 3u) ? 0xFF : r) : static_cast<uint8_t>(r & 1u);
    }
    const uint8_t seq = static_cast<uint8_t>(rnd());
    const uint8_t w = encode_frame(id, seq, payload, len, out);
    mix(w);
    for (uint8_t i = 0; i < w; ++i) mix(out[i]);
    if (w == 0) continue;
    mix(crc16(payload, len, static_cast<uint16_t>(rnd())));
    const uint8_t how = static_cast<uint8_t>(rnd() % 8u);
    if (how == 1) out[rnd() % (w - 1u)] ^= static_cast<uint8_t>(1u << (rnd() & 7u));  // a flipped bit
    if (how == 2) { feed_all(out, static_cast<uint8_t>(rnd() % w)); feed_all(out + w - 1, 1); mix_counters(); continue; }  // truncated
    if (how == 3) { feed_all(out, static_cast<uint8_t>(w - 1)); mix_counters(); continue; }  // its delimiter lost: runs into the next
    if (how == 4) {  // junk of up to 80 nonzero bytes first
      uint8_t junk[80];
      const uint8_t k = static_cast<uint8_t>(rnd() % 80u);
      for (uint8_t i = 0; i < k; ++i) junk[i] = static_cast<uint8_t>(rnd() | 1u);
      feed_all(junk, k);
    }
    if (how == 5) out[rnd() % (w - 1u)] = 0;  // a zero inside
    if (how == 6) rx.resync();
    feed_all(out, w);
    mix_counters();
  }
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
