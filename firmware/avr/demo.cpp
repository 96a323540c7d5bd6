#include "demo.h"

#include <avr/pgmspace.h>
#include <string.h>

#include "board.h"

namespace demo {
namespace {

// sin(2 pi i / 256) in Q15 (generated on the host in double precision).
const int16_t kSine[256] PROGMEM = {
    0, 804, 1608, 2410, 3212, 4011, 4808, 5602, 6393, 7179, 7962, 8739,
    9512, 10278, 11039, 11793, 12539, 13279, 14010, 14732, 15446, 16151, 16846, 17530,
    18204, 18868, 19519, 20159, 20787, 21403, 22005, 22594, 23170, 23731, 24279, 24811,
    25329, 25832, 26319, 26790, 27245, 27683, 28105, 28510, 28898, 29268, 29621, 29956,
    30273, 30571, 30852, 31113, 31356, 31580, 31785, 31971, 32137, 32285, 32412, 32521,
    32609, 32678, 32728, 32757, 32767, 32757, 32728, 32678, 32609, 32521, 32412, 32285,
    32137, 31971, 31785, 31580, 31356, 31113, 30852, 30571, 30273, 29956, 29621, 29268,
    28898, 28510, 28105, 27683, 27245, 26790, 26319, 25832, 25329, 24811, 24279, 23731,
    23170, 22594, 22005, 21403, 20787, 20159, 19519, 18868, 18204, 17530, 16846, 16151,
    15446, 14732, 14010, 13279, 12539, 11793, 11039, 10278, 9512, 8739, 7962, 7179,
    6393, 5602, 4808, 4011, 3212, 2410, 1608, 804, 0, -804, -1608, -2410,
    -3212, -4011, -4808, -5602, -6393, -7179, -7962, -8739, -9512, -10278, -11039, -11793,
    -12539, -13279, -14010, -14732, -15446, -16151, -16846, -17530, -18204, -18868, -19519, -20159,
    -20787, -21403, -22005, -22594, -23170, -23731, -24279, -24811, -25329, -25832, -26319, -26790,
    -27245, -27683, -28105, -28510, -28898, -29268, -29621, -29956, -30273, -30571, -30852, -31113,
    -31356, -31580, -31785, -31971, -32137, -32285, -32412, -32521, -32609, -32678, -32728, -32757,
    -32767, -32757, -32728, -32678, -32609, -32521, -32412, -32285, -32137, -31971, -31785, -31580,
    -31356, -31113, -30852, -30571, -30273, -29956, -29621, -29268, -28898, -28510, -28105, -27683,
    -27245, -26790, -26319, -25832, -25329, -24811, -24279, -23731, -23170, -22594, -22005, -21403,
    -20787, -20159, -19519, -18868, -18204, -17530, -16846, -16151, -15446, -14732, -14010, -13279,
    -12539, -11793, -11039, -10278, -9512, -8739, -7962, -7179, -6393, -5602, -4808, -4011,
    -3212, -2410, -1608, -804};

constexpr uint32_t kSweepAccel = 400000UL;     // steps/s^2
constexpr uint32_t kPingPongAccel = 2000000UL;  // steps/s^2

#define WRIST_LEVEL(L) wrist::make_limits(level_speed(L), kPingPongAccel, board::kTickHz, board::kStepTiming)
const wrist::StepperLimits kLimits[kLevels + 1] PROGMEM = {
    wrist::make_limits(12000UL, kSweepAccel, board::kTickHz, board::kStepTiming),
    WRIST_LEVEL(0), WRIST_LEVEL(1), WRIST_LEVEL(2), WRIST_LEVEL(3),
    WRIST_LEVEL(4), WRIST_LEVEL(5), WRIST_LEVEL(6), WRIST_LEVEL(7)};
#undef WRIST_LEVEL

int16_t sine(uint16_t phase_q8) {  // phase in 1/256 turn, Q8 fraction: linear interpolation
  const uint8_t i = static_cast<uint8_t>(phase_q8 >> 8);
  const int32_t a = static_cast<int16_t>(pgm_read_word(&kSine[i]));
  const int32_t b = static_cast<int16_t>(pgm_read_word(&kSine[static_cast<uint8_t>(i + 1u)]));
  return static_cast<int16_t>(a + (((b - a) * static_cast<int32_t>(phase_q8 & 0xFFu)) >> 8));
}

}  // namespace

// floor(t / kPingPongHalfPeriodMs) for t < kRepeatMs as (t * kHalfRecip) >> 21 (a 16 x 16 product,
// not a division: the bench's pattern should cost the loop little beside the device): exact,
// since the product's error t (kHalfRecip / 2^21 - 1 / 400) stays below 1 / 400 (checked below
// over every t).
constexpr uint32_t kHalfRecip = (1UL << 21) / kPingPongHalfPeriodMs + 1u;
constexpr uint16_t half_index(uint16_t t) {
  return static_cast<uint16_t>(static_cast<uint16_t>((static_cast<uint32_t>(t) * kHalfRecip) >> 16) >> 5);
}
constexpr bool half_index_exact() {
  for (uint16_t t = 0; t < kRepeatMs; ++t)
    if (half_index(t) != t / kPingPongHalfPeriodMs) return false;
  return true;
}
static_assert(half_index_exact(), "the ping-pong's half period by a product");

void targets(uint8_t pattern, uint8_t level, uint16_t t, int32_t* out) {
  (void)level;
  if (pattern == kPatternSweep) {
    // 512 ms per turn: phase_q8 = t * 65536 / 512 = t * 128 (modulo 2^16: t modulo 512)
    const uint16_t base = static_cast<uint16_t>(t * 128u);
    for (uint8_t m = 0; m < board::kMotors; ++m) {
      const int16_t s = sine(static_cast<uint16_t>(base + static_cast<uint16_t>(m) * 16384u));
      out[m] = (static_cast<int32_t>(s) * kSweepAmplitude) >> 15;
    }
  } else if (pattern == kPatternPingPong) {
    const bool up = (half_index(t) & 1u) == 0;
    for (uint8_t m = 0; m < board::kMotors; ++m) out[m] = up ? kPingPongAmplitude : -kPingPongAmplitude;
  }
}

wrist::StepperLimits limits(uint8_t pattern, uint8_t level) {
  wrist::StepperLimits l;
  const uint8_t i = pattern == kPatternPingPong ? static_cast<uint8_t>(1u + (level & 7u)) : 0u;
  memcpy_P(&l, &kLimits[i], sizeof l);
  return l;
}

}  // namespace demo
