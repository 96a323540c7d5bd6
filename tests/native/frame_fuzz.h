// The framing fuzz shared by tests/test_avr_frame.py and tests/test_avr_frame_take.py: the CRC's
// check values, then 3,000 frames (every id, wrong and too long lengths, zero-heavy, 0xFF-heavy
// and random payloads) encoded and fed to the parser whole, corrupted (a flipped bit, a
// truncation, a lost delimiter, junk first, a zero inside, a resync), every output, counter and
// accepted frame mixed into acc. The includer defines feed_all: how the parser is fed.
#pragma once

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
static void feed_all(const uint8_t* p, uint8_t n);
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
static void frame_fuzz(uint8_t* payload, uint8_t* out) {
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
}
