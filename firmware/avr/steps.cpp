// STEP/DIR generation with the output-compare units of timers 1, 3, 4, 5 (see board.h).
//
// Each motor's timer runs free at clk/1; channel A is in toggle mode while the motor has
// edges to emit and disconnected when idle (the pin then reads the PORT bit: low). Both
// edges of a pulse are placed by the compare unit (exact cycles); one interrupt per step:
// the compare interrupt of a rising edge loads the falling edge kPulse ticks after it, works
// out the next rising edge (the current segment or the next queued one) meanwhile, waits
// for the falling edge's compare flag (a few cycles: the pulse is 3 us), writes DIR if the
// direction changes (then at least kDirMin before the next rising edge), and loads the
// next rising edge. An edge whose count has already passed when it is loaded (checked
// after the write, with the compare flag, so an edge that matched in between is not
// mistaken for a miss) is moved to "now + lead" and counted late; the harness measures
// every edge against its plan.
#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"
#include "trace.h"

namespace {

constexpr uint16_t kLead = 24;                         // ticks from "now" for a forced edge
constexpr uint16_t kFallLead = 16;                     // the same for a falling edge
// STEP high, placed by the compare unit: 3.5 us (DM542: >= 2.5 us). The planner's spacing
// (kStepTiming: step_high + step_low_min = 20 us) is longer, so a pulse (even a late one)
// always ends long before the next rising edge.
constexpr uint16_t kPulse = 56;
static_assert(kPulse >= wrist::ns_to_ticks_ceil(wrist::dm542::kStepHighMinNs, board::kCpuHz), "DM542: STEP high");
static_assert(kPulse + kFallLead + 160 < board::kStepTiming.step_high + board::kStepTiming.step_low_min,
              "a pulse and its interrupt end before the next rising edge");
// A count up to 12,288 ticks (0.77 ms) behind "now" is in the past (late); anything else is
// ahead (up to 3.3 ms: a segment is queued up to kPlanAhead + 1 windows and a spill ahead).
constexpr uint16_t kLateWindow = 0x3000;
static_assert(0x10000UL - kLateWindow >= (board::kPlanAhead + 1UL) * board::kStepTiming.window +
                                             2UL * (board::kStepTiming.step_high + board::kStepTiming.dir_setup),
              "the furthest queued edge reads as ahead, not late");
constexpr uint16_t kDirMin = 96;                       // DIR write -> rising edge, ticks (6 us)
// simavr 1.6 misses a compare a few cycles after the timer wraps (its overflow handler runs
// after the instruction in progress, up to 5 cycles late, and drops a compare already due):
// the edge then comes a wrap (4 ms) late and the motor stays behind. Counts below kMinCount
// are moved to kMinCount: half a microsecond on the chip, where it does not matter. A falling
// edge needs none: the wrap before it passes inside its interrupt (interrupts off, no sleep),
// where simavr runs the overflow at most a cycle late and keeps a compare at any count
// (tests/native/step_wrap_check.cpp puts falls at counts 0..7).
constexpr uint16_t kMinCount = 8;
constexpr uint8_t kQueue = board::kStepQueue;          // segments per motor (power of two)

using Seg = board::StepSeg;
static_assert(sizeof(Seg) == 8, "Seg is 8 bytes");
static_assert(kQueue == board::kStepQueue, "one queue length");

struct Motor {
  uint16_t rise;           // count of the current/next rising edge
  uint16_t period;
  uint8_t left;            // rising edges left in the current segment after `rise`
  int8_t dir;              // DIR pin state: +1 / -1
  volatile uint16_t late_rise, late_fall;
};

Motor g_motor[board::kMotors];
using board::g_step_queue;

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
  if (at < kMinCount) at = kMinCount;  // (see kMinCount)
  T::ocr() = at;
  if (static_cast<uint16_t>(T::tcnt() - at) < kLateWindow && !(T::tifr() & T::kOcf)) {
    at = static_cast<uint16_t>(T::tcnt() + kLead);
    T::ocr() = at;
    late = static_cast<uint16_t>(late + 1u);
    trace::mark_isr(static_cast<uint8_t>(kLateCode | M), at);
  }
  return at;
}

