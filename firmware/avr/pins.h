// The one pin map of the board: Arduino Mega 2560 (ATmega2560, 16 MHz) driving four DM542
// stepper drivers. Wire the DM542s common-cathode: PUL-, DIR-, ENA- to GND; PUL+, DIR+, ENA+
// to the pins below (5 V logic, no series resistor needed on the DM542's 5 V inputs).
//
//  motor (paper)  STEP (timer output compare)   DIR                ENABLE (high = driver off)
//  M1  index 0    OC1A  PB5  Arduino D11        PA0  Arduino D22   PA1  Arduino D23
//  M2  index 1    OC3A  PE3  Arduino D5         PA2  Arduino D24   PA3  Arduino D25
//  M3  index 2    OC4A  PH3  Arduino D6         PA4  Arduino D26   PA5  Arduino D27
//  M4  index 3    OC5A  PL3  Arduino D46        PA6  Arduino D28   PA7  Arduino D29
//
//  USART0  RXD0 PE0 D0, TXD0 PE1 D1 (the Mega's USB serial, 1,000,000 baud, U2X)
//  demo    PK0..PK2 (A8..A10): demo pattern number, active low with pull-ups (0 = none)
//          PK3..PK5 (A11..A13): speed level of pattern 2, active low (0 = slowest)
//          PK6 (A14): bench only, grounded = tick overruns are not reported to the device
//
// Why these pins: each STEP pin is the channel-A output compare pin of its own 16-bit timer
// (1, 3, 4, 5), so every STEP edge is placed by hardware on the exact timer tick planned,
// whatever interrupt is running; one timer per motor also keeps the motors' compare units
// independent. DIR and ENABLE sit on PORTA, a low I/O port, so each write is one atomic
// sbi/cbi instruction. The DM542 latches DIR on the STEP edge: DIR changes only after a
// pulse's falling edge, at least 5 us (80 cycles) before the next rising edge.
#ifndef WRIST_AVR_PINS_H
#define WRIST_AVR_PINS_H

#include <avr/io.h>
#include <stdint.h>

namespace board {

constexpr uint8_t kMotors = 4;

// Arduino pin numbers, for documentation and the host's wiring check.
constexpr uint8_t kArduinoStep[kMotors] = {11, 5, 6, 46};
constexpr uint8_t kArduinoDir[kMotors] = {22, 24, 26, 28};
constexpr uint8_t kArduinoEnable[kMotors] = {23, 25, 27, 29};

// DIR and ENABLE: PORTA bits.
constexpr uint8_t dir_bit(uint8_t m) { return static_cast<uint8_t>(2 * m); }
constexpr uint8_t enable_bit(uint8_t m) { return static_cast<uint8_t>(2 * m + 1); }
constexpr bool kEnableActiveHigh = false;  // DM542 ENA+ high disables: "enabled" drives low
constexpr bool kDirPositiveHigh = true;    // DIR high = positive steps

#define WRIST_DIR_PORT PORTA
#define WRIST_DIR_DDR DDRA

// Demo selection inputs (PORTK).
#define WRIST_DEMO_PIN PINK
#define WRIST_DEMO_PORT PORTK
#define WRIST_DEMO_DDR DDRK
constexpr uint8_t kDemoPatternMask = 0x07;
constexpr uint8_t kDemoLevelShift = 3;
constexpr uint8_t kDemoLevelMask = 0x38;
constexpr uint8_t kBenchNoOverrunFault = 0x40;  // PK6 (A14): grounded = overruns not reported

// Per-motor STEP timer registers; M is the motor index.
template <uint8_t M> struct StepTimer;

#define WRIST_STEP_TIMER(M, N, PINREG, PINBIT, DDRREG)                                   \
  template <> struct StepTimer<M> {                                                     \
    static volatile uint16_t& ocr() { return OCR##N##A; }                               \
    static volatile uint16_t& tcnt() { return TCNT##N; }                                \
    static volatile uint8_t& tifr() { return TIFR##N; }                                 \
    static volatile uint8_t& timsk() { return TIMSK##N; }                               \
    static volatile uint8_t& tccra() { return TCCR##N##A; }                             \
    static volatile uint8_t& tccrb() { return TCCR##N##B; }                             \
    static volatile uint8_t& pin() { return PINREG; }                                   \
    static volatile uint8_t& ddr() { return DDRREG; }                                   \
    static constexpr uint8_t kOcf = _BV(OCF##N##A);                                     \
    static constexpr uint8_t kOcie = _BV(OCIE##N##A);                                   \
    static constexpr uint8_t kComToggle = _BV(COM##N##A0);                              \
    static constexpr uint8_t kComMask = _BV(COM##N##A0) | _BV(COM##N##A1);              \
    static constexpr uint8_t kPinBit = _BV(PINBIT);                                     \
  };

WRIST_STEP_TIMER(0, 1, PINB, 5, DDRB)
WRIST_STEP_TIMER(1, 3, PINE, 3, DDRE)
WRIST_STEP_TIMER(2, 4, PINH, 3, DDRH)
WRIST_STEP_TIMER(3, 5, PINL, 3, DDRL)

#undef WRIST_STEP_TIMER

}  // namespace board

#endif  // WRIST_AVR_PINS_H
