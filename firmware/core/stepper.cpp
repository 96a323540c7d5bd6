// Step-timing planner (see stepper.h for the model).
#include "stepper.h"

#include <stddef.h>  // offsetof (plan_moving's assembly)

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
#if defined(__AVR__)
// div_small out of line, for plan_moving's assembly (n in r25:r24, k in r23:r22, the result in r25:r24).
__attribute__((noinline, used)) uint16_t div_small_call(uint16_t n, uint16_t k) { return div_small(n, k); }
#endif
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

#if !defined(__AVR__)
StepSegment StepPlanner::plan_moving(int32_t target) { return plan_moving_c(target); }
#else
// plan_moving_c's steps for a planner moving at 1 <= k_ <= 255 that still moves after the window
// (accelerates, cruises or brakes to k >= 1), with disp > window_ and the new k's period cached or
// p1_ < 2^16 (floor(p1_ / k) from the reciprocal table); anything else (checked before any state
// changes) goes to plan_moving_c whole (a jump: this, the target and the result in the same registers). About 230 cycles cruising (plan_moving_c: about 510). The
// same values bit for bit: tests/native_stepper/stepper_check.cpp on the AVR against the host.
// In: this r25:r24, target r23..r20; out: the StepSegment in r18..r23 (first, period, count, dir).
// Z = this throughout; r14..r17 saved; the target stays in r20..r23 until the last fallback.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wreturn-type"
StepSegment StepPlanner::plan_moving(StepPlanner*, int32_t) {
  __asm__ volatile(
      "movw r30, r24\n\t"
      "ldd  r19, Z+%[k]\n\t"  // k (r19): 1..255, else plan_moving_c
      "ldd  r18, Z+%[k]+1\n\t"
      "cpse r18, __zero_reg__\n\t"
      "rjmp 90f\n\t"
      "cpse r19, __zero_reg__\n\t"
      "rjmp 1f\n\t"
      "rjmp 90f\n"
      "1:\n\t"
      "push r14\n\t"
      "push r15\n\t"
      "push r16\n\t"
      "push r17\n\t"
      // d = target - pos_ (r14..r17), clamped to +-kMaxDistance: its low half in r25:r24
      "movw r14, r20\n\t"
      "movw r16, r22\n\t"
      "ldd  r26, Z+%[pos]\n\t"
      "sub  r14, r26\n\t"
      "ldd  r26, Z+%[pos]+1\n\t"
      "sbc  r15, r26\n\t"
      "ldd  r26, Z+%[pos]+2\n\t"
      "sbc  r16, r26\n\t"
      "ldd  r26, Z+%[pos]+3\n\t"
      "sbc  r17, r26\n\t"
      "movw r24, r14\n\t"
      "cp   r14, __zero_reg__\n\t"  // d >= 16384
      "ldi  r26, 0x40\n\t"
      "cpc  r15, r26\n\t"
      "cpc  r16, __zero_reg__\n\t"
      "cpc  r17, __zero_reg__\n\t"
      "brlt 2f\n\t"
      "ldi  r24, 0xFF\n\t"
      "ldi  r25, 0x3F\n\t"
      "rjmp 3f\n"
      "2:\n\t"
      "ldi  r26, 0x01\n\t"  // d < -16383
      "cp   r14, r26\n\t"
      "ldi  r26, 0xC0\n\t"
      "cpc  r15, r26\n\t"
      "ldi  r26, 0xFF\n\t"
      "cpc  r16, r26\n\t"
      "cpc  r17, r26\n\t"
      "brge 3f\n\t"
      "ldi  r24, 0x01\n\t"
      "ldi  r25, 0xC0\n"
      "3:\n\t"
      // rem = d 2^16 - frac_ (r14..r17)
      "ldd  r26, Z+%[frac]\n\t"
      "ldd  r27, Z+%[frac]+1\n\t"
      "clr  r14\n\t"
      "sub  r14, r26\n\t"
      "mov  r15, __zero_reg__\n\t"
      "sbc  r15, r27\n\t"
      "movw r16, r24\n\t"
      "sbc  r16, __zero_reg__\n\t"
      "sbc  r17, __zero_reg__\n\t"
      // along = rem in the direction of motion (dir_ in r27)
      "ldd  r27, Z+%[dir]\n\t"
      "sbrs r27, 7\n\t"
      "rjmp 4f\n\t"
      "ldi  r26, 0xFF\n\t"
      "com  r17\n\t"
      "com  r16\n\t"
      "com  r15\n\t"
      "neg  r14\n\t"
      "sbc  r15, r26\n\t"
      "sbc  r16, r26\n\t"
      "sbc  r17, r26\n"
      "4:\n\t"
      // dt = (uint16) target - prev_target_ (r25:r24); vt = dt when |dt| <= vt_cap_ (dt + cap <= 2 cap,
      // unsigned), else 0 (r18), negated for dir < 0
      "movw r24, r20\n\t"
      "ldd  r26, Z+%[prev]\n\t"
      "sub  r24, r26\n\t"
      "ldd  r26, Z+%[prev]+1\n\t"
      "sbc  r25, r26\n\t"
      "ldd  r26, Z+%[cap]\n\t"
      "mov  r18, r24\n\t"
      "add  r24, r26\n\t"
      "adc  r25, __zero_reg__\n\t"
      "lsl  r26\n\t"
      "cp   r26, r24\n\t"
      "cpc  __zero_reg__, r25\n\t"
      "brcc 5f\n\t"
      "clr  r18\n"
      "5:\n\t"
      "sbrc r27, 7\n\t"
      "neg  r18\n\t"
      // ahead = along + target_lead(vt, k) 2^16 (r14, r15, r24, r25); the lead vt k / 2 toward zero
      "mulsu r18, r19\n\t"
      "movw r24, r0\n\t"
      "clr  __zero_reg__\n\t"
      "sbrc r25, 7\n\t"
      "adiw r24, 1\n\t"
      "asr  r25\n\t"
      "ror  r24\n\t"
      "add  r24, r16\n\t"
      "adc  r25, r17\n\t"
      // next_speed: brake if along < 0, ahead < 0 or k > k_max_
      "sbrc r17, 7\n\t"
      "rjmp 20f\n\t"
      "sbrc r25, 7\n\t"
      "rjmp 20f\n\t"
      "ldd  r26, Z+%[kmax]\n\t"
      "ldd  r27, Z+%[kmax]+1\n\t"
      "cp   r26, r19\n\t"
      "cpc  r27, __zero_reg__\n\t"
      "brcs 20f\n\t"
      "clt\n\t"  // T: k < k_max_
      "breq 6f\n\t"
      "set\n"
      "6:\n\t"
      // room = ahead - stop_ (r14, r15, r24, r25); v_ (r16, r17, r26, r27)
      "ldd  r0, Z+%[stop]\n\t"
      "sub  r14, r0\n\t"
      "ldd  r0, Z+%[stop]+1\n\t"
      "sbc  r15, r0\n\t"
      "ldd  r0, Z+%[stop]+2\n\t"
      "sbc  r24, r0\n\t"
      "ldd  r0, Z+%[stop]+3\n\t"
      "sbc  r25, r0\n\t"
      "ldd  r16, Z+%[v]\n\t"
      "ldd  r17, Z+%[v]+1\n\t"
      "ldd  r26, Z+%[v]+2\n\t"
      "ldd  r27, Z+%[v]+3\n\t"
      "brtc 7f\n\t"
      // accelerate when room >= v_ + a_ (signed): disp = v_ + a_, newk = k + 1 (r25:r24)
      "ldd  r0, Z+%[a]\n\t"
      "add  r16, r0\n\t"
      "ldd  r0, Z+%[a]+1\n\t"
      "adc  r17, r0\n\t"
      "ldd  r0, Z+%[a]+2\n\t"
      "adc  r26, r0\n\t"
      "ldd  r0, Z+%[a]+3\n\t"
      "adc  r27, r0\n\t"
      "cp   r14, r16\n\t"
      "cpc  r15, r17\n\t"
      "cpc  r24, r26\n\t"
      "cpc  r25, r27\n\t"
      "brlt 8f\n\t"
      "mov  r24, r19\n\t"
      "clr  r25\n\t"
      "adiw r24, 1\n\t"
      "rjmp 30f\n"
      "8:\n\t"  // no room to accelerate: v_ again
      "ldd  r16, Z+%[v]\n\t"
      "ldd  r17, Z+%[v]+1\n\t"
      "ldd  r26, Z+%[v]+2\n\t"
      "ldd  r27, Z+%[v]+3\n"
      "7:\n\t"  // cruise (disp = v_, newk = k) if room >= 0, else brake
      "sbrc r25, 7\n\t"
      "rjmp 21f\n\t"
      "mov  r24, r19\n\t"
      "clr  r25\n\t"
      "rjmp 30f\n"
      "20:\n\t"  // brake, v_ not loaded yet
      "ldd  r16, Z+%[v]\n\t"
      "ldd  r17, Z+%[v]+1\n\t"
      "ldd  r26, Z+%[v]+2\n\t"
      "ldd  r27, Z+%[v]+3\n"
      "21:\n\t"  // brake: disp = v_ - a_, newk = k - 1; to rest (k = 1): plan_moving_c
      "cpi  r19, 1\n\t"
      "brne 22f\n\t"
      "rjmp 91f\n"
      "22:\n\t"
      "ldd  r0, Z+%[a]\n\t"
      "sub  r16, r0\n\t"
      "ldd  r0, Z+%[a]+1\n\t"
      "sbc  r17, r0\n\t"
      "ldd  r0, Z+%[a]+2\n\t"
      "sbc  r26, r0\n\t"
      "ldd  r0, Z+%[a]+3\n\t"
      "sbc  r27, r0\n\t"
      "mov  r24, r19\n\t"
      "clr  r25\n\t"
      "sbiw r24, 1\n"
      // disp (r16, r17, r26, r27), newk (r25:r24): plan_moving_c unless disp > window_ and newk's
      // period is cached (T clear) or p1_ < 2^16 (T set: to compute)
      "30:\n\t"
      "ldd  r18, Z+%[win]\n\t"
      "ldd  r0, Z+%[win]+1\n\t"
      "cp   r18, r16\n\t"
      "cpc  r0, r17\n\t"
      "cpc  __zero_reg__, r26\n\t"
      "cpc  __zero_reg__, r27\n\t"
      "brcs 31f\n\t"
      "rjmp 91f\n"
      "31:\n\t"
      "ldd  r18, Z+%[pk]\n\t"
      "ldd  r0, Z+%[pk]+1\n\t"
      "clt\n\t"
      "cp   r18, r24\n\t"
      "cpc  r0, r25\n\t"
      "breq 33f\n\t"
      "set\n\t"
      "ldd  r18, Z+%[p1]+2\n\t"
      "ldd  r0, Z+%[p1]+3\n\t"
      "or   r18, r0\n\t"
      "breq 33f\n\t"
      "rjmp 91f\n"
      // commit: prev_target_; stop_ (accelerate: + disp, brake: - the old v_); k_ = newk; v_ = disp_ = disp
      "33:\n\t"
      "std  Z+%[prev], r20\n\t"
      "std  Z+%[prev]+1, r21\n\t"
      "cp   r19, r24\n\t"
      "cpc  __zero_reg__, r25\n\t"
      "breq 36f\n\t"
      "ldd  r20, Z+%[stop]\n\t"
      "ldd  r21, Z+%[stop]+1\n\t"
      "ldd  r22, Z+%[stop]+2\n\t"
      "ldd  r23, Z+%[stop]+3\n\t"
      "brcs 34f\n\t"
      "ldd  r0, Z+%[v]\n\t"
      "sub  r20, r0\n\t"
      "ldd  r0, Z+%[v]+1\n\t"
      "sbc  r21, r0\n\t"
      "ldd  r0, Z+%[v]+2\n\t"
      "sbc  r22, r0\n\t"
      "ldd  r0, Z+%[v]+3\n\t"
      "sbc  r23, r0\n\t"
      "rjmp 35f\n"
      "34:\n\t"
      "add  r20, r16\n\t"
      "adc  r21, r17\n\t"
      "adc  r22, r26\n\t"
      "adc  r23, r27\n"
      "35:\n\t"
      "std  Z+%[stop], r20\n\t"
      "std  Z+%[stop]+1, r21\n\t"
      "std  Z+%[stop]+2, r22\n\t"
      "std  Z+%[stop]+3, r23\n\t"
      "std  Z+%[k], r24\n\t"
      "std  Z+%[k]+1, r25\n\t"
      "std  Z+%[v], r16\n\t"
      "std  Z+%[v]+1, r17\n\t"
      "std  Z+%[v]+2, r26\n\t"
      "std  Z+%[v]+3, r27\n"
      "36:\n\t"
      "std  Z+%[disp], r16\n\t"
      "std  Z+%[disp]+1, r17\n\t"
      "std  Z+%[disp]+2, r26\n\t"
      "std  Z+%[disp]+3, r27\n\t"
      // crossings: s = frac_ +- disp (r20, r21; frac_ = s), n (r22), d1 (r19:r18: 65536 - frac_ or frac_)
      "ldd  r14, Z+%[frac]\n\t"
      "ldd  r15, Z+%[frac]+1\n\t"
      "ldd  r23, Z+%[dir]\n\t"
      "movw r20, r14\n\t"
      "sbrc r23, 7\n\t"
      "rjmp 37f\n\t"
      "add  r20, r16\n\t"
      "adc  r21, r17\n\t"
      "mov  r22, r26\n\t"
      "adc  r22, __zero_reg__\n\t"
      "mov  r18, __zero_reg__\n\t"
      "sub  r18, r14\n\t"
      "mov  r19, __zero_reg__\n\t"
      "sbc  r19, r15\n\t"
      "ldd  r0, Z+%[pos]\n\t"  // pos_ += n
      "add  r0, r22\n\t"
      "std  Z+%[pos], r0\n\t"
      "ldd  r0, Z+%[pos]+1\n\t"
      "adc  r0, __zero_reg__\n\t"
      "std  Z+%[pos]+1, r0\n\t"
      "ldd  r0, Z+%[pos]+2\n\t"
      "adc  r0, __zero_reg__\n\t"
      "std  Z+%[pos]+2, r0\n\t"
      "ldd  r0, Z+%[pos]+3\n\t"
      "adc  r0, __zero_reg__\n\t"
      "std  Z+%[pos]+3, r0\n\t"
      "rjmp 38f\n"
      "37:\n\t"
      "sub  r20, r16\n\t"
      "sbc  r21, r17\n\t"
      "mov  r22, __zero_reg__\n\t"
      "sbc  r22, r26\n\t"
      "neg  r22\n\t"
      "movw r18, r14\n\t"
      "ldd  r0, Z+%[pos]\n\t"  // pos_ -= n
      "sub  r0, r22\n\t"
      "std  Z+%[pos], r0\n\t"
      "ldd  r0, Z+%[pos]+1\n\t"
      "sbc  r0, __zero_reg__\n\t"
      "std  Z+%[pos]+1, r0\n\t"
      "ldd  r0, Z+%[pos]+2\n\t"
      "sbc  r0, __zero_reg__\n\t"
      "std  Z+%[pos]+2, r0\n\t"
      "ldd  r0, Z+%[pos]+3\n\t"
      "sbc  r0, __zero_reg__\n\t"
      "std  Z+%[pos]+3, r0\n"
      "38:\n\t"
      "std  Z+%[frac], r20\n\t"
      "std  Z+%[frac]+1, r21\n\t"
      "tst  r22\n\t"
      "brne 40f\n\t"
      "ldi  r24, 0x00\n\t"  // no edge: last_edge_ = kNoEdge, the segment empty
      "ldi  r25, 0x80\n\t"
      "std  Z+%[le], r24\n\t"
      "std  Z+%[le]+1, r25\n\t"
      "clr  r18\n\t"
      "clr  r19\n\t"
      "movw r20, r18\n\t"
      "clr  r23\n\t"
      "rjmp 99f\n"
      // the period (r21:r20): cached, or p1_ (newk = 1) or div_small(p1_, newk), then cached
      "40:\n\t"
      "brts 41f\n\t"
      "ldd  r20, Z+%[per]\n\t"
      "ldd  r21, Z+%[per]+1\n\t"
      "rjmp 43f\n"
      "41:\n\t"
      "std  Z+%[pk], r24\n\t"
      "std  Z+%[pk]+1, r25\n\t"
      "ldd  r20, Z+%[p1]\n\t"
      "ldd  r21, Z+%[p1]+1\n\t"
      "cpi  r24, 1\n\t"
      "cpc  r25, __zero_reg__\n\t"
      "breq 42f\n\t"
      "push r18\n\t"
      "push r19\n\t"
      "push r22\n\t"
      "push r30\n\t"
      "push r31\n\t"
      "movw r22, r24\n\t"
      "movw r24, r20\n\t"
      "call %x[divs]\n\t"
      "movw r20, r24\n\t"
      "pop  r31\n\t"
      "pop  r30\n\t"
      "pop  r22\n\t"
      "pop  r19\n\t"
      "pop  r18\n"
      "42:\n\t"
      "std  Z+%[per], r20\n\t"
      "std  Z+%[per]+1, r21\n"
      // t1 = hi16(d1 period) (r25:r24); d1 = 65536 (dir > 0, frac_ was 0): the period
      "43:\n\t"
      "movw r24, r20\n\t"
      "ldd  r23, Z+%[dir]\n\t"
      "mov  r0, r18\n\t"
      "or   r0, r19\n\t"
      "brne 44f\n\t"
      "sbrs r23, 7\n\t"
      "rjmp 45f\n"
      "44:\n\t"
      "mul  r19, r21\n\t"
      "movw r24, r0\n\t"
      "mul  r18, r20\n\t"
      "mov  r26, r1\n\t"
      "clr  r27\n\t"
      "mul  r18, r21\n\t"
      "add  r26, r0\n\t"
      "adc  r24, r1\n\t"
      "adc  r25, r27\n\t"
      "mul  r19, r20\n\t"
      "add  r26, r0\n\t"
      "adc  r24, r1\n\t"
      "adc  r25, r27\n\t"
      "clr  __zero_reg__\n"
      "45:\n\t"
      // gap by last_dir_ (then last_dir_ = dir); first = max(t1, last_edge_ + gap), 16-bit signed
      "ldd  r0, Z+%[ldir]\n\t"
      "std  Z+%[ldir], r23\n\t"
      "ldd  r26, Z+%[gsame]\n\t"
      "ldd  r27, Z+%[gsame]+1\n\t"
      "cp   r0, r23\n\t"
      "breq 46f\n\t"
      "ldd  r26, Z+%[grev]\n\t"
      "ldd  r27, Z+%[grev]+1\n"
      "46:\n\t"
      "ldd  r0, Z+%[le]\n\t"
      "add  r26, r0\n\t"
      "ldd  r0, Z+%[le]+1\n\t"
      "adc  r27, r0\n\t"
      "cp   r24, r26\n\t"
      "cpc  r25, r27\n\t"
      "brge 47f\n\t"
      "movw r24, r26\n"
      "47:\n\t"
      // last_edge_ = first + (n - 1) period - window_ (16 bits)
      "mov  r16, r22\n\t"
      "dec  r16\n\t"
      "mul  r16, r20\n\t"
      "movw r26, r0\n\t"
      "mul  r16, r21\n\t"
      "add  r27, r0\n\t"
      "clr  __zero_reg__\n\t"
      "add  r26, r24\n\t"
      "adc  r27, r25\n\t"
      "ldd  r0, Z+%[win]\n\t"
      "sub  r26, r0\n\t"
      "ldd  r0, Z+%[win]+1\n\t"
      "sbc  r27, r0\n\t"
      "std  Z+%[le], r26\n\t"
      "std  Z+%[le]+1, r27\n\t"
      "movw r18, r24\n"  // {first, period, n, dir}
      "99:\n\t"
      "pop  r17\n\t"
      "pop  r16\n\t"
      "pop  r15\n\t"
      "pop  r14\n\t"
      "ret\n"
      "91:\n\t"  // plan_moving_c, nothing changed yet
      "pop  r17\n\t"
      "pop  r16\n\t"
      "pop  r15\n\t"
      "pop  r14\n"
      "90:\n\t"
      "movw r24, r30\n\t"
      "jmp  _ZN5wrist11StepPlanner13plan_moving_cEl\n\t"  // plan_moving_c(int32_t): the same registers
      :
      : [pos] "n"(offsetof(StepPlanner, pos_)), [frac] "n"(offsetof(StepPlanner, frac_)),
        [k] "n"(offsetof(StepPlanner, k_)), [dir] "n"(offsetof(StepPlanner, dir_)),
        [ldir] "n"(offsetof(StepPlanner, last_dir_)), [cap] "n"(offsetof(StepPlanner, vt_cap_)),
        [a] "n"(offsetof(StepPlanner, a_)), [v] "n"(offsetof(StepPlanner, v_)), [stop] "n"(offsetof(StepPlanner, stop_)),
        [disp] "n"(offsetof(StepPlanner, disp_)), [p1] "n"(offsetof(StepPlanner, p1_)),
        [kmax] "n"(offsetof(StepPlanner, k_max_)), [win] "n"(offsetof(StepPlanner, window_)),
        [gsame] "n"(offsetof(StepPlanner, gap_same_)), [grev] "n"(offsetof(StepPlanner, gap_rev_)),
        [per] "n"(offsetof(StepPlanner, period_)), [pk] "n"(offsetof(StepPlanner, period_k_)),
        [le] "n"(offsetof(StepPlanner, last_edge_)), [prev] "n"(offsetof(StepPlanner, prev_target_)),
        [divs] "i"(&div_small_call));
}  // (no return statement: the assembly returns; not __builtin_unreachable, which makes the callers noreturn)
#pragma GCC diagnostic pop
#endif

StepSegment StepPlanner::plan_moving_c(int32_t target) {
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
