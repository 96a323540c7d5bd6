// A digest of everything the planner returns over random and adversarial target sequences
// (creeps, jumps, reversals, ramps, multiples of 2^16 steps, limit changes, both APIs), and of
// udiv_q16 over edge and random operands. Built by tests/test_stepper.py twice: natively (the
// digest must equal the one of the planner before its AVR speed-ups, bit for bit) and for the
// ATmega2560, run in simavr (its asm paths must give the host's digest).
// Usage (host): stepper_check NSEQ -> prints the digest in hex. AVR: NSEQ from -DNSEQ, on USART0.
// -DCHECK_C: every plan_moving of the split API is also run by plan_moving_c on a copy of the
// planner, and the calls whose segment or planner state differ are counted (a second line:
// calls, differences): plan_moving's assembly on the AVR against the C++, call by call.
#include <stdint.h>
#include <string.h>

// The planner's own translation unit, for its internal helpers (div_small, mulhi_16x32).
#include "stepper.cpp"
#include "check_io.h"
#ifndef __AVR__
#include <stdlib.h>
#endif

using namespace wrist;

namespace {
CheckXorshift g_s{2463534242u};
uint32_t rnd() { return g_s.next(); }
uint32_t ru(uint32_t n) { return rnd() % n; }
uint32_t g_acc = 0;
#ifdef CHECK_C
uint32_t g_calls = 0, g_differ = 0;
#endif
void mix(uint32_t v) { g_acc = ((g_acc << 5) | (g_acc >> 27)) ^ v ^ (g_acc >> 11); }

// Limits and timing: the device's, make_limits() over wide ranges, or raw ones (small a: the
// period at k = 1 beyond 16 bits; k_max above the reciprocal table).
void make_cfg(StepperLimits& l, StepperTiming& t) {
  static const uint16_t kTicks[] = {1000, 1000, 1000, 500, 2000, 800};
  const uint16_t tick = kTicks[ru(6)];
  t = make_timing(16000000UL, tick);
  if (ru(4) == 0) {
    t.step_high = static_cast<uint16_t>(1 + ru(300));
    t.step_low_min = static_cast<uint16_t>(ru(300));
    t.dir_setup = static_cast<uint16_t>(ru(1000));
    const uint32_t lo = 3u * (t.step_high + t.dir_setup);
    t.window = static_cast<uint16_t>(lo + ru(30000u - lo + 1u));
  }
  const uint32_t kind = ru(8);
  if (kind < 5) {
    const uint32_t v = 20u + (rnd() >> (14 + ru(18)));
    const uint32_t a = 100u + (rnd() >> (4 + ru(28)));
    l = make_limits(v, a, tick, t);
  } else if (kind == 5) {
    l = make_limits(30000UL, 4000000UL, tick, t);
  } else {
    uint32_t a = 1u + (rnd() >> (10 + ru(22)));
    uint32_t k = 1u + (rnd() >> (19 + ru(13)));
    while (k > 1 && static_cast<uint64_t>(a) * k * (k - 1) / 2 >= (1ull << 30)) --k;
    l = StepperLimits{a, static_cast<uint16_t>(k)};
  }
}

void one_sequence() {
  StepperLimits lim;
  StepperTiming tim;
  make_cfg(lim, tim);
  const int32_t start = ru(2) ? static_cast<int32_t>(ru(200)) : static_cast<int32_t>(rnd() >> 2) - 0x20000000;
  StepPlanner p;
  p.reset(start);
  const bool split = ru(2);
  const uint16_t len = static_cast<uint16_t>(20 + ru(ru(4) ? 300 : 2000));
  const uint32_t pat = ru(7);
  int32_t tgt = start, vel = 0;
  const int32_t amp = static_cast<int32_t>(1u + (rnd() >> (12 + ru(20))));
  uint16_t hold = 0;
  for (uint16_t i = 0; i < len; ++i) {
    switch (pat) {
      case 0:  // jumps, held a while
        if (hold-- == 0) {
          hold = static_cast<uint16_t>(ru(50));
          tgt = start + static_cast<int32_t>(ru(2u * static_cast<uint32_t>(amp) + 1u)) - amp;
        }
        break;
      case 1:  // slow creep
        if (ru(3) == 0) tgt += static_cast<int32_t>(ru(3)) - 1;
        break;
      case 2:  // ramps of random speeds, reversing
        if (ru(60) == 0) vel = static_cast<int32_t>(ru(2u * static_cast<uint32_t>(amp) + 1u)) - amp;
        tgt += vel >> 6;
        break;
      case 3:  // jitter with rare big jumps
        tgt += static_cast<int32_t>(ru(9)) - 4;
        if (ru(100) == 0) tgt += static_cast<int32_t>(ru(100001)) - 50000;
        break;
      case 4:  // multiples of 2^16 steps (the target velocity's 16 bits wrap)
        if (ru(200) == 0)
          tgt += (ru(2) ? 1 : -1) * static_cast<int32_t>(65536u * (1u + ru(3)));
        else if (ru(4) == 0)
          tgt += static_cast<int32_t>(ru(5)) - 2;
        break;
      case 5:  // short moves and reversals
        if (ru(40) == 0) tgt = start + static_cast<int32_t>(ru(40)) - 20;
        break;
      default:  // ramps with jitter
        if (ru(60) == 0) vel = static_cast<int32_t>(ru(2u * static_cast<uint32_t>(amp) + 1u)) - amp;
        tgt += (vel >> 4) + static_cast<int32_t>(ru(5)) - 2;
        break;
    }
    if (ru(500) == 0) make_cfg(lim, tim);
    StepSegment s{0, 0, 0, 0};
    if (split) {
      if (!p.has_limits(lim, tim)) p.set_limits(lim, tim, StepPlanner::period_at_k1(lim, tim));
      if (p.at_rest_on(tgt))
        p.rest(tgt);
      else {
#ifdef CHECK_C
        StepPlanner q = p;
        s = p.plan_moving(tgt);
        const StepSegment c = q.plan_moving_c(tgt);
        ++g_calls;
        if (memcmp(&p, &q, sizeof p) != 0 || s.first != c.first || s.period != c.period || s.count != c.count ||
            s.dir != c.dir)
          ++g_differ;
#else
        s = p.plan_moving(tgt);
#endif
      }
    } else {
      s = p.plan(tgt, lim, tim);
    }
    mix(s.first);
    mix(s.period);
    mix(s.count);
    mix(static_cast<uint32_t>(s.dir));
    mix(static_cast<uint32_t>(p.position()));
    mix(p.frac());
    mix(static_cast<uint32_t>(p.velocity_q16()));
    mix(p.speed_index());
    mix(static_cast<uint32_t>(p.last_edge()));
  }
}

void udiv_all(uint32_t count) {
  // Edges: the largest quotient, the largest divisors, divisors of one and of whole steps.
  static const uint32_t kD[] = {1u, 2u, 3u, 255u, 256u, 16000u, 16001u, 65535u, 65536u, 65537u,
                                0xFFFFFFu, 0x1000000u, 0x3FFFFFFFu, 0x40000000u, 0x7FFFFFFEu, 0x7FFFFFFFu};
  for (uint8_t i = 0; i < sizeof kD / sizeof kD[0]; ++i) {
    const uint32_t d = kD[i];
    const uint64_t top = static_cast<uint64_t>(d) << 16;
    const uint32_t nmax = top - 1u > 0xFFFFFFFFull ? 0xFFFFFFFFu : static_cast<uint32_t>(top - 1u);
    mix(udiv_q16(0, d));
    mix(udiv_q16(nmax, d));
    mix(udiv_q16(nmax - (nmax >> 1), d));
    mix(udiv_q16(d, d));
    mix(udiv_q16(d - 1u, d));
  }
  for (uint32_t i = 0; i < count; ++i) {
    uint32_t d = rnd() >> (1 + ru(31));
    if (d == 0) d = 1;
    const uint64_t top = static_cast<uint64_t>(d) << 16;
    uint32_t n = rnd();
    if (n >= top) n = static_cast<uint32_t>(n % top);
    if (ru(8) == 0) n = top - 1u > 0xFFFFFFFFull ? 0xFFFFFFFFu : static_cast<uint32_t>(top - 1u);
    mix(udiv_q16(n, d));
  }
}
// The reciprocal-table division and the 16 x 16 product against plain arithmetic (both
// compilers), every divisor, edge and random dividends.
bool helpers_ok(uint16_t count) {
  bool ok = true;
  for (uint16_t k = 2; k <= kRecipMax; ++k) {
    const uint16_t ns[] = {0, 1, static_cast<uint16_t>(k - 1u), k, static_cast<uint16_t>(k + 1u), 16000, 65535,
                           static_cast<uint16_t>(65535u - 65535u % k), static_cast<uint16_t>(65535u - 65535u % k - 1u)};
    for (uint8_t i = 0; i < sizeof ns / sizeof ns[0]; ++i) ok &= div_small(ns[i], k) == ns[i] / k;
    for (uint16_t i = 0; i < count; ++i) {
      const uint16_t n = static_cast<uint16_t>(rnd() >> 16);
      ok &= div_small(n, k) == n / k;
      ok &= div_small(static_cast<uint16_t>(n - n % k), k) == n / k;
    }
  }
  for (uint16_t i = 0; i < 64u * count; ++i) {
    const uint16_t a = static_cast<uint16_t>(rnd()), b = static_cast<uint16_t>(rnd() >> 16);
    ok &= mul_uu16(a, b) == static_cast<uint32_t>(a) * b;
  }
  return ok;
}

// Creeps of m = 1..256 whole steps a window from rest (periods floor(W / m) from the reciprocal
// table), and lattice speeds k = 1..256 (floor(P1 / k)), for several windows.
void table_sweep(uint8_t windows) {
  for (uint8_t w = 0; w < windows; ++w) {
    StepperTiming tim = make_timing(16000000UL, 1000);
    if (w) tim.window = static_cast<uint16_t>(3u * (tim.step_high + tim.dir_setup) + ru(30000u - 3u * (tim.step_high + tim.dir_setup)));
    StepPlanner p;
    p.reset(0);
    const StepperLimits creep{0x1000000u + ru(0x1000000u), 1};  // a > 256 steps: every m creeps
    int32_t tgt = 0;
    for (uint16_t m = 1; m <= 256; ++m) {
      tgt += m;
      const StepSegment s = p.plan(tgt, creep, tim);
      mix(s.first);
      mix(s.period);
      mix(s.count);
    }
    StepperLimits lat{tim.window + 1u + ru(0x10000u), 256};  // P1 < 2^16
    while (static_cast<uint64_t>(lat.a_q16) * 256u * 255u / 2u >= (1ull << 30)) lat.a_q16 >>= 1;
    if (lat.a_q16 <= tim.window) continue;
    p.reset(0);
    for (uint16_t i = 0; i < 300; ++i) {
      const StepSegment s = p.plan(INT32_C(1) << 20, lat, tim);
      mix(s.first);
      mix(s.period);
      mix(s.count);
      mix(p.speed_index());
    }
  }
}
}  // namespace

int main(int argc, char** argv) {
#ifdef __AVR__
  (void)argc;
  (void)argv;
  const uint32_t nseq = NSEQ;
#else
  const uint32_t nseq = argc > 1 ? static_cast<uint32_t>(strtoul(argv[1], 0, 10)) : 100;
#endif
  check_begin();
  if (!helpers_ok(static_cast<uint16_t>(nseq < 100u ? nseq : 100u))) check_puts("helpers differ\n");
  udiv_all(nseq * 10u);
  table_sweep(static_cast<uint8_t>(nseq < 16u ? nseq : 16u));
  for (uint32_t i = 0; i < nseq; ++i) one_sequence();
  check_hex32_line(g_acc);
#ifdef CHECK_C
  check_hex32(g_calls);
  check_put(' ');
  check_hex32_line(g_differ);
#endif
  check_end();
  return 0;
}
