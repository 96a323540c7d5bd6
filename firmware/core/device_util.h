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

}  // namespace device_util
}  // namespace wrist

#endif  // WRIST_DEVICE_UTIL_H
