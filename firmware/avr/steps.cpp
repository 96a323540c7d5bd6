// STEP/DIR generation with the output-compare units of timers 1, 3, 4, 5 (see board.h).
//
// Each motor's timer runs free at clk/1; channel A is in toggle mode while the motor has
// edges to emit and disconnected when idle (the pin then reads the PORT bit: low). The
// compare interrupt after an edge reads the STEP pin to know which edge it was:
//   pin high (rising edge done): count the step, load the falling edge at rise + step_high;
//   pin low (falling edge done): load the next rising edge from the current segment or the
//   next queued one, writing DIR first if the direction changes.
// An edge whose count has already passed when it is loaded (checked after the write, with
// the compare flag, so an edge that matched in between is not mistaken for a miss) is moved
// to "now + kLead" and counted late; the harness measures every edge against its plan.
#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "trace.h"

namespace {

constexpr uint16_t kLead = 24;                         // ticks from "now" for a forced edge
constexpr uint16_t kStepHigh = board::kStepTiming.step_high;
constexpr uint16_t kDirMin = 96;                       // DIR write -> rising edge, ticks (6 us)
constexpr uint8_t kQueue = 4;                          // segments per motor (power of two)

struct Seg {
  uint16_t start;  // absolute timer count of the first rising edge
  uint16_t period;
  uint8_t count;
  int8_t dir;
  uint8_t pad[2];  // 8 bytes: the queue is indexed by a shift, not a multiply
};
static_assert(sizeof(Seg) == 8, "Seg is 8 bytes");

struct Motor {
  uint16_t rise;           // count of the current/next rising edge
  uint16_t period;
  uint8_t left;            // rising edges left in the current segment after `rise`
  int8_t dir;              // DIR pin state: +1 / -1
  volatile uint8_t busy;   // compare interrupt armed
  int32_t position;        // steps queued (main only; the ISR does not count)
  volatile uint16_t late_rise, late_fall, queue_full;
  Seg q[kQueue];
  volatile uint8_t head, tail;  // main writes head, ISR (or main, interrupts off) reads tail
};

Motor g_motor[board::kMotors];

template <uint8_t M>
__attribute__((always_inline)) inline void write_dir(int8_t dir) {
  const bool high = (dir > 0) == board::kDirPositiveHigh;
  if (high)
    WRIST_DIR_PORT |= _BV(board::dir_bit(M));
  else
    WRIST_DIR_PORT &= static_cast<uint8_t>(~_BV(board::dir_bit(M)));
}

// Loads `at` into OCRnA; returns the count actually loaded (later if `at` had passed).
template <uint8_t M, uint8_t kLateCode>
__attribute__((always_inline)) inline uint16_t load(uint16_t at, volatile uint16_t& late) {
  using T = board::StepTimer<M>;
  T::ocr() = at;
  if (static_cast<int16_t>(T::tcnt() - at) >= 0 && !(T::tifr() & T::kOcf)) {
    at = static_cast<uint16_t>(T::tcnt() + kLead);
    T::ocr() = at;
    late = static_cast<uint16_t>(late + 1u);
    trace::mark_isr(static_cast<uint8_t>(kLateCode | M), at);
  }
  return at;
}

// Takes the next segment into the motor's state; false when the queue is empty.
template <uint8_t M>
__attribute__((always_inline)) inline bool next_segment(Motor& m) {
  const uint8_t t = m.tail;
  if (t == m.head) return false;
  const Seg& s = m.q[t];
  uint16_t at = s.start;
  m.period = s.period;
  m.left = static_cast<uint8_t>(s.count - 1u);
  if (s.dir != m.dir) {
    m.dir = s.dir;
    write_dir<M>(s.dir);
    using T = board::StepTimer<M>;
    const uint16_t now = T::tcnt();
    if (static_cast<int16_t>(at - now) < static_cast<int16_t>(kDirMin)) at = static_cast<uint16_t>(now + kDirMin);
  }
  m.rise = at;
  m.tail = static_cast<uint8_t>((t + 1u) & (kQueue - 1u));
  return true;
}

template <uint8_t M>
__attribute__((always_inline)) inline void on_compare() {
  using T = board::StepTimer<M>;
  Motor& m = g_motor[M];
  if (T::pin() & T::kPinBit) {  // rising edge done: load the falling edge
    load<M, trace::kLateFall>(static_cast<uint16_t>(m.rise + kStepHigh), m.late_fall);
    return;
  }
  if (m.left) {  // falling edge done: next rising edge
    m.left = static_cast<uint8_t>(m.left - 1u);
    m.rise = static_cast<uint16_t>(m.rise + m.period);
  } else if (!next_segment<M>(m)) {
    T::tccra() = static_cast<uint8_t>(T::tccra() & ~T::kComMask);  // idle: pin reads PORT (low)
    T::timsk() = static_cast<uint8_t>(T::timsk() & ~T::kOcie);
    m.busy = 0;
    return;
  }
  trace::mark_isr(static_cast<uint8_t>(trace::kPlanned | M), m.rise);
  m.rise = load<M, trace::kLate>(m.rise, m.late_rise);
}

// Starts an idle motor on its next queued segment (interrupts off).
template <uint8_t M>
void arm() {
  using T = board::StepTimer<M>;
  Motor& m = g_motor[M];
  if (m.busy || !next_segment<M>(m)) return;
  T::tccra() = static_cast<uint8_t>((T::tccra() & ~T::kComMask) | T::kComToggle);
  T::tifr() = T::kOcf;  // a stale match flag from the idle time
  trace::mark_isr(static_cast<uint8_t>(trace::kPlanned | M), m.rise);
  m.rise = load<M, trace::kLate>(m.rise, m.late_rise);
  T::timsk() = static_cast<uint8_t>(T::timsk() | T::kOcie);
  m.busy = 1;
}

template <uint8_t M>
void init_motor() {
  using T = board::StepTimer<M>;
  T::tccrb() = 0;
  T::tccra() = 0;  // normal mode, output compare disconnected
  T::timsk() = 0;
  T::ocr() = 0;
  T::tcnt() = 0;
  T::ddr() = static_cast<uint8_t>(T::ddr() | T::kPinBit);
  Motor& m = g_motor[M];
  m.dir = 1;
  write_dir<M>(1);
}

}  // namespace

