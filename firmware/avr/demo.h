// Built-in step patterns, so the board (and the PIL twin) has something real to do before
// the command layer exists. Selected on PK0..PK2 (A8..A10, active low): 1 = sine sweep of
// all four motors, 2 = ping-pong at a speed level read on PK3..PK5 (A11..A13, active low).
#ifndef WRIST_AVR_DEMO_H
#define WRIST_AVR_DEMO_H

#include <stdint.h>

#include "stepper.h"

namespace demo {

constexpr uint8_t kPatternSweep = 1;
constexpr uint8_t kPatternPingPong = 2;

// Sweep: 800 steps amplitude, 512 ms period, motors 90 degrees apart (peak 9,817 steps/s).
constexpr int32_t kSweepAmplitude = 800;
// Ping-pong: +-4000 steps, reversing every 400 ms; level L runs at 5,000 (L + 1) steps/s.
constexpr int32_t kPingPongAmplitude = 4000;
constexpr uint16_t kPingPongHalfPeriodMs = 400;
constexpr uint8_t kLevels = 8;
constexpr uint32_t level_speed(uint8_t level) { return 5000UL * (level + 1UL); }

// Both patterns repeat after kRepeatMs (the sweep's 512 ms and the ping-pong's 800 divide it):
// the caller counts the pattern's ticks modulo kRepeatMs (16 bits, no 32-bit division a tick).
constexpr uint16_t kRepeatMs = 12800;
static_assert(kRepeatMs % 512u == 0 && kRepeatMs % (2u * kPingPongHalfPeriodMs) == 0, "a common period");
// Targets for tick t (0 <= t < kRepeatMs) of the pattern (t counts from the pattern's start,
// modulo kRepeatMs).
void targets(uint8_t pattern, uint8_t level, uint16_t t, int32_t* out);
// Limits of a pattern (from a flash table).
wrist::StepperLimits limits(uint8_t pattern, uint8_t level);

}  // namespace demo

#endif  // WRIST_AVR_DEMO_H