// Takes the next segment into the motor's state; false when the queue is empty. DIR is
// written by the caller (after the falling edge); returns the new direction in *dir_change.
template <uint8_t M>
__attribute__((always_inline)) inline bool next_segment(Motor& m, bool& dir_change) {
  board::StepQueue& sq = g_step_queue[M];
  const uint8_t t = sq.tail;
  if (t == sq.head) return false;
  const Seg& s = sq.q[t];
  m.rise = s.start;
  m.period = s.period;
  m.left = static_cast<uint8_t>(s.count - 1u);
  dir_change = s.dir != m.dir;
  m.dir = s.dir;
  sq.tail = static_cast<uint8_t>((t + 1u) & (kQueue - 1u));
  return true;
}

// DIR for the next rising edge at `at` (after the falling edge): at least kDirMin later.
template <uint8_t M>
__attribute__((always_inline)) inline uint16_t apply_dir(const Motor& m, uint16_t at) {
  write_dir<M>(m.dir);
  using T = board::StepTimer<M>;
  const uint16_t now = T::tcnt();
  const uint16_t earliest = static_cast<uint16_t>(now + kDirMin);
  if (static_cast<uint16_t>(earliest - at) < kLateWindow) at = earliest;
  return at;
}

// The compare interrupt of a rising edge (the compare unit has just raised STEP at m.rise),
// in assembly: five registers saved (r24-r27, SREG), about 100 cycles a step, 145 with a
// segment switch and a DIR change (avr-gcc 5.4 saves 13 registers and needs 170).
//   1. falling edge at max(rise + kPulse, now + kFallLead) (now + kFallLead: this interrupt
//      came late; the OCR write follows the TCNT read within 10 cycles, so it cannot pass);
//   2. next rising edge: rise + period in the segment, else the next queued segment (new
//      period, count, DIR; none: idle after the fall);
//   3. wait for the falling edge's compare flag, clear it; DIR if it changes (then at least
//      kDirMin before the rising edge); a count below kMinCount becomes kMinCount (simavr
//      1.6 misses a compare just after the wrap); trace the planned edge, load it; if its count has
//      passed meanwhile (and it did not match), move it to now + kLead and count it late.
// Motor layout offsets come in as operands (addresses of the fields of g_motor[M]).
// Literal in the assembly (the operand count is limited): keep in step with the constants.
static_assert(kPulse == 56 && kFallLead == 16 && kLead == 24 && kDirMin == 96 && kMinCount == 8,
              "literals in the ISR assembly");
static_assert(_SFR_IO_ADDR(GPIOR0) == 0x1e && _SFR_IO_ADDR(GPIOR1) == 0x2a && _SFR_IO_ADDR(GPIOR2) == 0x2b,
              "GPIOR I/O addresses in the ISR assembly");
static_assert(board::kDirPositiveHigh, "the assembly writes DIR high for +1");
static_assert(kLateWindow == 0x3000, "the assembly tests the high byte against 0x30");
static_assert(kQueue == 4 && sizeof(Seg) == 8, "the assembly indexes the queue by << 3, & 3");

