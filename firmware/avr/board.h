// The ATmega2560 board layer: USART0, the 1 kHz control tick, STEP/DIR/ENABLE generation,
// EEPROM, the watchdog. Thin: the planning lives in firmware/core (stepper.h).
//
// Timers (16 MHz clock, all started together):
//   Timer2  CTC, clk/64, OCR2A = 249: the 1 kHz control tick (TIMER2_COMPA), 16,000 cycles.
//   Timer1/3/4/5  normal mode, clk/1, free running 16-bit: one per motor. Channel A's output
//     compare toggles that motor's STEP pin (OCnA) in hardware at the planned count, so an
//     edge lands on its exact cycle even while another interrupt runs. The TIMERn_COMPA
//     interrupt after each edge loads the next one: after a rising edge the falling edge
//     (step_high ticks later), after a falling edge the next rising edge (and DIR, if the
//     direction changes). Windows: control tick t plans the window that starts at count
//     (t + kPlanAhead) * 16000 mod 65536 on every motor timer: two ticks ahead, so that a tick
//     (with the main loop's work before it) may end anywhere within the next period and its
//     edges still land on their planned cycles. The price is one more millisecond between a
//     tick and its motion.
#ifndef WRIST_AVR_BOARD_H
#define WRIST_AVR_BOARD_H

#include <stdint.h>

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "pins.h"
#include "stepper.h"

