// Markers for the processor-in-the-loop harness (sim/pil): the firmware writes the general
// purpose I/O registers GPIOR0..2 (one `out`, 1 cycle each, no effect on hardware), the
// harness timestamps every write to GPIOR0 with the exact cycle. Part of the flashed image:
// what is measured is what is flashed.
//
//   GPIOR0 = code          code: see below
//   GPIOR2:GPIOR1 = value  written before GPIOR0 when the code carries a 16-bit value
#ifndef WRIST_AVR_TRACE_H
#define WRIST_AVR_TRACE_H

#include <avr/io.h>
#include <stdint.h>

namespace trace {

enum : uint8_t {
  kTickBegin = 0x01,   // control tick work starts (main loop), value = tick number (low 16 bits)
  kTickEnd = 0x02,     // control tick work done
  kPlanBegin = 0x03,   // step planning of the tick starts
  kPlanEnd = 0x04,     // step planning done
  kBoot = 0x05,        // main() reached, value = MCUSR at reset
  kOverrun = 0x06,     // tick boundaries passed while the previous tick's work ran, value = count
  kTimersStarted = 0x07,  // the tick and step timers started together (MCU time 0)
  kTickLate = 0x08,    // the tick's work ended in the next period (in time: board::kPlanAhead)
  kPlanned = 0x10,     // | motor: a STEP rising edge is scheduled at timer count = value
  kLate = 0x20,        // | motor: that rising edge could not be placed in time, moved to value
  kLateFall = 0x30,    // | motor: a falling edge placed late (a longer pulse), at value
};

__attribute__((always_inline)) inline void mark(uint8_t code) { GPIOR0 = code; }
// With a value: the three writes must not be split by an interrupt that marks too (its value
// would replace ours), so main-loop marks run with interrupts off; in an ISR (I = 0) use mark_isr.
__attribute__((always_inline)) inline void mark_isr(uint8_t code, uint16_t value) {
  GPIOR2 = static_cast<uint8_t>(value >> 8);
  GPIOR1 = static_cast<uint8_t>(value & 0xFFu);
  GPIOR0 = code;
}
__attribute__((always_inline)) inline void mark(uint8_t code, uint16_t value) {
  const uint8_t s = SREG;
  __asm__ volatile("cli" ::: "memory");
  mark_isr(code, value);
  SREG = s;
}

}  // namespace trace

#endif  // WRIST_AVR_TRACE_H
