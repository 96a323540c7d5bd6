// Step-timing planner (see stepper.h for the model).
#include "stepper.h"

#include "fixed.h"  // mul_uu16
#include "progmem.h"

namespace wrist {

constexpr int16_t StepPlanner::kNoEdge;

namespace {
constexpr int32_t kMaxDistance = 16383;                           // steps; keeps Q16 in 30 bits
constexpr uint16_t kRecipMax = 256;

// kRecip[k] = ceil(2^32 / k) for 2 <= k <= 256 (entries 0 and 1 unused): floor(n / k) =
// (n * kRecip[k]) >> 32 exactly for every n < 2^16 (the error n (kRecip[k] k - 2^32) / 2^32 < 1).
const uint32_t kRecip[kRecipMax + 1] WRIST_PROGMEM = {
    0x00000000u, 0x00000000u, 0x80000000u, 0x55555556u, 0x40000000u, 0x33333334u,
    0x2AAAAAABu, 0x24924925u, 0x20000000u, 0x1C71C71Du, 0x1999999Au, 0x1745D175u,
    0x15555556u, 0x13B13B14u, 0x12492493u, 0x11111112u, 0x10000000u, 0x0F0F0F10u,
    0x0E38E38Fu, 0x0D79435Fu, 0x0CCCCCCDu, 0x0C30C30Du, 0x0BA2E8BBu, 0x0B21642Du,
    0x0AAAAAABu, 0x0A3D70A4u, 0x09D89D8Au, 0x097B425Fu, 0x0924924Au, 0x08D3DCB1u,
    0x08888889u, 0x08421085u, 0x08000000u, 0x07C1F07Du, 0x07878788u, 0x07507508u,
    0x071C71C8u, 0x06EB3E46u, 0x06BCA1B0u, 0x06906907u, 0x06666667u, 0x063E7064u,
    0x06186187u, 0x05F417D1u, 0x05D1745Eu, 0x05B05B06u, 0x0590B217u, 0x0572620Bu,
    0x05555556u, 0x0539782Au, 0x051EB852u, 0x05050506u, 0x04EC4EC5u, 0x04D4873Fu,
    0x04BDA130u, 0x04A7904Bu, 0x04924925u, 0x047DC120u, 0x0469EE59u, 0x0456C798u,
    0x04444445u, 0x04325C54u, 0x04210843u, 0x04104105u, 0x04000000u, 0x03F03F04u,
    0x03E0F83Fu, 0x03D22636u, 0x03C3C3C4u, 0x03B5CC0Fu, 0x03A83A84u, 0x039B0AD2u,
    0x038E38E4u, 0x0381C0E1u, 0x03759F23u, 0x0369D037u, 0x035E50D8u, 0x03531DEDu,
    0x03483484u, 0x033D91D3u, 0x03333334u, 0x03291620u, 0x031F3832u, 0x03159722u,
    0x030C30C4u, 0x03030304u, 0x02FA0BE9u, 0x02F14991u, 0x02E8BA2Fu, 0x02E05C0Cu,
    0x02D82D83u, 0x02D02D03u, 0x02C8590Cu, 0x02C0B02Du, 0x02B93106u, 0x02B1DA47u,
    0x02AAAAABu, 0x02A3A0FEu, 0x029CBC15u, 0x0295FAD5u, 0x028F5C29u, 0x0288DF0Du,
    0x02828283u, 0x027C4598u, 0x02762763u, 0x02702703u, 0x026A43A0u, 0x02647C6Au,
    0x025ED098u, 0x02593F6Au, 0x0253C826u, 0x024E6A18u, 0x02492493u, 0x0243F6F1u,
    0x023EE090u, 0x0239E0D6u, 0x0234F72Du, 0x02302303u, 0x022B63CCu, 0x0226B903u,
    0x02222223u, 0x021D9EAEu, 0x02192E2Au, 0x0214D022u, 0x02108422u, 0x020C49BBu,
    0x02082083u, 0x02040811u, 0x02000000u, 0x01FC07F1u, 0x01F81F82u, 0x01F4465Au,
    0x01F07C20u, 0x01ECC07Cu, 0x01E9131Bu, 0x01E573ADu, 0x01E1E1E2u, 0x01DE5D6Fu,
    0x01DAE608u, 0x01D77B66u, 0x01D41D42u, 0x01D0CB59u, 0x01CD8569u, 0x01CA4B31u,
    0x01C71C72u, 0x01C3F8F1u, 0x01C0E071u, 0x01BDD2B9u, 0x01BACF92u, 0x01B7D6C4u,
    0x01B4E81Cu, 0x01B20365u, 0x01AF286Cu, 0x01AC5702u, 0x01A98EF7u, 0x01A6D01Bu,
    0x01A41A42u, 0x01A16D40u, 0x019EC8EAu, 0x019C2D15u, 0x0199999Au, 0x01970E50u,
    0x01948B10u, 0x01920FB5u, 0x018F9C19u, 0x018D3019u, 0x018ACB91u, 0x01886E60u,
    0x01861862u, 0x0183C978u, 0x01818182u, 0x017F4060u, 0x017D05F5u, 0x017AD221u,
    0x0178A4C9u, 0x01767DCFu, 0x01745D18u, 0x01724288u, 0x01702E06u, 0x016E1F77u,
    0x016C16C2u, 0x016A13CEu, 0x01681682u, 0x01661EC7u, 0x01642C86u, 0x01623FA8u,
    0x01605817u, 0x015E75BCu, 0x015C9883u, 0x015AC057u, 0x0158ED24u, 0x01571ED4u,
    0x01555556u, 0x01539095u, 0x0151D07Fu, 0x01501502u, 0x014E5E0Bu, 0x014CAB89u,
    0x014AFD6Bu, 0x0149539Fu, 0x0147AE15u, 0x01460CBDu, 0x01446F87u, 0x0142D663u,
    0x01414142u, 0x013FB014u, 0x013E22CCu, 0x013C995Bu, 0x013B13B2u, 0x013991C3u,
    0x01381382u, 0x013698E0u, 0x013521D0u, 0x0133AE46u, 0x01323E35u, 0x0130D191u,
    0x012F684Cu, 0x012E025Du, 0x012C9FB5u, 0x012B404Bu, 0x0129E413u, 0x01288B02u,
    0x0127350Cu, 0x0125E228u, 0x0124924Au, 0x01234568u, 0x0121FB79u, 0x0120B471u,
    0x011F7048u, 0x011E2EF4u, 0x011CF06Bu, 0x011BB4A5u, 0x011A7B97u, 0x01194539u,
    0x01181182u, 0x0116E069u, 0x0115B1E6u, 0x011485F1u, 0x01135C82u, 0x0112358Fu,
    0x01111112u, 0x010FEF02u, 0x010ECF57u, 0x010DB20Bu, 0x010C9715u, 0x010B7E6Fu,
    0x010A6811u, 0x010953F4u, 0x01084211u, 0x01073261u, 0x010624DEu, 0x01051980u,
    0x01041042u, 0x0103091Cu, 0x01020409u, 0x01010102u, 0x01000000u,
};

// floor(n m / 2^32) for 16-bit n and 32-bit m. On the AVR the eight byte products without the
// lowest byte of the result (it cannot carry: it has one term).
__attribute__((always_inline)) inline uint16_t mulhi_16x32(uint16_t n, uint32_t m) {
#if defined(__AVR__)
  uint16_t q;
  uint8_t z, t1, t2, t3, h0, h1;
  __asm__(
      "clr  %[z]\n\t"
      // lo = n * (m & 0xFFFF), bytes 1..3 in t1..t3
      "mul  %A[n], %A[m]\n\t"
      "mov  %[t1], r1\n\t"
      "mul  %B[n], %B[m]\n\t"
      "mov  %[t2], r0\n\t"
      "mov  %[t3], r1\n\t"
      "mul  %B[n], %A[m]\n\t"
      "add  %[t1], r0\n\t"
      "adc  %[t2], r1\n\t"
      "adc  %[t3], %[z]\n\t"
      "mul  %A[n], %B[m]\n\t"
      "add  %[t1], r0\n\t"
      "adc  %[t2], r1\n\t"
      "adc  %[t3], %[z]\n\t"
      // hi = n * (m >> 16) in h0, h1, q; + (lo >> 16); the result is its upper half
      "mul  %A[n], %C[m]\n\t"
      "mov  %[h0], r0\n\t"
      "mov  %[h1], r1\n\t"
      "mul  %B[n], %D[m]\n\t"
      "movw %A[q], r0\n\t"
      "mul  %B[n], %C[m]\n\t"
      "add  %[h1], r0\n\t"
      "adc  %A[q], r1\n\t"
      "adc  %B[q], %[z]\n\t"
      "mul  %A[n], %D[m]\n\t"
      "add  %[h1], r0\n\t"
      "adc  %A[q], r1\n\t"
      "adc  %B[q], %[z]\n\t"
      "add  %[h0], %[t2]\n\t"
      "adc  %[h1], %[t3]\n\t"
      "adc  %A[q], %[z]\n\t"
      "adc  %B[q], %[z]\n\t"
      "clr  r1"
      : [q] "=&r"(q), [z] "=&r"(z), [t1] "=&r"(t1), [t2] "=&r"(t2), [t3] "=&r"(t3), [h0] "=&r"(h0),
        [h1] "=&r"(h1)
      : [n] "r"(n), [m] "r"(m)
      : "r0");
  return q;
#else
  return static_cast<uint16_t>((static_cast<uint64_t>(n) * m) >> 32);
#endif
}

// floor(n / k) for n < 2^16, 2 <= k <= 256.
inline uint16_t div_small(uint16_t n, uint16_t k) {
  return mulhi_16x32(n, static_cast<uint32_t>(rd_i32(reinterpret_cast<const int32_t*>(&kRecip[k]))));
}
}  // namespace

uint16_t udiv_q16(uint32_t n, uint32_t d) {
#if defined(__AVR__)
  // The same restoring division, unrolled: the quotient bits enter `lo` as n's low half shifts
  // out (rem < d < 2^31, so rem << 1 never loses a bit).
  uint16_t lo = static_cast<uint16_t>(n & 0xFFFFu);
  uint32_t rem = n >> 16;
  __asm__(
      ".rept 16\n\t"
      "lsl  %A[lo]\n\t"
      "rol  %B[lo]\n\t"
      "rol  %A[rem]\n\t"
      "rol  %B[rem]\n\t"
      "rol  %C[rem]\n\t"
      "rol  %D[rem]\n\t"
      "cp   %A[rem], %A[d]\n\t"
      "cpc  %B[rem], %B[d]\n\t"
      "cpc  %C[rem], %C[d]\n\t"
      "cpc  %D[rem], %D[d]\n\t"
      "brcs 1f\n\t"
      "sub  %A[rem], %A[d]\n\t"
      "sbc  %B[rem], %B[d]\n\t"
      "sbc  %C[rem], %C[d]\n\t"
      "sbc  %D[rem], %D[d]\n\t"
      "inc  %A[lo]\n"
      "1:\n\t"
      ".endr"
      : [lo] "+r"(lo), [rem] "+r"(rem)
      : [d] "r"(d));
  return lo;
#else
  uint32_t rem = n >> 16;
  uint16_t lo = static_cast<uint16_t>(n & 0xFFFFu);
  uint16_t q = 0;
  for (uint8_t i = 0; i < 16; ++i) {
    rem = (rem << 1) | static_cast<uint32_t>(lo >> 15);
    lo = static_cast<uint16_t>(lo << 1);
    q = static_cast<uint16_t>(q << 1);
    if (rem >= d) {
      rem -= d;
      q = static_cast<uint16_t>(q | 1u);
    }
  }
  return q;
#endif
}

void StepPlanner::reset(int32_t position) {
  pos_ = position;
  frac_ = 0;
  k_ = 0;
  dir_ = 1;
  last_dir_ = 0;
  vt_cap_ = 0;
  a_ = 0;
  v_ = 0;
  stop_ = 0;
  disp_ = 0;
  p1_ = 0;
  k_max_ = 0;
  window_ = 0;  // no limits yet
  gap_same_ = 0;
  gap_rev_ = 0;
  period_ = 0;
  period_k_ = 0;
  last_edge_ = kNoEdge;
  prev_target_ = static_cast<uint16_t>(position);
}

// Everything per window that depends only on the limits and the timing.
uint32_t StepPlanner::period_at_k1(const StepperLimits& lim, const StepperTiming& tim) {
  const uint32_t p1 = lim.a_q16 ? (static_cast<uint32_t>(tim.window) << 16) / lim.a_q16 : 0u;
  return p1 ? p1 : 0xFFFFFFFFu;
}

void StepPlanner::set_limits(const StepperLimits& lim, const StepperTiming& tim) {
  set_limits(lim, tim, period_at_k1(lim, tim));
}

void StepPlanner::set_limits(const StepperLimits& lim, const StepperTiming& tim, uint32_t p1) {
  if (lim.a_q16 != a_) {
    uint32_t k = 0;
    if (k_ != 0 && lim.a_q16 != 0) {
      k = v_ / lim.a_q16;
      if (k > 0xFFFFu) k = 0xFFFFu;
    }
    a_ = lim.a_q16;
    k_ = static_cast<uint16_t>(k);
    v_ = k * a_;
    stop_ = a_ * ((k * (k + 1u)) / 2u);  // B(k + 1)
  }
  k_max_ = lim.k_max;
  window_ = tim.window;
  gap_same_ = static_cast<int16_t>(tim.step_high + tim.step_low_min);
  gap_rev_ = static_cast<int16_t>(tim.step_high + tim.dir_setup);
  // Top speed in whole steps per window, + 1: target moves faster than this are jumps.
  const uint32_t cap = ((static_cast<uint32_t>(lim.k_max) * (a_ >> 8)) >> 8) + 1u;
  vt_cap_ = static_cast<uint8_t>(cap > 127u ? 127u : cap);
  p1_ = p1;
  period_k_ = 0;
}

namespace {
// |vt| k / 2 in whole steps, at most kMaxDistance: how far a target moving at vt steps per
// window (|vt| <= 127) gets while we brake from lattice speed k. 8 x 8 -> 16 bits for the
// usual k <= 255 (one `mul` on the AVR), else 16 x 16 -> 32.
inline int16_t target_lead(int16_t vt, uint16_t k) {
  if (k <= 0xFFu) {
    // |vt k| <= 127 * 255 fits 16 bits, signed; / 2 truncates toward zero like |vt| k / 2.
    return static_cast<int16_t>(static_cast<int16_t>(vt * static_cast<int16_t>(k)) / 2);
  }
  const uint8_t avt = static_cast<uint8_t>(vt < 0 ? -vt : vt);
  const uint32_t vk = mul_uu16(avt, k) >> 1;
  const int16_t lead = static_cast<int16_t>(vk > static_cast<uint32_t>(kMaxDistance) ? kMaxDistance : vk);
  return static_cast<int16_t>(vt < 0 ? -lead : lead);
}
}  // namespace

// One lattice step down: B(k) = B(k + 1) - k a.
inline void StepPlanner::brake() {
  stop_ -= v_;
  v_ -= a_;
  --k_;
}

// One lattice step up, none, or one down, for the remaining distance `along` (Q16, in the
// direction of motion) and `ahead` (along plus the moving target's lead). With stop_ =
// B(k + 1) (cruise one window, then brake to rest): accelerate if B(k + 2) = stop_ + v + a
// fits, cruise if stop_ fits, else brake. Returns the window's displacement (Q16).
inline uint32_t StepPlanner::next_speed(int32_t along, int32_t ahead) {
  if (along < 0 || ahead < 0 || k_ > k_max_) {
    // The target is behind us, or the top speed was lowered.
    brake();
    return v_;
  }
  // Room left after cruising one window and braking to rest (|.| < 2^31: both are below 2^31
  // at or below k_max); compared once, so ahead and stop_ need not stay in registers.
  const int32_t room = ahead - static_cast<int32_t>(stop_);
  const uint32_t v_up = v_ + a_;
  if (k_ < k_max_ && room >= static_cast<int32_t>(v_up)) {
    stop_ += v_up;  // B(k + 2) = B(k + 1) + (k + 1) a
    v_ = v_up;
    ++k_;
    return v_up;
  }
  if (k_ != 0) {
    if (room >= 0) return v_;  // cruise
    brake();
    if (k_ != 0) return v_;
  }
  // At rest on the lattice: creep the last sub-lattice distance in one window.
  const uint32_t left = static_cast<uint32_t>(along);
  return left < a_ ? left : 0u;
}

// Ticks between edges for a displacement of disp (> window) Q16 steps per window. On the
// lattice (k_ != 0: disp = k a) floor(P1 / k), cached until k changes; else exactly.
inline uint16_t StepPlanner::period_for(uint32_t disp) {
  if (k_ == period_k_ && k_ != 0) return period_;
  uint16_t p;
  if (k_ >= 2 && k_ <= kRecipMax && p1_ <= 0xFFFFu)
    p = div_small(static_cast<uint16_t>(p1_), k_);
  else if (k_ == 1 && p1_ <= 0xFFFFu)
    p = static_cast<uint16_t>(p1_);
  else if ((disp & 0xFFFFu) == 0 && disp <= (static_cast<uint32_t>(kRecipMax) << 16))
    // Whole steps (creeping to an integer target from rest): floor(65536 W / (65536 m)) = floor(W / m).
    p = disp == 0x10000u ? window_ : div_small(window_, static_cast<uint16_t>(disp >> 16));
  else
    p = udiv_q16(static_cast<uint32_t>(window_) << 16, disp);
  if (k_ != 0) {
    period_ = p;
    period_k_ = k_;
  }
  return p;
}

StepSegment StepPlanner::plan_moving(int32_t target) {
  // The last edge, from this window's start; none for the next window unless this one has one
  // (an edge before this window cannot constrain the next: the gaps are shorter than a
  // window minus a spill).
  const int16_t last_edge = last_edge_;
  last_edge_ = kNoEdge;

  // Remaining distance, Q16, signed.
  int32_t d = target - pos_;
  if (d > kMaxDistance) d = kMaxDistance;
  if (d < -kMaxDistance) d = -kMaxDistance;
  const int32_t rem = d * 65536 - static_cast<int32_t>(frac_);

  // Target velocity in steps per window (16 bits: a change of the target by a multiple of
  // 2^16 steps would read as a slow move, for one window); faster than the top speed: a jump.
  const int16_t dt = static_cast<int16_t>(static_cast<uint16_t>(target) - prev_target_);
  prev_target_ = static_cast<uint16_t>(target);

  int8_t dir;
  uint32_t disp;
  if (k_ == 0) {
    if (rem == 0) {
      disp_ = 0;
      return StepSegment{0, 0, 0, 0};
    }
    dir = rem > 0 ? 1 : -1;
    if (dir != dir_ && disp_ != 0) {
      // Crept the other way last window: rest one window, so |dv| <= a across the reversal.
      dir_ = dir;
      disp_ = 0;
      return StepSegment{0, 0, 0, 0};
    }
    dir_ = dir;
    // next_speed() at rest, shortened: along = |rem| > 0, the target's lead is 0 at k = 0, and
    // v_ = stop_ = 0 (v_ = k_ a_ and stop_ = B(k_ + 1) always).
    const int32_t along = dir > 0 ? rem : -rem;
    if (k_max_ != 0 && along >= static_cast<int32_t>(a_)) {
      stop_ = a_;
      v_ = a_;
      k_ = 1;
      disp = a_;
    } else {
      disp = static_cast<uint32_t>(along) < a_ ? static_cast<uint32_t>(along) : 0u;
    }
  } else {
    dir = dir_;
    const int32_t along = dir > 0 ? rem : -rem;  // distance in the direction of motion

    // Feed-forward of a moving target: compare the braking distance with the distance to where
    // the target will be. Relative to a target at vt the braking distance is about B(k) - vt k / 2
    // when following it (k near vt / a); k / 2 under-estimates the lead when faster (safe).
    const int16_t cap = vt_cap_;
    int16_t vt = (dt > cap || dt < -cap) ? 0 : dt;
    if (dir < 0) vt = static_cast<int16_t>(-vt);
    const int32_t ahead = along + static_cast<int32_t>(target_lead(vt, k_)) * 65536;  // |.| < 2^31

    disp = next_speed(along, ahead);
  }
  disp_ = disp;
  if (disp == 0) return StepSegment{0, 0, 0, 0};

  // Integer crossings in this window (floor(position) changes), and the distance to the first.
  const uint16_t frac = frac_;
  int32_t s;
  uint32_t d1;
  uint8_t n;
  if (dir > 0) {
    s = static_cast<int32_t>(frac + disp);
    n = static_cast<uint8_t>(s >> 16);
    pos_ += n;
    d1 = 65536u - frac;
  } else {
    s = static_cast<int32_t>(frac - disp);
    n = static_cast<uint8_t>(-(s >> 16));  // (arithmetic shift: a floor)
    pos_ -= n;
    d1 = frac;
  }
  frac_ = static_cast<uint16_t>(s);
  if (n == 0) return StepSegment{0, 0, 0, 0};

  const uint16_t window = window_;
  uint16_t t1;
  uint16_t period = 0;
  if (disp > window) {  // the period fits 16 bits
    period = period_for(disp);
    t1 = d1 > 0xFFFFu ? period : static_cast<uint16_t>(mul_uu16(static_cast<uint16_t>(d1), period) >> 16);
  } else {  // slow: at most one step in this window
    // (d1 <= 65536; d1 window as 16 x 16 unless d1 = 65536)
    t1 = udiv_q16(d1 > 0xFFFFu ? static_cast<uint32_t>(window) << 16 : mul_uu16(static_cast<uint16_t>(d1), window), disp);
  }

  // Keep the DM542's spacing from the previous edge (16 bits: times within a window and a gap).
  const int16_t gap = dir == last_dir_ ? gap_same_ : gap_rev_;
  int16_t first = static_cast<int16_t>(t1);
  if (first < last_edge + gap) first = static_cast<int16_t>(last_edge + gap);
  last_edge_ = static_cast<int16_t>(first + static_cast<uint16_t>(static_cast<uint8_t>(n - 1u) * period) - window);
  last_dir_ = dir;
  return StepSegment{static_cast<uint16_t>(first), period, n, dir};
}

}  // namespace wrist
