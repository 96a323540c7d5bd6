// Native checks of firmware/core/stepper.*: built and run by tests/test_stepper.py.
// Usage: test_stepper NAME  -> prints one JSON object, exit code 0 when the check passes.
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "stepper.h"

using wrist::StepPlanner;
using wrist::StepSegment;
using wrist::StepperLimits;
using wrist::StepperTiming;

namespace {

constexpr uint32_t kTimerHz = 16000000;
constexpr uint32_t kTickHz = 1000;
constexpr StepperTiming kTim = wrist::make_timing(kTimerHz, kTickHz);

int g_fail = 0;
char g_msg[512];

void fail(const char* fmt, long long a = 0, long long b = 0, long long c = 0) {
  if (!g_fail) snprintf(g_msg, sizeof g_msg, fmt, a, b, c);
  g_fail = 1;
}

// Runs a planner over a target sequence and checks every invariant on the way.
struct Run {
  StepPlanner p;
  StepperLimits lim;
  int64_t window_start = 0;  // absolute ticks of the current window
  int64_t last_edge = -1000000;
  int last_dir = 0;
  int64_t emitted = 0;   // sum of dir * count
  int32_t prev_v = 0;
  int64_t min_gap_same = 1 << 30, min_gap_rev = 1 << 30;
  int64_t max_spill = 0;
  int64_t edges = 0, reversals = 0;
  int32_t max_abs_v = 0;
  int32_t max_dv = 0;
  bool limits_changed = false;  // the lattice is re-quantized: one window may jump by 2 a

  explicit Run(const StepperLimits& l, int32_t start = 0) : lim(l), emitted(start) { p.reset(start); }

  StepSegment step(int32_t target) {
    const StepSegment s = p.plan(target, lim, kTim);
    const int32_t v = p.velocity_q16();
    const int32_t dv = v > prev_v ? v - prev_v : prev_v - v;
    if (dv > max_dv) max_dv = dv;
    const int32_t dv_max = static_cast<int32_t>(lim.a_q16) * (limits_changed ? 2 : 1);
    limits_changed = false;
    if (dv > dv_max) fail("velocity jump %lld > a %lld", dv, lim.a_q16);
    const int32_t av = v < 0 ? -v : v;
    if (av > max_abs_v) max_abs_v = av;
    const int32_t prev_av = prev_v < 0 ? -prev_v : prev_v;
    // Above the top speed only while braking down to it after the limits were lowered.
    if (av > static_cast<int32_t>(lim.a_q16 * lim.k_max) && av >= prev_av)
      fail("speed %lld above max %lld", av, lim.a_q16 * lim.k_max);
    prev_v = v;
    if (s.count) {
      if (s.dir != 1 && s.dir != -1) fail("bad dir %lld", s.dir);
      if (s.count >= 2 && s.period < kTim.step_high + kTim.step_low_min) fail("period %lld too short", s.period);
      for (int j = 0; j < s.count; ++j) {
        const int64_t t = window_start + s.first + static_cast<int64_t>(j) * s.period;
        const int64_t gap = t - last_edge;
        if (last_dir == s.dir) {
          if (gap < min_gap_same) min_gap_same = gap;
          if (gap < kTim.step_high + kTim.step_low_min) fail("same-direction gap %lld at %lld", gap, t);
        } else if (last_dir != 0) {
          ++reversals;
          if (gap < min_gap_rev) min_gap_rev = gap;
          if (gap < kTim.step_high + kTim.dir_setup) fail("reversal gap %lld at %lld", gap, t);
        }
        last_edge = t;
        last_dir = s.dir;
        ++edges;
      }
      const int64_t spill = s.first + static_cast<int64_t>(s.count - 1) * s.period - kTim.window;
      if (spill > max_spill) max_spill = spill;
      emitted += s.dir * s.count;
    }
    if (emitted != p.position()) fail("position %lld != emitted %lld", p.position(), emitted);
    window_start += kTim.window;
    return s;
  }