namespace board {

constexpr uint32_t kCpuHz = 16000000UL;
constexpr uint32_t kTickHz = 1000;
constexpr uint32_t kBaud = 1000000UL;
// Windows between a control tick and the window it plans (see above): a tick that ends before
// tick t + kPlanAhead begins is in time; later, or a tick not run at all, is an overrun.
constexpr uint8_t kPlanAhead = wrist::kStepPlanAhead;
constexpr wrist::StepperTiming kStepTiming = wrist::make_timing(kCpuHz, kTickHz);
static_assert(kStepTiming.window == 16000, "one control tick = 16,000 timer ticks");
static_assert(kStepTiming.step_high >= wrist::ns_to_ticks_ceil(wrist::dm542::kStepHighMinNs, kCpuHz),
              "DM542: STEP high >= 2.5 us");
static_assert(kStepTiming.dir_setup >= wrist::ns_to_ticks_ceil(wrist::dm542::kDirSetupMinNs, kCpuHz),
              "DM542: DIR setup >= 5 us");

// ---- USART0: interrupt-driven; RX into a 256-byte ring, TX in place from the device's ring ----
void uart_init();
bool uart_read(uint8_t* byte);             // false when nothing is waiting
bool uart_rx_pending();
// Bulk receive: the received bytes that are contiguous in the RX ring from its tail (*n of
// them, possibly fewer than are waiting); read them in place, then uart_rx_consume(count).
const uint8_t* uart_rx_span(uint8_t* n);
void uart_rx_consume(uint8_t n);
// Transmit: the UDRE interrupt sends ring[tail], ring[tail + 1], ... (8-bit indices, a 256-byte
// ring) up to the index last published, with no copy. uart_tx_attach(ring): the ring (tail and
// end at index 0), once, before sei(); uart_tx_tail(): the interrupt's index (the bytes before
// it are sent); uart_tx_publish(end): the bytes up to index end are ready (end only moves on,
// at most 255 ahead of the tail).
void uart_tx_attach(const uint8_t* ring);
uint8_t uart_tx_tail();
void uart_tx_publish(uint8_t end);
struct UartCounters {
  uint16_t rx_overflow;  // bytes lost: RX ring full
  uint16_t rx_errors;    // frame errors / data overruns seen by the USART
  uint16_t tx_dropped;   // (0: the device's ring counts its own drops)
};
UartCounters uart_counters();
uint16_t uart_take_rx_lost();              // bytes lost (ring full, USART overrun) since the last call

// ---- control tick ----
void tick_init();                      // configures Timer2 (started by timers_start())
extern volatile uint32_t g_ticks;      // (board.cpp: the tick interrupt's count)
// Ticks since the timers started (MCU time = ticks x 1 ms). Inline (always: -Os would call it):
// the main loop reads it a few times a pass.
__attribute__((always_inline)) inline uint32_t tick_count() {
  const uint8_t s = SREG;
  cli();
  const uint32_t t = g_ticks;
  SREG = s;
  return t;
}

// ---- steps ----
void steps_init();                     // pins, timers 1/3/4/5 (started by timers_start())
void timers_start();                   // starts the tick and the four step timers together
// The segment queue of each motor (steps.cpp's step interrupt takes the segments from it; the
// layout is known to that interrupt's assembly). Written by steps_push() inline: no call.
constexpr uint8_t kStepQueue = 4;  // segments per motor (power of two; kStepQueue - 1 usable)
struct StepSeg {
  uint16_t start;  // absolute timer count of the first rising edge
  uint16_t period;
  uint8_t count;
  int8_t dir;
  uint8_t pad[2];  // 8 bytes: the interrupt indexes the queue by a shift, not a multiply
};
struct StepQueue {
  StepSeg q[kStepQueue];
  volatile uint8_t head;  // main writes head; the interrupt (or main, interrupts off) tail
  volatile uint8_t tail;
  volatile uint8_t busy;  // the motor's compare interrupt is armed
  uint16_t full;          // segments dropped, queue full (main only)
};
extern StepQueue g_step_queue[kMotors];
void steps_start(uint8_t m);  // arms an idle motor on its next queued segment

// Queues one window's segment for motor m (its queue sq = g_step_queue[m]), count > 0 edges from
// the absolute count start. Returns false if the queue is full (the segment is dropped and counted).
// The fields apart, not a StepSegment: the caller's segment then stays in registers.
inline bool steps_push(StepQueue& sq, uint8_t m, uint16_t start, uint16_t period, uint8_t count, int8_t dir) {
  const uint8_t h = sq.head;
  const uint8_t next = static_cast<uint8_t>((h + 1u) & (kStepQueue - 1u));
  if (next == sq.tail) {
    sq.full = static_cast<uint16_t>(sq.full + 1u);
    return false;
  }
  StepSeg& q = sq.q[h];
  q.start = start;
  q.period = period;
  q.count = count;
  q.dir = dir;
  __asm__ volatile("" ::: "memory");  // the segment is complete before the interrupt may take it
  sq.head = next;
  if (!sq.busy) steps_start(m);
  return true;
}
// Queues one window's segment for motor m; `window_origin` is the window's start count.
inline bool steps_push(uint8_t m, const wrist::StepSegment& s, uint16_t window_origin) {
  if (s.count == 0) return true;  // nothing to queue
  return steps_push(g_step_queue[m], m, static_cast<uint16_t>(window_origin + s.first), s.period, s.count, s.dir);
}
bool steps_busy(uint8_t m);            // an edge is scheduled
void steps_enable(uint8_t m, bool on); // DM542 ENABLE
struct StepCounters {
  uint16_t late_rise;    // rising edges that could not be placed at their planned count
  uint16_t late_fall;    // falling edges placed late (pulse longer than step_high)
  uint16_t queue_full;   // segments dropped
};
StepCounters steps_counters(uint8_t m);
uint16_t window_origin(uint16_t tick);  // start count of the window planned at `tick`

// ---- EEPROM: 4 KiB, the device's ParamStorage (params_store.h lays out the block) ----
constexpr uint16_t kEepromSize = 4096;

// ---- watchdog ----
void watchdog_start();  // 120 ms
inline void watchdog_kick() { wdt_reset(); }
uint8_t reset_cause();  // MCUSR at boot (bit 3 WDRF: the watchdog fired)

}  // namespace board

#endif  // WRIST_AVR_BOARD_H
