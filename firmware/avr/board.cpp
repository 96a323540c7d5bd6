// Control tick (Timer2), watchdog, stack paint.
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "board.h"

// ---- boot: paint the stack, stop a watchdog left running by a watchdog reset ----
extern "C" {
extern uint8_t _end;     // end of .data/.bss/.noinit (the heap is unused)
extern uint8_t __stack;  // RAMEND
uint8_t g_mcusr __attribute__((section(".noinit")));

// .init1 runs before the stack is in use: fill [_end, RAMEND] with 0xC5 so the harness (or a
// debugger) can find the deepest stack point as the first byte from _end that is not 0xC5.
void wrist_paint_stack() __attribute__((naked, used, section(".init1")));
void wrist_paint_stack() {
  __asm__ volatile(
      "    ldi r30, lo8(_end)\n"
      "    ldi r31, hi8(_end)\n"
      "    ldi r24, 0xC5\n"
      "    ldi r25, hi8(__stack)\n"
      "    rjmp 2f\n"
      "1:  st Z+, r24\n"
      "2:  cpi r30, lo8(__stack)\n"
      "    cpc r31, r25\n"
      "    brlo 1b\n"
      "    breq 1b\n" ::);
}

// .init3: keep the reset cause, and disable the watchdog (it stays on after a watchdog reset).
void wrist_wdt_off() __attribute__((naked, used, section(".init3")));
void wrist_wdt_off() {
  g_mcusr = MCUSR;
  MCUSR = 0;
  wdt_disable();
}
}

namespace board {
volatile uint32_t g_ticks;
}

ISR(TIMER2_COMPA_vect) { board::g_ticks = board::g_ticks + 1u; }

namespace board {

void tick_init() {
  TCCR2B = 0;
  TCCR2A = _BV(WGM21);  // CTC, TOP = OCR2A
  OCR2A = static_cast<uint8_t>(kCpuHz / 64 / kTickHz - 1);  // 249: 64 * 250 = 16,000 cycles
  TIMSK2 = _BV(OCIE2A);
  static_assert(kCpuHz / 64 / kTickHz * 64 == kStepTiming.window, "tick == window");
}

void watchdog_start() { wdt_enable(WDTO_120MS); }
uint8_t reset_cause() { return g_mcusr; }

}  // namespace board