  void report(const char* name, const char* extra = "") const {
    printf("{\"test\":\"%s\",\"ok\":%s,\"msg\":\"%s\",\"edges\":%" PRId64 ",\"reversals\":%" PRId64
           ",\"min_gap_same\":%" PRId64 ",\"min_gap_rev\":%" PRId64 ",\"max_spill\":%" PRId64
           ",\"max_abs_v_q16\":%" PRId32 ",\"max_dv_q16\":%" PRId32 ",\"a_q16\":%" PRIu32 ",\"k_max\":%u%s}\n",
           name, g_fail ? "false" : "true", g_fail ? g_msg : "", edges, reversals, min_gap_same, min_gap_rev,
           max_spill, max_abs_v, max_dv, lim.a_q16, static_cast<unsigned>(lim.k_max), extra);
  }
};

uint32_t rng_state = 12345;
uint32_t rnd() {
  rng_state ^= rng_state << 13;
  rng_state ^= rng_state >> 17;
  rng_state ^= rng_state << 5;
  return rng_state;
}

int t_udiv() {
  for (int i = 0; i < 2000000; ++i) {
    const uint32_t d = 1u + (rnd() >> (rnd() % 31u));
    const uint64_t maxn = static_cast<uint64_t>(d) << 16;
    const uint32_t n = static_cast<uint32_t>((static_cast<uint64_t>(rnd()) * 4294967296ull + rnd()) %
                                             (maxn < 4294967296ull ? maxn : 4294967296ull));
    const uint16_t q = wrist::udiv_q16(n, d);
    if (q != n / d) {
      fail("udiv_q16(%lld, %lld) = %lld", n, d, q);
      break;
    }
  }
  printf("{\"test\":\"udiv\",\"ok\":%s,\"msg\":\"%s\"}\n", g_fail ? "false" : "true", g_fail ? g_msg : "");
  return g_fail;
}

// Point-to-point moves: reach the target exactly, never overshoot, come to rest.
int t_point_to_point() {
  const StepperLimits lim = wrist::make_limits(10000, 100000, kTickHz, kTim);
  const int32_t targets[] = {1, -1, 7, 200, -200, 3000, -3000, 12000, 0, 5, 16000, -16000};
  int32_t pos = 0;
  Run r(lim);
  int64_t windows = 0;
  for (int32_t tgt : targets) {
    const int32_t from = pos;
    int n = 0;
    while (true) {
      r.step(tgt);
      ++n;
      ++windows;
      const int32_t now = r.p.position();
      if ((tgt >= from && (now > tgt || now < from)) || (tgt < from && (now < tgt || now > from)))
        fail("overshoot: from %lld to %lld at %lld", from, tgt, now);
      if (now == tgt && r.p.velocity_q16() == 0 && r.p.frac() == 0) break;
      if (n > 20000) {
        fail("no convergence to %lld (at %lld)", tgt, now);
        break;
      }
    }
    // Time-optimality, loosely: no slower than 1.2x the continuous bang-bang time plus 5 windows.
    const double dist = tgt > from ? tgt - from : from - tgt;
    const double v = 10.0, a = 0.1;  // steps per window, steps per window^2
    const double t_opt = dist > v * v / a ? dist / v + v / a : 2.0 * __builtin_sqrt(dist / a);
    if (n > 1.2 * t_opt + 5) fail("slow move of %lld steps: %lld windows", static_cast<long long>(dist), n);
    pos = tgt;
    if (g_fail) break;
  }
  char extra[64];
  snprintf(extra, sizeof extra, ",\"windows\":%" PRId64, windows);
  r.report("point_to_point", extra);
  return g_fail;
}

// A continuously moving target (sinusoid, as the controller would send): bounded lag, and the
// pulses always keep the DM542 spacing, also through reversals.
int t_tracking() {
  const StepperLimits lim = wrist::make_limits(20000, 400000, kTickHz, kTim);
  Run r(lim);
  int32_t max_err = 0;
  for (int i = 0; i < 20000; ++i) {
    // 2000 steps amplitude, 0.5 Hz: peak 6.3 steps/ms, peak acceleration 0.02 steps/ms^2
    const int32_t tgt = static_cast<int32_t>(2000.0 * __builtin_sin(2.0 * 3.14159265358979 * 0.5 * i / 1000.0));
    r.step(tgt);
    if (i > 100) {
      const int32_t e = tgt - r.p.position();
      const int32_t ae = e < 0 ? -e : e;
      if (ae > max_err) max_err = ae;
    }
  }
  if (max_err > 12) fail("tracking error %lld steps", max_err);
  if (r.reversals < 19) fail("expected 20 reversals, saw %lld", r.reversals);
  char extra[64];
  snprintf(extra, sizeof extra, ",\"max_err_steps\":%" PRId32, max_err);
  r.report("tracking", extra);
  return g_fail;
}

// Random targets and random limit changes: every invariant holds, whatever the input.
int t_fuzz() {
  Run r(wrist::make_limits(10000, 100000, kTickHz, kTim));
  for (int i = 0; i < 400000 && !g_fail; ++i) {
    if (rnd() % 5000u == 0) {
      r.lim = wrist::make_limits(500u + rnd() % 40000u, 2000u + rnd() % 2000000u, kTickHz, kTim);
      r.limits_changed = true;
    }
    int32_t tgt;
    switch (rnd() % 4u) {
      case 0: tgt = static_cast<int32_t>(rnd() % 40001u) - 20000; break;
      case 1: tgt = r.p.position() + static_cast<int32_t>(rnd() % 5u) - 2; break;
      case 2: tgt = r.p.position(); break;
      default: tgt = r.p.position() - r.p.velocity_q16() / 65536 * 3; break;
    }
    const int hold = 1 + static_cast<int>(rnd() % 50u);
    for (int j = 0; j < hold; ++j) r.step(tgt);
  }
  if (r.max_spill > 2 * (kTim.step_high + kTim.dir_setup)) fail("spill %lld ticks", r.max_spill);
  r.report("fuzz");
  return g_fail;
}

// Top speed: the planner reaches the configured speed and the pulse rate matches it.
int t_top_speed() {
  const StepperLimits lim = wrist::make_limits(50000, 2000000, kTickHz, kTim);
  Run r(lim);
  int64_t steps_at_top = 0, windows_at_top = 0;
  for (int i = 0; i < 400; ++i) {
    const StepSegment s = r.step(16000);
    if (r.p.speed_index() == lim.k_max) {
      steps_at_top += s.count;
      ++windows_at_top;
    }
  }
  const double rate = windows_at_top ? 1000.0 * static_cast<double>(steps_at_top) / static_cast<double>(windows_at_top) : 0;
  if (windows_at_top < 100) fail("top speed held for %lld windows only", windows_at_top);
  if (rate < 49000 || rate > 50100) fail("rate %lld steps/s at top speed", static_cast<long long>(rate));
  char extra[96];
  snprintf(extra, sizeof extra, ",\"rate_steps_s\":%.1f", rate);
  r.report("top_speed", extra);
  return g_fail;
}

// The spacing cap: a requested speed above what the pulse timing allows is clamped.
int t_spacing_cap() {
  const StepperLimits lim = wrist::make_limits(1000000, 100000000, kTickHz, kTim);
  Run r(lim);
  for (int i = 0; i < 600; ++i) r.step(i % 200 < 100 ? 16000 : -16000);
  const uint32_t vmax = lim.a_q16 * lim.k_max;
  const uint32_t cap = (static_cast<uint32_t>(kTim.window) << 16) / (kTim.step_high + kTim.step_low_min);
  if (vmax > cap) fail("vmax %lld above spacing cap %lld", vmax, cap);
  r.report("spacing_cap");
  return g_fail;
}

// Edge times agree with the ideal crossing times of the piecewise-linear position.
int t_edge_times() {
  const StepperLimits lim = wrist::make_limits(8000, 50000, kTickHz, kTim);
  StepPlanner p;
  p.reset(0);
  int64_t max_err = 0;
  for (int i = 0; i < 3000 && !g_fail; ++i) {
    const int32_t tgt = (i / 700) % 2 ? -3000 : 3000;
    const int64_t x0 = static_cast<int64_t>(p.position()) * 65536 + p.frac();
    const StepSegment s = p.plan(tgt, lim, kTim);
    const int64_t d = p.velocity_q16();
    for (int j = 0; j < s.count; ++j) {
      // crossing j+1 in the direction of motion
      int64_t boundary;
      if (s.dir > 0) {
        boundary = (x0 / 65536 + 1 + j) * 65536;
        if (x0 < 0 && x0 % 65536) boundary -= 65536;
      } else {
        int64_t fl = x0 >= 0 ? x0 / 65536 : -((-x0 + 65535) / 65536);
        boundary = (fl - j) * 65536;
      }
      const double t_ideal = static_cast<double>(boundary - x0) * kTim.window / static_cast<double>(d);
      const int64_t t = s.first + static_cast<int64_t>(j) * s.period;
      const int64_t err = static_cast<int64_t>(t - t_ideal);
      const int64_t ae = err < 0 ? -err : err;
      if (ae > max_err) max_err = ae;
    }
  }
  // Integer period: the error grows by < 1 tick per step; with reversals pushed by dir_setup.
  if (max_err > kTim.step_high + kTim.dir_setup) fail("edge time error %lld ticks", max_err);
  printf("{\"test\":\"edge_times\",\"ok\":%s,\"msg\":\"%s\",\"max_err_ticks\":%" PRId64 "}\n",
         g_fail ? "false" : "true", g_fail ? g_msg : "", max_err);
  return g_fail;
}

// The firmware's loop (set_limits() once per change, shared period_at_k1(), at_rest_on() /
// rest() / plan_moving()) plans exactly what plan() plans, segment by segment.
int t_split_api() {
  StepPlanner a, b;
  a.reset(0);
  b.reset(0);
  StepperLimits lim = wrist::make_limits(10000, 100000, kTickHz, kTim);
  b.set_limits(lim, kTim, StepPlanner::period_at_k1(lim, kTim));
  int32_t tgt = 0;
  int64_t segments = 0;
  for (int i = 0; i < 400000 && !g_fail; ++i) {
    if (rnd() % 5000u == 0) {
      lim = wrist::make_limits(500u + rnd() % 40000u, 2000u + rnd() % 2000000u, kTickHz, kTim);
      b.set_limits(lim, kTim, StepPlanner::period_at_k1(lim, kTim));
    }
    if (rnd() % 30u == 0) tgt = static_cast<int32_t>(rnd() % 40001u) - 20000;
    else if (rnd() % 2u) tgt += static_cast<int32_t>(rnd() % 7u) - 3;
    const StepSegment sa = a.plan(tgt, lim, kTim);
    StepSegment sb{0, 0, 0, 0};
    if (b.at_rest_on(tgt))
      b.rest(tgt);
    else
      sb = b.plan_moving(tgt);
    segments += sa.count != 0;
    if (sa.count != sb.count || (sa.count && (sa.first != sb.first || sa.period != sb.period || sa.dir != sb.dir)) ||
        a.position() != b.position() || a.last_edge() != b.last_edge())
      fail("window %lld: plan() and the split calls differ", i);
  }
  printf("{\"test\":\"split_api\",\"ok\":%s,\"msg\":\"%s\",\"segments\":%" PRId64 "}\n", g_fail ? "false" : "true",
         g_fail ? g_msg : "", segments);
  return g_fail;
}

}  // namespace

int main(int argc, char** argv) {
  static_assert(kTim.window == 16000, "16 MHz / 1 kHz");
  static_assert(kTim.step_high >= 40, "DM542: STEP high >= 2.5 us = 40 ticks");
  static_assert(kTim.dir_setup >= 80, "DM542: DIR setup >= 5 us = 80 ticks");
  const char* name = argc > 1 ? argv[1] : "";
  if (!strcmp(name, "udiv")) return t_udiv();
  if (!strcmp(name, "point_to_point")) return t_point_to_point();
  if (!strcmp(name, "tracking")) return t_tracking();
  if (!strcmp(name, "fuzz")) return t_fuzz();
  if (!strcmp(name, "top_speed")) return t_top_speed();
  if (!strcmp(name, "spacing_cap")) return t_spacing_cap();
  if (!strcmp(name, "edge_times")) return t_edge_times();
  if (!strcmp(name, "split_api")) return t_split_api();
  fprintf(stderr, "unknown test '%s'\n", name);
  return 2;
}
