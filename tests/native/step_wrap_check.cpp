// The step interrupt (firmware/avr/steps.cpp, as in the image) at its edge cases, for
// tests/test_pil_steps.py, in the PIL twin: segments queued by hand, one trial per wrap of the
// step timers, each traced as a tick (kTickBegin / kTickEnd: the harness's control_ticks counts
// the trials completed, its steps the pulses, its step error every rising edge against its plan).
//   (1) arming an idle motor while the count passes its comparator's last value (its last
//       falling edge: an idle compare unit still matches it once a wrap), swept across it;
//   (2) a falling edge at rise + kPulse = each count 0..7 just after the wrap (a one-step and a
//       two-step segment each: the interrupt's queue-empty and next-rise paths);
//   (3) the interrupt held off past its rising edge (interrupts off up to a swept count), so
//       that it places the falling edge at now + kFallLead, swept across the wrap.
#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "trace.h"

namespace {

constexpr uint16_t kPulse = 56;  // firmware/avr/steps.cpp
constexpr uint8_t kArmTrials = 240;
constexpr uint8_t kWrapTrials = 16;
constexpr uint8_t kLateTrials = 160;

// Waits for the next wrap of the step timers (they run in step), then for count `at`.
void next_wrap(uint16_t at) {
  while (TCNT1 >= 0x1000u) {
  }
  while (TCNT1 < at) {
  }
}

bool any_busy() {
  for (uint8_t m = 0; m < board::kMotors; ++m)
    if (board::steps_busy(m)) return true;
  return false;
}

void push(uint8_t m, uint16_t rise, uint8_t count) {
  const wrist::StepSegment s{rise, 1000, count, 1};
  const uint8_t sreg = SREG;
  cli();
  board::steps_push(m, s, 0);
  SREG = sreg;
}

}  // namespace

int main() {
  board::steps_init();
  for (uint8_t m = 0; m < board::kMotors; ++m) board::steps_enable(m, true);
  board::timers_start();
  trace::mark(trace::kTimersStarted);
  sei();
  uint16_t trial = 0;
  for (uint8_t k = 0; k < kArmTrials; ++k, ++trial) {  // (1)
    const uint8_t m = k & 3u;
    const uint16_t rise = 0x5000u, fall = static_cast<uint16_t>(rise + kPulse);
    next_wrap(0x4000u);
    trace::mark(trace::kTickBegin, trial);
    push(m, rise, 1);
    while (any_busy()) {
    }
    // a wrap later, armed at a swept distance from `fall` (the load comes some 230 cycles later)
    next_wrap(static_cast<uint16_t>(fall - 400u));
    cli();
    while (TCNT1 < static_cast<uint16_t>(fall - 360u + 4u * (k >> 2))) {
    }
    push(m, static_cast<uint16_t>(fall + 20000u), 1);
    sei();
    while (any_busy()) {
    }
    trace::mark(trace::kTickEnd);
  }
  for (uint8_t k = 0; k < kWrapTrials; ++k, ++trial) {  // (2)
    next_wrap(0x4000u);
    trace::mark(trace::kTickBegin, trial);
    for (uint8_t m = 0; m < board::kMotors; ++m) {
      const uint16_t j = static_cast<uint16_t>(((k >> 1) + 3u * m) & 7u);
      push(m, static_cast<uint16_t>(0u - kPulse + j), static_cast<uint8_t>(1u + (k & 1u)));
    }
    while (any_busy()) {
    }
    trace::mark(trace::kTickEnd);
  }
  for (uint8_t k = 0; k < kLateTrials; ++k, ++trial) {  // (3), one motor a trial
    const uint8_t m = k & 3u;
    const uint16_t hold = static_cast<uint16_t>(65536u - 60u + (k >> 2));
    next_wrap(0x4000u);
    trace::mark(trace::kTickBegin, trial);
    push(m, static_cast<uint16_t>(hold - 100u), 1);
    while (TCNT1 < static_cast<uint16_t>(hold - 200u)) {
    }
    cli();
    while (TCNT1 < hold) {
    }
    sei();
    while (any_busy()) {
    }
    trace::mark(trace::kTickEnd);
  }
  __asm__ volatile("cli\n\tsleep");  // ends the simulation
}
