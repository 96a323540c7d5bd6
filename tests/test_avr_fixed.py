"""The fixed-point core's AVR code paths (fixed.h: mulk_raw, mulf_raw, mulh16, sat_add32/sub32, rshr32, sat_shl32, mul_u16k_raw, mul_ss16/us16/uu16, hi16_round with
the unrolled constant shifts) give the same bits as the host's, run cycle by cycle in simavr:
a checksum over edge cases and 20,000 random operands per shift, on both compilers."""
from __future__ import annotations

import re


from avr_check import needs_avr, run_avr, run_host  # tests/avr_check.py

pytestmark = needs_avr

SRC = r"""
#include "fixed.h"
#include "check_io.h"
using namespace wrist;
static CheckLcg st{12345u};
static uint32_t rnd() { return st.next(); }
static uint32_t acc = 0;
static inline void mix(int32_t v) { acc = ((acc << 5) | (acc >> 27)) ^ static_cast<uint32_t>(v); }
template <int S> void one(int32_t x, int16_t k) {
  mix(mulk_raw<S>(x, k)); mix(rshr32<S>(x)); mix(sat_shl32<S>(x));
  mix(mul_u16k_raw<S>(static_cast<uint16_t>(x), k)); mix(sar32<S>(x));
  mix(static_cast<int32_t>(shl32<S>(static_cast<uint32_t>(x))));
  mix(mul_ss16(static_cast<int16_t>(x), k)); mix(mul_us16(static_cast<uint16_t>(x >> 8), k));
  mix(static_cast<int32_t>(mul_uu16(static_cast<uint16_t>(x >> 3), static_cast<uint16_t>(k))));
  mix(mulh16(x, k)); mix(mulf_raw<(S < 8 ? S + 8 : S)>(x, k)); mix(hi16_round(x));
  const int32_t y = static_cast<int32_t>(static_cast<uint32_t>(x) * 2654435761u) ^ (static_cast<int32_t>(k) << S);
  mix(sat_add32(x, y)); mix(sat_sub32(x, y)); mix(sat_add32(x, x)); mix(sat_sub32(x, -x));
  mix(mul_q15(static_cast<int16_t>(x), static_cast<int16_t>(k & 0x7FFF)));
  mix(mul_q15(static_cast<int16_t>(x >> 16), static_cast<int16_t>(-(k & 0x7FFF))));
}
#define ALL(x, k) one<0>(x, k); one<1>(x, k); one<2>(x, k); one<3>(x, k); one<5>(x, k); one<7>(x, k); \
  one<8>(x, k); one<9>(x, k); one<10>(x, k); one<11>(x, k); one<12>(x, k); one<13>(x, k); one<14>(x, k); \
  one<15>(x, k); one<16>(x, k); one<17>(x, k); one<19>(x, k); one<20>(x, k); one<21>(x, k); one<22>(x, k); \
  one<23>(x, k); one<24>(x, k); one<26>(x, k); one<29>(x, k); one<31>(x, k);
int main() {
  check_begin();
  const int32_t edge[] = {0, 1, -1, 2147483647, -2147483647 - 1, 1073741824, -1073741824, 65535, 65536,
                          -65536, 32767, -32768, 8388607, -8388608, 16383, -16385};
  const int16_t kedge[] = {0, 1, -1, 32767, -32768, 16384, -16384, 255, -256};
  for (unsigned i = 0; i < sizeof edge / sizeof edge[0]; ++i)
    for (unsigned j = 0; j < sizeof kedge / sizeof kedge[0]; ++j) { const int32_t x = edge[i]; const int16_t k = kedge[j]; ALL(x, k) }
  for (uint32_t n = 0; n < 20000u; ++n) {
    const uint32_t r = rnd();
    int32_t x = static_cast<int32_t>(rnd()) >> (r & 31u);
    const int16_t k = static_cast<int16_t>(static_cast<int32_t>(rnd()) >> (16u + ((r >> 5) & 15u)));
    if (r & 0x80000u) x = -x;
    ALL(x, k)
  }
  check_hex32_line(acc);
  check_end();
  return 0;
}
"""


def test_avr_fixed_point_matches_the_host_bit_for_bit(tmp_path):
    src = tmp_path / "fixed_check.cpp"
    src.write_text(SRC)
    want = run_host([src], tmp_path / "host").strip()
    out = run_avr([src], tmp_path / "avr.elf")
    got = re.findall(r"[0-9a-f]{8}", out)
    assert re.fullmatch(r"[0-9a-f]{8}", want) and got, (want, out)
    assert got[0] == want


HI16 = r"""
#include <stdio.h>
#include <stdint.h>
#include "fixed.h"
int main() {  // hi16_round(x) == floor(x / 2^16 + 1/2), clamped to int16
  uint32_t st = 7u, bad = 0;
  const int32_t edge[] = {0, 32767, 32768, -32768, -32769, 65535, 65536, -65536, 2147450879, 2147450880,
                          2147483647, -2147483647 - 1, -2147483647 + 32767};
  for (uint32_t n = 0; n < 200013u; ++n) {
    st = st * 1664525u + 1013904223u;
    const int32_t x = n < 13 ? edge[n] : static_cast<int32_t>(st) >> (st % 17u);
    int64_t want = (static_cast<int64_t>(x) + 32768) >> 16;
    if (want > 32767) want = 32767;
    if (wrist::hi16_round(x) != want) ++bad;
  }
  printf("%u\n", bad);
  return 0;
}
"""


def test_hi16_round_is_the_rounded_high_word(tmp_path):
    src = tmp_path / "hi16.cpp"
    src.write_text(HI16)
    assert run_host([src], tmp_path / "hi16").strip() == "0"