ISR(TIMER1_COMPA_vect) { on_compare<0>(); }
ISR(TIMER3_COMPA_vect) { on_compare<1>(); }
ISR(TIMER4_COMPA_vect) { on_compare<2>(); }
ISR(TIMER5_COMPA_vect) { on_compare<3>(); }

namespace board {

void steps_init() {
  // STEP pins low before they become outputs (the PORT bit is what an idle pin shows).
  PORTB &= static_cast<uint8_t>(~_BV(5));
  PORTE &= static_cast<uint8_t>(~_BV(3));
  PORTH &= static_cast<uint8_t>(~_BV(3));
  PORTL &= static_cast<uint8_t>(~_BV(3));
  // DIR outputs, ENABLE outputs with every driver off.
  uint8_t off = 0;
  for (uint8_t m = 0; m < kMotors; ++m)
    if (!kEnableActiveHigh) off = static_cast<uint8_t>(off | _BV(enable_bit(m)));
  WRIST_DIR_PORT = off;
  WRIST_DIR_DDR = 0xFF;
  init_motor<0>();
  init_motor<1>();
  init_motor<2>();
  init_motor<3>();
}

void timers_start() {
  const uint8_t s = SREG;
  cli();
  // Halt the prescalers, start every timer, release them together (same count, same cycle).
  GTCCR = _BV(TSM) | _BV(PSRASY) | _BV(PSRSYNC);
  TCNT2 = 0;
  TCNT1 = 0;
  TCNT3 = 0;
  TCNT4 = 0;
  TCNT5 = 0;
  TCCR2B = _BV(CS22);  // clk/64
  TCCR1B = _BV(CS10);  // clk/1
  TCCR3B = _BV(CS30);
  TCCR4B = _BV(CS40);
  TCCR5B = _BV(CS50);
  GTCCR = 0;
  SREG = s;
}

uint16_t window_origin(uint16_t tick) {
  return static_cast<uint16_t>(static_cast<uint16_t>(tick + 1u) * kStepTiming.window);
}

bool steps_queue(uint8_t m, const wrist::StepSegment& s, uint16_t origin) {
  if (m >= kMotors || s.count == 0) return true;
  Motor& mo = g_motor[m];
  const uint8_t h = mo.head;
  const uint8_t n = static_cast<uint8_t>((h + 1u) & (kQueue - 1u));
  if (n == mo.tail) {
    mo.queue_full = static_cast<uint16_t>(mo.queue_full + 1u);
    return false;
  }
  mo.q[h] = Seg{static_cast<uint16_t>(origin + s.first), s.period, s.count, s.dir, {0, 0}};
  mo.head = n;
  mo.position += s.dir > 0 ? static_cast<int32_t>(s.count) : -static_cast<int32_t>(s.count);
  if (!mo.busy) {
    const uint8_t sreg = SREG;
    cli();
    switch (m) {
      case 0: arm<0>(); break;
      case 1: arm<1>(); break;
      case 2: arm<2>(); break;
      default: arm<3>(); break;
    }
    SREG = sreg;
  }
  return true;
}

int32_t steps_position(uint8_t m) { return g_motor[m].position; }

bool steps_busy(uint8_t m) { return g_motor[m].busy != 0; }

void steps_enable(uint8_t m, bool on) {
  const bool high = on == kEnableActiveHigh;
  const uint8_t bit = _BV(enable_bit(m));
  const uint8_t s = SREG;
  cli();
  if (high)
    WRIST_DIR_PORT |= bit;
  else
    WRIST_DIR_PORT &= static_cast<uint8_t>(~bit);
  SREG = s;
}

StepCounters steps_counters(uint8_t m) {
  const uint8_t s = SREG;
  cli();
  const StepCounters c{g_motor[m].late_rise, g_motor[m].late_fall, g_motor[m].queue_full};
  SREG = s;
  return c;
}

}  // namespace board
