"""The telemetry frame's AVR emitter (device.cpp: tel_frame_avr, the fields' conversions, CRC and
COBS in assembly, no payload buffer) writes the same bytes as the portable path (tel_frame_c:
sat16_rshr into a payload, then encode_frame), run in simavr: 20,000 frames whose fields are
random, at the saturation and rounding edges of sat16_rshr<14> and <11> (each +-2), INT32_MIN /
MAX, zero-heavy (COBS codes), in and out of the fault state, compared byte for byte on the AVR,
and a checksum of all of them equal to the host's (the portable path, natively). Also prints the
cycles of one frame by each path on the AVR (Timer1 at clk/1)."""
from __future__ import annotations

import re


from avr_check import CORE, needs_avr, run_avr, run_host  # tests/avr_check.py

pytestmark = needs_avr

SRC = r"""
#include "device.cpp"
#include "check_io.h"
using namespace wrist;
static CheckXorshift st{2463534242u};
static uint32_t rnd() { return st.next(); }
static uint32_t acc = 0;
static void mix(uint32_t v) { acc = ((acc << 5) | (acc >> 27)) ^ v; acc *= 2654435761u; }
static const int32_t kEdges[] = {
  0, 1, -1, 8192, -8192, 1024, -1024, 16384, -16384, 2048, -2048,
  (32768L << 14) - 8192, -(32768L << 14) - 8192, (32768L << 11) - 1024, -(32768L << 11) - 1024,
  (32767L << 14), -(32768L << 14), (32767L << 11), -(32768L << 11),
  2147483647L, -2147483647L - 1, 2147483647L - 8191, 2147483647L - 1023,
};
static int32_t val() {
  const uint32_t k = rnd() & 7u;
  if (k < 3) {
    const uint32_t e = rnd() % (sizeof(kEdges) / sizeof(kEdges[0]));
    return static_cast<int32_t>(static_cast<uint32_t>(kEdges[e]) + (rnd() % 5u) - 2u);
  }
  if (k == 3) return static_cast<int32_t>(rnd());
  if (k == 4) return static_cast<int32_t>((rnd() & 0xFFFFu) - 32768u) << (rnd() % 17u);
  if (k == 5) return static_cast<int32_t>(rnd() & 0xFF00FF00u);
  if (k == 6) return 0;
  return static_cast<int32_t>(rnd() & 0x00FFC000u) - 0x800000;
}
static AxisRef ref[2];
static TickOutput o;
static int32_t steps[4];
static uint8_t a[proto::kMaxWire + 4], b[proto::kMaxWire + 4];
static TelSrc make() {
  for (int i = 0; i < 2; ++i) { ref[i].pos.raw = val(); ref[i].vel.raw = val(); }
  for (int i = 0; i < 2; ++i) { o.force[i].raw = val(); o.sigma[i].raw = val(); o.theta[i].raw = val(); o.omega[i].raw = val(); }
  for (int i = 0; i < 4; ++i) { o.tension[i].raw = val(); steps[i] = val(); }
  const uint32_t k = rnd();
  const uint8_t state = static_cast<uint8_t>((k & 3u) == 0 ? static_cast<uint8_t>(State::kFault) : (k >> 2) % 4u);
  const uint16_t faults = static_cast<uint16_t>((k & 8u) ? 0 : rnd());
  const uint16_t targets = static_cast<uint16_t>((k & 16u) ? (rnd() & 0x40u) : rnd());
  return TelSrc{&ref[0].pos.raw, &o, steps, static_cast<uint32_t>(val()), faults, targets, state, static_cast<uint8_t>(rnd())};
}
int main() {
  check_begin();
#ifdef __AVR__
  TCCR1B = _BV(CS10);
#endif
  uint16_t bad = 0;
  for (uint16_t n = 0; n < 20000; ++n) {
    const TelSrc s = make();
    const uint8_t wb = tel_frame_c(s, b);
#ifdef __AVR__
    const uint8_t wa = tel_frame_avr(s, a);
    if (wa != wb) ++bad;
    for (uint8_t i = 0; i < wb; ++i) if (a[i] != b[i]) { ++bad; break; }
#endif
    mix(wb);
    for (uint8_t i = 0; i < wb; ++i) mix(b[i]);
  }
  check_hex32(acc);
  check_put(' ');
  check_hex32(bad);
  check_put('\n');
#ifdef __AVR__
  const TelSrc s = make();
  uint16_t t0 = check_now();
  tel_frame_avr(s, a);
  uint16_t t1 = check_now();
  tel_frame_c(s, b);
  uint16_t t2 = check_now();
  check_put('A'); check_put(' '); check_hex32(static_cast<uint16_t>(t1 - t0)); check_put(' '); check_hex32(static_cast<uint16_t>(t2 - t1)); check_put('\n');
#endif
  check_end();
  return 0;
}
"""


def _core_sources():
    return [str(p) for p in sorted(CORE.glob("*.cpp")) if p.name != "device.cpp"]


def test_avr_telemetry_emitter_matches_the_portable_path(tmp_path):
    src = tmp_path / "tel_check.cpp"
    src.write_text(SRC)
    want = run_host([src, *_core_sources()], tmp_path / "host").split()
    out = run_avr([src, *_core_sources()], tmp_path / "avr.elf",
                  ("-std=gnu++14", "-Os", "-ffunction-sections", "-fdata-sections", "-Wl,--gc-sections"))
    m = re.search(r"([0-9a-f]{8}) ([0-9a-f]{8})", out)
    assert m, out
    assert m.group(2) == "00000000", out  # no frame differs between the asm and the C on the AVR
    assert m.group(1) == want[0], (want, out)  # and the AVR's frames are the host's
    t = re.search(r"A ([0-9a-f]{8}) ([0-9a-f]{8})", out)
    assert t, out
    print(f"AVR cycles: tel_frame_avr {int(t.group(1), 16)}, tel_frame_c {int(t.group(2), 16)}")
