// wrist::Device, the reference: the angle, rate and acceleration the controller follows at each
// tick, from the buffered targets (device.h); the acceleration as the smc law's feedforward m acc
// (AxisRef::ff, ref_ff: once a segment). A target segment's coefficients come from
// compute_segment() (ahead of time in background(), or in the tick when that did not run); the
// usual tick then only adds (reference_at). No 64-bit arithmetic in the tick.
#include "device.h"
#include "device_util.h"

namespace wrist {

using proto::Fault;
using namespace device_util;

namespace {

// ---- target interpolation without 64-bit arithmetic ---------------------------------------------
// The usual tick's reference step and a segment's start are built -O2 like the controller's files
// (measured: -Os gives segment_tick ~80 more cycles); the rest of the device stays -Os (flash).
#define WRIST_TICK_HOT __attribute__((optimize("O2")))
// 16 x 16 -> 32 (noinline: avr-gcc then calls its short widening routine, not the 32 x 32 one)
__attribute__((noinline)) uint32_t mul16u(uint16_t a, uint16_t b) { return static_cast<uint32_t>(a) * b; }
inline uint16_t mag16(int32_t v) { return static_cast<uint16_t>(v < 0 ? -v : v); }       // |v| <= 65535

// floor(n / t) and n mod t for 0 < t <= 0xFFFF and n < t 2^16 (the quotient fits 16 bits): 16
// shift-subtract steps on a 16-bit remainder (a carry out of its shift means >= 2^16 > t), the
// quotient bits shifted in where the dividend's bits leave. On the AVR in assembly (13 cycles a
// step; avr-gcc 5.4 needs 25); the same values in C elsewhere.
// (The dividend as its two halves, hi 2^16 + lo, hi < t.)
__attribute__((noinline)) uint16_t udiv_hl(uint16_t hi, uint16_t lo, uint16_t t, uint16_t& rem) {
  uint16_t r = hi, q = lo;
#if defined(__AVR__)
  uint8_t i = 16;
  __asm__(
      "1:\n\t"
      "lsl  %A[q]\n\t"
      "rol  %B[q]\n\t"
      "rol  %A[r]\n\t"
      "rol  %B[r]\n\t"
      "brcs 2f\n\t"
      "cp   %A[r], %A[t]\n\t"
      "cpc  %B[r], %B[t]\n\t"
      "brlo 3f\n\t"
      "2:\n\t"
      "sub  %A[r], %A[t]\n\t"
      "sbc  %B[r], %B[t]\n\t"
      "ori  %A[q], 1\n\t"
      "3:\n\t"
      "dec  %[i]\n\t"
      "brne 1b\n\t"
      : [q] "+d"(q), [r] "+r"(r), [i] "+r"(i)
      : [t] "r"(t));
#else
  for (uint8_t i = 0; i < 16; ++i) {
    const bool carry = (r & 0x8000u) != 0;
    r = static_cast<uint16_t>((r << 1) | (q >> 15));
    q = static_cast<uint16_t>(q << 1);
    if (carry || r >= t) {
      r = static_cast<uint16_t>(r - t);
      q = static_cast<uint16_t>(q | 1u);
    }
  }
#endif
  rem = r;
  return q;
}
inline uint16_t udiv32_16(uint32_t n, uint16_t t, uint16_t& rem) {
  return udiv_hl(static_cast<uint16_t>(n >> 16), static_cast<uint16_t>(n), t, rem);
}

// div_round(+-m * C, T) (C <= 65536, 0 < T <= 0xFFFF) into out, exactly; false (out kept) when it
// does not fit int32. With m = qm T + rm: m C / T = qm C + rm C / T, where both quotients fit
// 16 bits (udiv32_16) and rm C < 2^32.
bool div_round_scaled(bool neg, uint32_t m, uint32_t C, uint16_t T, int32_t& out) {
  if (m >= (static_cast<uint32_t>(T) << 16)) return false;  // >= 2^16 C / ... : beyond int32
  uint16_t rm = 0, unused = 0;
  const uint16_t qm = udiv32_16(m, T, rm);
  const bool shift = C == 65536u;
  const uint32_t hi = shift ? static_cast<uint32_t>(qm) << 16 : mul16u(qm, static_cast<uint16_t>(C));
  const uint32_t rc = shift ? static_cast<uint32_t>(rm) << 16 : mul16u(rm, static_cast<uint16_t>(C));
  const uint32_t q = hi + udiv32_16(rc + T / 2u, T, unused);  // < (qm + 1) C <= 2^32
  if (q > (neg ? 0x80000000u : 0x7FFFFFFFu)) return false;
  out = neg ? static_cast<int32_t>(0u - q) : static_cast<int32_t>(q);
  return true;
}

// Slope (Q24 rad/s) of an angle16 difference d over T us: div_round(d 2^10 10^6, T); 0 when it
// does not fit. d 2^10 10^6 = (d 15625) 2^16.
int32_t slope_q24(int32_t d, uint32_t T) {
  int32_t s = 0;
  if (T <= 0xFFFFu) div_round_scaled(d < 0, mul16u(mag16(d), 15625), 65536u, static_cast<uint16_t>(T), s);
  else fit32(div_round(static_cast<int64_t>(d) * p2(10) * 1000000, static_cast<int64_t>(T)), s);
  return s;
}

// floor((dt << 12) / T) and its remainder for dt <= T <= 2^19 (0 .. 4096).
uint16_t frac12_div(uint32_t dt, uint32_t T, uint32_t& rem) {
  if (T <= 0xFFFFu && dt < T) {
    uint16_t r = 0;
    // dt << 12 as its halves (dt < 2^16: no 32-bit shift loop)
    const uint16_t dt16 = static_cast<uint16_t>(dt);
    const uint16_t q = udiv_hl(static_cast<uint16_t>(dt16 >> 4), static_cast<uint16_t>(dt16 << 12), static_cast<uint16_t>(T), r);
    rem = r;
    return q;
  }
  uint16_t q = 0;
  uint32_t n = dt << 12, m = T << 12;
  for (uint8_t i = 0; i < 13; ++i) {
    q = static_cast<uint16_t>(q << 1);
    if (n >= m) {
      n -= m;
      q = static_cast<uint16_t>(q | 1u);
    }
    m >>= 1;
  }
  rem = n;
  return q;
}

// floor(v k / 4096) into q and the remainder into r (0 <= k <= 4096), exactly in 32 bits: with
// v = h 2^16 + l (l unsigned), v k / 4096 = 16 h k + l k / 4096 (the sum fits int32, so wrapping
// unsigned arithmetic gives it even where 16 h k alone does not).
__attribute__((noinline)) void mul_div4096(int32_t v, uint16_t k, int32_t& q, uint16_t& r) {
  const uint32_t lo = mul16u(static_cast<uint16_t>(static_cast<uint32_t>(v) & 0xFFFFu), k);  // < 2^29
  const int32_t hk = static_cast<int32_t>(v >> 16) * static_cast<int32_t>(k);                  // |hk| <= 2^27
  q = static_cast<int32_t>(static_cast<uint32_t>(hk) * 16u + (lo >> 12));
  r = static_cast<uint16_t>(lo & 0xFFFu);
}

constexpr uint32_t kTickUs = 1000;       // the board's tick period (the fraction's fast step)

// ---- the usual segment, T = 10,000 us: no division at all ------------------------------------
// slope_q24(d, 10000) = d 2^10 10^6 / 10^4 = d 102400 exactly (no rounding); it fits int32 iff
// |d| <= 20971 (2^31 / 102400 = 20971.5), else 0. kEvenUnits: d, or 0 where the slope is 0.
constexpr uint32_t kEvenUs = 10000;
inline int16_t even_units(int32_t d) { return mag16(d) <= 20971u ? static_cast<int16_t>(d) : 0; }
// +-m c for m c < 2^31 (one 16x16 product)
inline int32_t smul16u(bool neg, uint16_t m, uint16_t c) {
  const uint32_t p = mul16u(m, c);
  return neg ? static_cast<int32_t>(0u - p) : static_cast<int32_t>(p);
}
// u 102400 for |u| <= 20971: (2 |u|) 51200
inline int32_t times102400(int16_t u) {
  return smul16u(u < 0, static_cast<uint16_t>((u < 0 ? -u : u) << 1), 51200u);
}
// With T = T2 = 10000 and s01 = u01 102400, s12 = u12 102400, j = u12 - u01:
//   acc = div_round(j 102400 62500, 10000) = j 640000 exactly, kept 0 unless |j| 102400 < 10000 2^16
//         (j < 6400) and |j| 640000 fits int32 (|j| <= 3355: 2^31 / 640000 = 3355.4);
//   dv  = j 102400 where it fits int32 (|j| <= 20971), else 0 (jd: j or 0).
// floor(1000 2^12 / 10000) = 409, remainder 6000 (the fraction's tick step); the velocity's tick
// steps floor(dv k / 4096) = jd 25 k exactly (102400 = 4096 25), remainder 0: jd 10225, jd 10250.
// floor(x / 1000): by subtraction below 10,000 (the usual segment: at most 9 steps)
inline uint16_t div1000(uint16_t x) {
  if (x >= 10000u) return static_cast<uint16_t>(x / 1000u);
  uint8_t q = 0;
  while (x >= 1000u) {
    x = static_cast<uint16_t>(x - 1000u);
    ++q;
  }
  return q;
}
constexpr uint16_t kEvenQstep = 409, kEvenRstep = 6000;
static_assert(kEvenQstep * kEvenUs + kEvenRstep == (kTickUs << 12) && kEvenRstep < kEvenUs, "even step");

}  // namespace

// The usual segment (T = T2 = 10000, or T = 10000 and no e2): coefficients and the velocity's
// tick steps, all from 16x16 products (above); the steps' validity as compute_segment's loop
// (an axis' steps written while the axes before it were valid). Seg: Device::Segment (private).
template <class Seg>
static __attribute__((noinline)) WRIST_TICK_HOT bool even_segment(Seg& s, const gen::Params& p, const TargetPoint& e0,
                                                                  const TargetPoint& e1, const TargetPoint& e2, bool has_next) {
  bool steps = true;
  for (int a = 0; a < kAxes; ++a) {
    const int16_t u01 = even_units(static_cast<int32_t>(e1.a[a]) - e0.a[a]);
    const int16_t u12 = has_next ? even_units(static_cast<int32_t>(e2.a[a]) - e1.a[a]) : 0;
    const int16_t j = has_next ? static_cast<int16_t>(u12 - u01) : 0;  // |j| <= 41942
    const uint16_t mj = static_cast<uint16_t>(j < 0 ? -j : j);
    const bool fits = mj <= 20971u;  // dv = j 102400 (else 0)
    s.ff[a] = ref_ff(p, Accel{mj <= 3355u ? smul16u(j < 0, static_cast<uint16_t>(mj << 4), 40000u) : 0});  // j 640000
    const int32_t s01 = times102400(u01), dv = fits ? times102400(j) : 0;
    s.s01[a] = Rate{s01};
    s.dv[a] = dv;
    if (!steps) continue;
    const uint32_t m01 = s01 < 0 ? 0u - static_cast<uint32_t>(s01) : static_cast<uint32_t>(s01);
    const uint32_t mdv = dv < 0 ? 0u - static_cast<uint32_t>(dv) : static_cast<uint32_t>(dv);
    steps = m01 + mdv / 2u + 1u <= 0x7FFFFFFFu;
    const uint16_t md = fits ? mj : 0;
    s.step[0][a].vel = smul16u(j < 0, md, 25u * kEvenQstep);
    s.step[1][a].vel = smul16u(j < 0, md, 25u * (kEvenQstep + 1u));
    s.step[0][a].vel_r = 0;
    s.step[1][a].vel_r = 0;
  }
  return steps;
}

void Device::compute_segment(Segment& s, uint16_t head, bool has_next) const {
  const TargetPoint& e0 = targets_[head];
  const TargetPoint& e1 = targets_[(head + 1) % kTargetCapacity];
  const TargetPoint& e2 = targets_[(head + 2) % kTargetCapacity];
  const uint32_t T = e1.t_us - e0.t_us;
  const uint32_t T2 = has_next ? e2.t_us - e1.t_us : T;
  s.head = head;
  s.t0 = e0.t_us;
  s.has_next = has_next;
  s.live = false;
  s.primed = false;
  s.T = static_cast<uint16_t>(T);
  if (T == kEvenUs && T2 == kEvenUs) {
    s.steps = even_segment(s, p_, e0, e1, e2, has_next);
    s.f_rstep = kEvenRstep;
    return;
  }
  const bool even = T == T2 && T <= 0xFFFFu;
  for (int a = 0; a < kAxes; ++a) {
    int32_t s12 = 0, acc = 0, dv = 0;
    const int32_t s01 = slope_q24(static_cast<int32_t>(e1.a[a]) - e0.a[a], T);
    if (has_next) {
      s12 = slope_q24(static_cast<int32_t>(e2.a[a]) - e1.a[a], T2);
      if (even) {
        // ds = s12 - s01 as sign and magnitude (< 2^32) in 32-bit arithmetic
        const bool neg = s12 < s01;
        const uint32_t m = neg ? static_cast<uint32_t>(s01) - static_cast<uint32_t>(s12)
                               : static_cast<uint32_t>(s12) - static_cast<uint32_t>(s01);
        div_round_scaled(neg, m, 62500u, static_cast<uint16_t>(T), acc);
        if (m <= (neg ? 0x80000000u : 0x7FFFFFFFu)) dv = neg ? static_cast<int32_t>(0u - m) : static_cast<int32_t>(m);
      } else {
        const int64_t ds = static_cast<int64_t>(s12) - s01;
        fit32(div_round(ds * 2 * 1000000, (static_cast<int64_t>(T) + T2) * 16), acc);
        fit32(div_round(ds * 2 * static_cast<int64_t>(T), static_cast<int64_t>(T) + T2), dv);
      }
    }
    s.s01[a] = Rate{s01};
    s.dv[a] = dv;
    s.ff[a] = ref_ff(p_, Accel{acc});
  }
  // tick steps for segments longer than a tick (and at most 65535 us: a 16-bit remainder)
  s.steps = T > kTickUs && T <= 0xFFFFu;
  const uint16_t qstep = s.steps ? udiv32_16(kTickUs << 12, s.T, s.f_rstep) : 0;  // < 4096
  for (int a = 0; a < kAxes && s.steps; ++a) {
    // vel = s01 + round(dv k / 4096), |k| <= 2048, must not saturate: |s01| + |dv| / 2 + 1 < 2^31
    const uint32_t m01 = s.s01[a].raw < 0 ? 0u - static_cast<uint32_t>(s.s01[a].raw) : static_cast<uint32_t>(s.s01[a].raw);
    const uint32_t mdv = s.dv[a] < 0 ? 0u - static_cast<uint32_t>(s.dv[a]) : static_cast<uint32_t>(s.dv[a]);
    s.steps = m01 + mdv / 2u + 1u <= 0x7FFFFFFFu;
    // the velocity's tick steps: dv times the fraction's step (f_qstep, or f_qstep + 1), / 4096
    for (uint8_t i = 0; i < 2; ++i) {
      RefStep& st = s.step[i][a];
      mul_div4096(s.dv[a], static_cast<uint16_t>(qstep + i), st.vel, st.vel_r);
    }
  }
}

// The reference at dt (0 <= dt < T) into ref, by the definition itself: frac12 = floor((dt << 12) /
// T) (T and dt halved first while T > 2^19, as the reference has always been defined), pos = e0 +
// d frac12 / 4096, vel = s01 + round(dv (frac12 - 2048) / 4096) (mulk), ff; with the state the
// tick steps carry on (f_rem, vel_r, the position's steps). True when they apply (the segment's
// T, its steps valid). e0, e1 are the buffer's: a segment computed before a stop keeps its
// coefficients when new points start at the same time (as ever), but its points are the new ones.
__attribute__((noinline)) WRIST_TICK_HOT bool Device::segment_at(Segment& s, const TargetPoint& e0, const TargetPoint& e1, uint32_t T, uint32_t dt,
                        AxisRef ref[kAxes]) {
  uint32_t Tf = T, dtf = dt;
  while (Tf > (1UL << 19)) {
    Tf >>= 1;
    dtf >>= 1;
  }
  uint32_t rem = 0;
  const uint16_t frac12 = frac12_div(dtf, Tf, rem);  // 0 .. 4096
  const uint16_t frac14 = static_cast<uint16_t>(frac12 << 2);
  const int16_t k = static_cast<int16_t>(frac12 - 2048);
  const bool carry = s.steps && T == s.T;  // (then T <= 65535: frac12 and rem as computed here)
  uint16_t unused = 0;
  uint16_t qstep = 0;  // f_qstep (not stored: RAM)
  if (carry) qstep = s.T == kEvenUs ? kEvenQstep : udiv32_16(kTickUs << 12, s.T, unused);
  s.f_rem = static_cast<uint16_t>(rem);
  if (carry) s.ticks = static_cast<uint8_t>(div1000(static_cast<uint16_t>(T - dt - 1u)));  // after this one, before e1
  for (int a = 0; a < kAxes; ++a) {
    // e0 + d frac12 / 4096 in Q28 (angle16 << 14): |d| frac12 4 is one 16x16 product (|d| <= 65535)
    const int32_t d = static_cast<int32_t>(e1.a[a]) - static_cast<int32_t>(e0.a[a]);
    const int32_t step = static_cast<int32_t>(mul16u(mag16(d), frac14));
    ref[a].pos = Angle{angle16_q28(e0.a[a]) + (d < 0 ? -step : step)};
    ref[a].vel = Rate{sat_add32(s.s01[a].raw, mulk_raw<12>(s.dv[a], k))};
    ref[a].ff = s.ff[a];
    // dv k + 2048 = round(dv k / 4096) 4096 + vel_r: the low 12 bits from the product's low 16
    const uint32_t low = mul16u(static_cast<uint16_t>(static_cast<uint32_t>(s.dv[a]) & 0xFFFFu), static_cast<uint16_t>(k));
    s.vel_r[a] = static_cast<uint16_t>((low + 2048u) & 0xFFFu);
    if (carry) {  // the position's tick steps: d 4 f_qstep (< 2^30), d 4 (f_qstep + 1)
      const int32_t ps = static_cast<int32_t>(mul16u(mag16(d), qstep) << 2);
      s.step[0][a].pos = d < 0 ? -ps : ps;
      s.step[1][a].pos = s.step[0][a].pos + d * 4;
    }
  }
  return carry;
}

// One axis one tick on (vel_r + step < 8192: at most one carry).
WRIST_TICK_HOT inline void ref_step(AxisRef& r, uint16_t& vel_r, const RefStep& st) {
  r.pos.raw += st.pos;
  r.vel.raw += st.vel;
  const uint16_t vr = static_cast<uint16_t>(vel_r + st.vel_r);
  if (vr >= 4096u) {
    ++r.vel.raw;
    vel_r = static_cast<uint16_t>(vr - 4096u);
  } else {
    vel_r = vr;
  }
}

// The reference held at pos (armed, or no target).
__attribute__((noinline)) void Device::hold_ref(AxisRef& r, Angle pos) {
  r.pos = pos;
  r.vel = Rate{0};
  r.ff = Fx<19>{0};
}

// The live reference (in_.ref) one tick on: frac12 grows by f_qstep, one more when the remainder
// wraps; pos and vel by exactly d 4 and dv / 4096 times that (additions only: no saturation, see
// compute_segment).
WRIST_TICK_HOT inline void Device::segment_tick(Segment& s) {
  uint16_t r = static_cast<uint16_t>(s.f_rem + s.f_rstep);  // < 2 T <= 2^17: may wrap 16 bits
  const RefStep* st = s.step[0];
  if (r < s.f_rem || r >= s.T) {
    r = static_cast<uint16_t>(r - s.T);
    st = s.step[1];
  }
  s.f_rem = r;
  static_assert(kAxes == 2, "two axes");
  ref_step(in_.ref[0], s.vel_r[0], st[0]);
  ref_step(in_.ref[1], s.vel_r[1], st[1]);
}

// The running tick's reference into in_.ref (elapsed: MCU time since the last tick): the usual
// tick (kTickUs after the last one; the live segment one tick on, its e1 still ahead; an e2
// arriving ends live, cmd_targets) here; everything else in reference_next.
void Device::reference_at(uint32_t now_us, uint32_t elapsed) {
  Segment& s = seg_[cur_];
  if (s.live && elapsed == kTickUs && s.ticks) {  // e1 still ahead
    --s.ticks;
    segment_tick(s);
  } else {
    reference_next(now_us, elapsed);  // (out of line: this path saves no registers)
  }
}

// The live segment's e1 reached on the tick grid: the prepared next segment if it is primed for
// this tick. Up to kCatchUp ticks skipped (an overrun) before e1: the live segment as many ticks
// on (each step exact). Otherwise reference_new.
constexpr uint8_t kCatchUp = 4;
__attribute__((noinline)) void Device::reference_next(uint32_t now_us, uint32_t elapsed) {
  Segment& s = seg_[cur_];
  if (s.live && elapsed == kTickUs && segment_start(now_us)) return;
  if (s.live && elapsed > kTickUs && elapsed <= kCatchUp * kTickUs && elapsed % kTickUs == 0) {
    const uint8_t k = static_cast<uint8_t>(elapsed / kTickUs);
    if (s.ticks >= k) {
      for (uint8_t i = 0; i < k; ++i) segment_tick(s);
      s.ticks = static_cast<uint8_t>(s.ticks - k);
      return;
    }
  }
  reference_new(now_us);
}

// The prepared segment p's first tick (start_pos_, start_vel_) into ref.
inline void Device::start_ref(AxisRef ref[kAxes], const Segment& p) {
  static_assert(kAxes == 2, "two axes");
  ref[0].pos = start_pos_[0];
  ref[0].vel = start_vel_[0];
  ref[0].ff = p.ff[0];
  ref[1].pos = start_pos_[1];
  ref[1].vel = start_vel_[1];
  ref[1].ff = p.ff[1];
}

// The live segment's e1 reached on the tick grid: the next segment as background() prepared and
// primed it for this tick, if it is the one reference_new would take (the buffer one point on,
// its e1 ahead, as many points after it); false otherwise (reference_new then does it all).
// Prepared from the slots at head (ready), its points are still those there: slots in use are
// never rewritten, and clearing the buffer unprepares it.
__attribute__((noinline)) WRIST_TICK_HOT bool Device::segment_start(uint32_t now_us) {
  Segment& p = seg_[cur_ ^ 1];
  const uint16_t h1 = static_cast<uint16_t>((t_head_ + 1) % kTargetCapacity);
  if (!p.ready || !p.primed || p.head != h1 || t_count_ < 3 || p.has_next != (t_count_ >= 4) ||
      now_us != start_us_)
    return false;
  t_head_ = h1;
  --t_count_;
  bg_pending_ = true;
  seg_[cur_].live = false;
  seg_[cur_].ready = false;
  cur_ = static_cast<uint8_t>(cur_ ^ 1);
  start_ref(in_.ref, p);
  p.live = true;
  return true;
}

// A new segment, a tick off the grid, or no segment: the reference from the buffer. At a target
// underrun the fault instead (in_.ref, the reference the controller saw last, is then kept: the
// controller does not run).
void Device::reference_new(uint32_t now_us) {
  AxisRef* ref = in_.ref;
  while (t_count_ >= 2 && !later(targets_[(t_head_ + 1) % kTargetCapacity].t_us, now_us)) {
    t_head_ = static_cast<uint16_t>((t_head_ + 1) % kTargetCapacity);
    --t_count_;
    bg_pending_ = true;
  }
  seg_[cur_].live = false;
  if (t_count_ == 0) {  // (not while running: start_trajectory needs a target, one is always kept)
    hold_ref(ref[0], hold_pos_[0]);
    hold_ref(ref[1], hold_pos_[1]);
    return;
  }
  const TargetPoint& e0 = targets_[t_head_];
  if (t_count_ == 1 || later(e0.t_us, now_us)) {
    // underrun: running past the last buffered point
    if (t_count_ == 1 && later(now_us, e0.t_us)) {
      const uint32_t late = now_us - e0.t_us;
      if (late > underrun_us_) {
        latch(Fault::kTargetUnderrun, 255, us_to_q16s(late), now_us);
        return;
      }
    }
    for (int a = 0; a < kAxes; ++a) {
      ref[a].pos = angle_from16(e0.a[a]);
      ref[a].vel = Rate{0};
      ref[a].ff = Fx<19>{0};
    }
    return;
  }
  const TargetPoint& e1 = targets_[(t_head_ + 1) % kTargetCapacity];
  const uint32_t T = e1.t_us - e0.t_us, dt = now_us - e0.t_us;
  const bool has_next = t_count_ >= 3;
  if (e0.t_us != seg_[cur_].t0 || (has_next && !seg_[cur_].has_next)) {
    // a new segment (or its e2 arrived): the prepared one (background()), else computed now
    Segment& p = seg_[cur_ ^ 1];
    const bool prepared = p.ready && p.head == t_head_ && p.has_next == has_next;  // (see segment_start)
    if (!prepared) compute_segment(p, t_head_, has_next);
    cur_ = static_cast<uint8_t>(cur_ ^ 1);
    seg_[cur_ ^ 1].ready = false;
    bg_pending_ = true;
    if (prepared && p.primed && now_us == start_us_) {  // its first tick, as background() predicted
      start_ref(ref, p);
      p.live = true;
      return;
    }
  }
  Segment& s = seg_[cur_];
  s.live = segment_at(s, e0, e1, T, dt, ref);
}

// The segment the tick needs next: the current one once its e2 is buffered, else the one after.
bool Device::segment_key(uint16_t& head, bool& has_next) const {
  if (t_count_ < 2) return false;
  const Segment& c = seg_[cur_];
  if (targets_[t_head_].t_us != c.t0) {  // not started yet
    head = t_head_;
    has_next = t_count_ >= 3;
    return true;
  }
  if (t_count_ >= 3 && !c.has_next) {
    head = t_head_;
    has_next = true;
    return true;
  }
  if (t_count_ < 3) return false;
  head = static_cast<uint16_t>((t_head_ + 1) % kTargetCapacity);
  has_next = t_count_ >= 4;
  return true;
}

void Device::background() {
  uint16_t head = 0;
  bool has_next = false;
  if (!segment_key(head, has_next)) {
    bg_pending_ = false;
    return;
  }
  Segment& p = seg_[cur_ ^ 1];
  const TargetPoint& e0 = targets_[head];
  const TargetPoint& e1 = targets_[(head + 1) % kTargetCapacity];
  if (!p.ready || p.head != head || p.has_next != has_next) {  // (the key: see segment_start)
    compute_segment(p, head, has_next);
    p.ready = true;
    return;  // the first tick's reference in the next call
  }
  bg_pending_ = false;
  if (p.primed) return;
  // The reference at the segment's first tick, if the ticks keep coming every kTickUs after now_us_.
  uint32_t first = now_us_ + kTickUs;
  if (later(e0.t_us, first)) {  // first += ceil(x / kTickUs) kTickUs: by addition up to 20 ticks
    const uint32_t x = e0.t_us - first;
    if (x <= 20u * kTickUs) {
      uint16_t add = 0;
      while (add < static_cast<uint16_t>(x)) add = static_cast<uint16_t>(add + kTickUs);
      first += add;
    } else {
      first += ((x + kTickUs - 1u) / kTickUs) * kTickUs;
    }
  }
  const uint32_t dt = first - e0.t_us;
  if (dt < e1.t_us - e0.t_us) {
    AxisRef r[kAxes];
    p.primed = segment_at(p, e0, e1, e1.t_us - e0.t_us, dt, r);
    for (int a = 0; a < kAxes; ++a) {
      start_pos_[a] = r[a].pos;
      start_vel_[a] = r[a].vel;
    }
  }
  start_us_ = first;
}

void Device::clear_targets() {
  t_count_ = 0;
  bg_pending_ = true;
  seg_[cur_ ^ 1].ready = false;
  seg_[cur_].live = false;  // new points may come with the same e0 time (see segment_at)
}

}  // namespace wrist