#define WRIST_STEP_ISR(M, N)                                                                          \
  ISR(TIMER##N##_COMPA_vect, ISR_NAKED) {                                                             \
    __asm__ volatile(                                                                                 \
        "push r24\n\t"                                                                                \
        "in   r24, __SREG__\n\t"                                                                      \
        "push r24\n\t"                                                                                \
        "push r25\n\t"                                                                                \
        "push r26\n\t"                                                                                \
        "push r27\n\t"                                                                                \
        /* 1. falling edge at max(rise + 56, now + 16): rise stays in r25:r24 */                      \
        "lds  r24, %[rise]\n\t"                                                                       \
        "lds  r25, %[rise]+1\n\t"                                                                     \
        "lds  r26, %[tcntl]\n\t"                                                                      \
        "lds  r27, %[tcnth]\n\t"                                                                      \
        "sbiw r26, 40\n\t"                                                                            \
        "cp   r24, r26\n\t"                                                                           \
        "cpc  r25, r27\n\t"                                                                           \
        "brmi 1f\n\t"                                                                                 \
        "movw r26, r24\n\t"                                                                           \
        "1:\n\t"                                                                                      \
        "adiw r26, 56\n\t"                                                                            \
        "sts  %[ocrh], r27\n\t"                                                                       \
        "sts  %[ocrl], r26\n\t"                                                                       \
        /* 2. next rising edge: rise + period in the segment (falls through to 4.) */                 \
        "lds  r26, %[left]\n\t"                                                                       \
        "subi r26, 1\n\t"                                                                             \
        "brcc 11f\n\t"                                                                                \
        "rjmp 2f\n\t"                                                                                 \
        "11:\n\t"                                                                                     \
        "sts  %[left], r26\n\t"                                                                       \
        "lds  r26, %[period]\n\t"                                                                     \
        "lds  r27, %[period]+1\n\t"                                                                   \
        "add  r24, r26\n\t"                                                                           \
        "adc  r25, r27\n\t"                                                                           \
        /* 3. wait for the fall */                                                                    \
        "3:\n\t"                                                                                      \
        "sbis %[tifr], %[ocfbit]\n\t"                                                                 \
        "rjmp 3b\n\t"                                                                                 \
        "ldi  r26, %[ocfmask]\n\t"                                                                    \
        "out  %[tifr], r26\n\t"                                                                       \
        "4:\n\t"                                                                                      \
        "tst  r25\n\t"                                                                                \
        "brne 12f\n\t"                                                                                \
        "cpi  r24, 8\n\t"                                                                             \
        "brsh 12f\n\t"                                                                                \
        "ldi  r24, 8\n\t"                                                                             \
        "12:\n\t"                                                                                     \
        "out  0x2b, r25\n\t"                                                                        \
        "out  0x2a, r24\n\t"                                                                        \
        "ldi  r26, %[planned]\n\t"                                                                    \
        "out  0x1e, r26\n\t"                                                                        \
        "sts  %[ocrh], r25\n\t"                                                                       \
        "sts  %[ocrl], r24\n\t"                                                                       \
        "lds  r26, %[tcntl]\n\t"                                                                      \
        "lds  r27, %[tcnth]\n\t"                                                                      \
        "sub  r26, r24\n\t"                                                                           \
        "sbc  r27, r25\n\t"                                                                           \
        "cpi  r27, 0x30\n\t"                                                                          \
        "brsh 7f\n\t"                                                                                 \
        "sbic %[tifr], %[ocfbit]\n\t"                                                                 \
        "rjmp 7f\n\t"                                                                                 \
        "lds  r24, %[tcntl]\n\t"                                                                      \
        "lds  r25, %[tcnth]\n\t"                                                                      \
        "adiw r24, 24\n\t"                                                                       \
        "sts  %[ocrh], r25\n\t"                                                                       \
        "sts  %[ocrl], r24\n\t"                                                                       \
        "lds  r26, %[lrise]\n\t"                                                                      \
        "lds  r27, %[lrise]+1\n\t"                                                                    \
        "adiw r26, 1\n\t"                                                                             \
        "sts  %[lrise]+1, r27\n\t"                                                                    \
        "sts  %[lrise], r26\n\t"                                                                      \
        "out  0x2b, r25\n\t"                                                                        \
        "out  0x2a, r24\n\t"                                                                        \
        "ldi  r26, %[late]\n\t"                                                                       \
        "out  0x1e, r26\n\t"                                                                        \
        "7:\n\t"                                                                                      \
        "sts  %[rise]+1, r25\n\t"                                                                     \
        "sts  %[rise], r24\n\t"                                                                       \
        "8:\n\t"                                                                                      \
        "pop  r27\n\t"                                                                                \
        "pop  r26\n\t"                                                                                \
        "pop  r25\n\t"                                                                                \
        "pop  r24\n\t"                                                                                \
        "out  __SREG__, r24\n\t"                                                                      \
        "pop  r24\n\t"                                                                                \
        "reti\n\t"                                                                                    \
        /* 2b. segment switch */                                                                      \
        "2:\n\t"                                                                                      \
        "lds  r26, %[tail]\n\t"                                                                       \
        "lds  r25, %[head]\n\t"                                                                       \
        "cp   r26, r25\n\t"                                                                           \
        "breq 9f\n\t"                                                                                 \
        "mov  r25, r26\n\t"                                                                           \
        "inc  r25\n\t"                                                                                \
        "andi r25, 3\n\t"                                                                             \
        "sts  %[tail], r25\n\t"                                                                       \
        "lsl  r26\n\t"                                                                                \
        "lsl  r26\n\t"                                                                                \
        "lsl  r26\n\t"                                                                                \
        /* X = &q[t].period: period, count, dir first (r24, r25 free), then back to start */          \
        "clr  r27\n\t"                                                                                \
        "subi r26, lo8(-(%[q]+2))\n\t"                                                                \
        "sbci r27, hi8(-(%[q]+2))\n\t"                                                                \
        "ld   r24, X+\n\t"                                                                            \
        "ld   r25, X+\n\t"                                                                            \
        "sts  %[period], r24\n\t"                                                                     \
        "sts  %[period]+1, r25\n\t"                                                                   \
        "ld   r24, X+\n\t"                                                                            \
        "dec  r24\n\t"                                                                                \
        "sts  %[left], r24\n\t"                                                                       \
        "ld   r25, X\n\t"                                                                             \
        "lds  r24, %[dir]\n\t"                                                                        \
        "sts  %[dir], r25\n\t"                                                                        \
        "clt\n\t"                                                                                     \
        "cpse r24, r25\n\t"                                                                           \
        "set\n\t"                                                                                     \
        "sbiw r26, 5\n\t"                                                                             \
        "ld   r24, X+\n\t"                                                                            \
        "ld   r25, X\n\t"                                                                             \
        /* 3b. wait for the fall; DIR if it changes (then at least 96 ticks before the rise) */       \
        "13:\n\t"                                                                                     \
        "sbis %[tifr], %[ocfbit]\n\t"                                                                 \
        "rjmp 13b\n\t"                                                                                \
        "ldi  r26, %[ocfmask]\n\t"                                                                    \
        "out  %[tifr], r26\n\t"                                                                       \
        "brtc 15f\n\t"                                                                                \
        "lds  r26, %[dir]\n\t"                                                                        \
        "sbrc r26, 7\n\t"                                                                             \
        "rjmp 5f\n\t"                                                                                 \
        "sbi  %[dirport], %[dirbit]\n\t"                                                              \
        "rjmp 6f\n\t"                                                                                 \
        "5:\n\t"                                                                                      \
        "cbi  %[dirport], %[dirbit]\n\t"                                                              \
        "6:\n\t"                                                                                      \
        "lds  r26, %[tcntl]\n\t"                                                                      \
        "lds  r27, %[tcnth]\n\t"                                                                      \
        "subi r26, lo8(-(96))\n\t"                                                                   \
        "sbci r27, hi8(-(96))\n\t"                                                                   \
        "sub  r26, r24\n\t"                                                                           \
        "sbc  r27, r25\n\t"                                                                           \
        "cpi  r27, 0x30\n\t"                                                                          \
        "brsh 15f\n\t"                                                                                \
        "add  r24, r26\n\t"                                                                           \
        "adc  r25, r27\n\t"                                                                           \
        "15:\n\t"                                                                                     \
        "rjmp 4b\n\t"                                                                                 \
        /* 2c. queue empty: idle after the fall (the pin then reads PORT: low) */                     \
        "9:\n\t"                                                                                      \
        "sbis %[tifr], %[ocfbit]\n\t"                                                                 \
        "rjmp 9b\n\t"                                                                                 \
        "ldi  r26, %[ocfmask]\n\t"                                                                    \
        "out  %[tifr], r26\n\t"                                                                       \
        "lds  r26, %[tccra]\n\t"                                                                      \
        "andi r26, %[comkeep]\n\t"                                                                    \
        "sts  %[tccra], r26\n\t"                                                                      \
        "lds  r26, %[timsk]\n\t"                                                                      \
        "andi r26, %[ociekeep]\n\t"                                                                   \
        "sts  %[timsk], r26\n\t"                                                                      \
        "clr  r26\n\t"                                                                                \
        "sts  %[busy], r26\n\t"                                                                       \
        "rjmp 8b\n\t"                                                                                 \
        ::[rise] "i"(&g_motor[M].rise), [period] "i"(&g_motor[M].period), [left] "i"(&g_motor[M].left), \
        [dir] "i"(&g_motor[M].dir), [busy] "i"(&g_step_queue[M].busy), [lrise] "i"(&g_motor[M].late_rise),  \
        [q] "i"(&g_step_queue[M].q[0]), [head] "i"(&g_step_queue[M].head), [tail] "i"(&g_step_queue[M].tail),         \
        [tcntl] "n"(_SFR_MEM_ADDR(TCNT##N##L)), [tcnth] "n"(_SFR_MEM_ADDR(TCNT##N##H)),                 \
        [ocrl] "n"(_SFR_MEM_ADDR(OCR##N##AL)), [ocrh] "n"(_SFR_MEM_ADDR(OCR##N##AH)),                   \
        [tccra] "n"(_SFR_MEM_ADDR(TCCR##N##A)), [timsk] "n"(_SFR_MEM_ADDR(TIMSK##N)),                   \
        [tifr] "I"(_SFR_IO_ADDR(TIFR##N)), [ocfbit] "I"(OCF##N##A), [ocfmask] "n"(_BV(OCF##N##A)),      \
        [comkeep] "n"(static_cast<uint8_t>(~(_BV(COM##N##A0) | _BV(COM##N##A1)))),                      \
        [ociekeep] "n"(static_cast<uint8_t>(~_BV(OCIE##N##A))),                                         \
        [dirport] "I"(_SFR_IO_ADDR(WRIST_DIR_PORT)), [dirbit] "I"(board::dir_bit(M)),                    \
        [planned] "n"(trace::kPlanned | M), [late] "n"(trace::kLate | M));                              \
  }

// Starts an idle motor on its next queued segment (interrupts off).
template <uint8_t M>
void arm() {
  using T = board::StepTimer<M>;
  Motor& m = g_motor[M];
  bool dir_change = false;
  if (g_step_queue[M].busy || !next_segment<M>(m, dir_change)) return;
  if (dir_change) m.rise = apply_dir<M>(m, m.rise);
  // The comparator off its old count before the pin is connected: an idle compare unit still
  // matches its last value (the last falling edge) once a wrap, and a match between connecting
  // the toggle mode and loading the new edge would raise STEP at once (an early step; or, its
  // flag cleared below, no interrupt: STEP left high, every later pulse inverted) and run the
  // interrupt with its falling edge after the new edge, up to 3 ms with interrupts off (ticks
  // lost, a tick overrun). The chip's compare unit matches whether its pin is connected or not:
  // the race is the chip's as much as simavr's. (A match at the new count from here to the
  // load below, the pin not yet connected, only sets the flag: cleared, the load finds the
  // count passed and moves the edge, counted late.)
  T::ocr() = m.rise;
  T::tccra() = static_cast<uint8_t>((T::tccra() & ~T::kComMask) | T::kComToggle);
  T::tifr() = T::kOcf;  // a stale match flag from the idle time
  // Unmask before loading (interrupts are off here): simavr 1.6 does not raise a compare
  // interrupt whose flag was set while it was masked (the chip would).
  T::timsk() = static_cast<uint8_t>(T::timsk() | T::kOcie);
  trace::mark_isr(static_cast<uint8_t>(trace::kPlanned | M), m.rise);
  m.rise = load<M, trace::kLate>(m.rise, m.late_rise);
  g_step_queue[M].busy = 1;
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

WRIST_STEP_ISR(0, 1)
WRIST_STEP_ISR(1, 3)
WRIST_STEP_ISR(2, 4)
WRIST_STEP_ISR(3, 5)
#undef WRIST_STEP_ISR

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
  return static_cast<uint16_t>(static_cast<uint16_t>(tick + kPlanAhead) * kStepTiming.window);
}

StepQueue g_step_queue[kMotors];

void steps_start(uint8_t m) {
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

bool steps_busy(uint8_t m) { return g_step_queue[m].busy != 0; }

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
  const StepCounters c{g_motor[m].late_rise, g_motor[m].late_fall, g_step_queue[m].full};
  SREG = s;
  return c;
}

}  // namespace board
