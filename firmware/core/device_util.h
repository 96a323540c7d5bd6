// Helpers shared by the device's translation units (device.cpp: commands, state, telemetry;
// device_reference.cpp: the reference from the target buffer). Internal to firmware/core.
#ifndef WRIST_DEVICE_UTIL_H
#define WRIST_DEVICE_UTIL_H

#include <stdint.h>

#include "fixed.h"

namespace wrist {
namespace device_util {

// ---- set-up time only: int64 allowed, never in the per-tick path (out of line: flash) -------
constexpr int64_t p2(int n) { return static_cast<int64_t>(1) << n; }
inline __attribute__((noinline)) int64_t div_round(int64_t n, int64_t d) {  // d > 0
  return n >= 0 ? (n + d / 2) / d : -((-n + d / 2) / d);
}
inline __attribute__((noinline)) bool fit32(int64_t v, int32_t& out) {
  if (v < static_cast<int64_t>(kI32Min) || v > static_cast<int64_t>(kI32Max)) return false;
  out = static_cast<int32_t>(v);
  return true;
}
inline __attribute__((noinline)) int32_t us_to_q16s(uint32_t us) { return static_cast<int32_t>((static_cast<int64_t>(us) << 16) / 1000000); }

inline bool later(uint32_t a, uint32_t b) { return static_cast<int32_t>(a - b) > 0; }  // a after b

inline Angle angle_from16(int16_t a) { return Angle{static_cast<int32_t>(a) * 16384}; }
// a << 14 as (a << 16) >> 2: byte moves and two shifts (avr-gcc loops over 14 one-bit shifts)
inline int32_t angle16_q28(int16_t a) {
  return static_cast<int32_t>(static_cast<uint32_t>(static_cast<uint16_t>(a)) << 16) >> 2;
}

// ---- per tick --------------------------------------------------------------------------------
// The motors' part of Device::output_ok: tension[m] <= tmax and -vmax <= steps[m] - prev[m] <= vmax
// for all four (the differences wrap as int32, as avr-gcc's do).
inline bool motors_ok_c(const Force* tension, const int32_t* steps, const int32_t* prev, int32_t tmax, int32_t vmax) {
  for (uint8_t m = 0; m < 4; ++m) {
    if (tension[m].raw > tmax) return false;
    const int32_t dv = static_cast<int32_t>(static_cast<uint32_t>(steps[m]) - static_cast<uint32_t>(prev[m]));
    if (dv > vmax || dv < -vmax) return false;
  }
  return true;
}
#if defined(__AVR__)
// The same by hand on the AVR (avr-gcc saves 18 registers for its loop: 289 cycles a call, this 190;
// tests/test_avr_motors_ok.py checks it against motors_ok_c). Arguments: tension r25:r24,
// steps r23:r22, prev r21:r20, tmax r19..r16, vmax r15..r12; the result in r24. Only the
// call-used registers change (r18..r27, r30, r31, r0). -vmax: vmax is small (a speed limit in
// steps a tick, + 2), its negation the C++'s.
// Two motors' step changes dv = steps[m] - prev[m] (Z, X walk the arrays) within -vmax
// (r21..r18) .. vmax (r15..r12), else a branch to FALSE.
#define WRIST_MOTOR_DV_OK(FALSE)                                   \
      ".rept 2\n\t"                                               \
      "ld   r22, Z+\n\t"                                          \
      "ld   r23, Z+\n\t"                                          \
      "ld   r24, Z+\n\t"                                          \
      "ld   r25, Z+\n\t"                                          \
      "ld   r0, X+\n\t"                                           \
      "sub  r22, r0\n\t"                                          \
      "ld   r0, X+\n\t"                                           \
      "sbc  r23, r0\n\t"                                          \
      "ld   r0, X+\n\t"                                           \
      "sbc  r24, r0\n\t"                                          \
      "ld   r0, X+\n\t"                                           \
      "sbc  r25, r0\n\t"                                          \
      "cp   r12, r22\n\t"                                         \
      "cpc  r13, r23\n\t"                                         \
      "cpc  r14, r24\n\t"                                         \
      "cpc  r15, r25\n\t"                                         \
      "brlt " FALSE "\n\t"                                        \
      "cp   r22, r18\n\t"                                         \
      "cpc  r23, r19\n\t"                                         \
      "cpc  r24, r20\n\t"                                         \
      "cpc  r25, r21\n\t"                                         \
      "brlt " FALSE "\n\t"                                        \
      ".endr\n\t"
__attribute__((naked, noinline)) inline bool motors_ok(const Force*, const int32_t*, const int32_t*, int32_t, int32_t) {
  // (the false exits within a branch's reach: one between the two loops, one at the end)
  __asm__ volatile(
      "movw r26, r24\n\t"  // X = tension
      "movw r30, r22\n\t"  // Z = steps
      ".rept 4\n\t"       // tension[m] > tmax: false
      "ld   r22, X+\n\t"
      "ld   r23, X+\n\t"
      "ld   r24, X+\n\t"
      "ld   r25, X+\n\t"
      "cp   r16, r22\n\t"
      "cpc  r17, r23\n\t"
      "cpc  r18, r24\n\t"
      "cpc  r19, r25\n\t"
      "brlt 8f\n\t"
      ".endr\n\t"
      "rjmp 1f\n"
      "8:\n\t"
      "ldi  r24, 0\n\t"
      "ret\n"
      "1:\n\t"
      "movw r26, r20\n\t"  // X = prev
      "clr  r18\n\t"       // r21..r18 = -vmax
      "clr  r19\n\t"
      "movw r20, r18\n\t"
      "sub  r18, r12\n\t"
      "sbc  r19, r13\n\t"
      "sbc  r20, r14\n\t"
      "sbc  r21, r15\n\t"
      WRIST_MOTOR_DV_OK("8b")  // motors 0, 1: the false exit before this block
      WRIST_MOTOR_DV_OK("9f")  // motors 2, 3: the one after it (a branch reaches 63 words)
      "ldi  r24, 1\n\t"
      "ret\n"
      "9:\n\t"
      "ldi  r24, 0\n\t"
      "ret");
}
#undef WRIST_MOTOR_DV_OK
#else
inline bool motors_ok(const Force* tension, const int32_t* steps, const int32_t* prev, int32_t tmax, int32_t vmax) {
  return motors_ok_c(tension, steps, prev, tmax, vmax);
}
#endif

}  // namespace device_util
}  // namespace wrist

#endif  // WRIST_DEVICE_UTIL_H
