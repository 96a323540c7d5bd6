// main() of the ATmega2560 image.
//
// Until the command layer exists this runs a self-contained demo: every valid frame received
// (frame.h decoder, one byte at a time) is sent back unchanged (loopback), and the step
// pattern selected on PK0..PK5 (demo.h) runs through the real planner and step timers.
// Integration point for the core: control_tick() below, once per 1 ms tick.
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "board.h"
#include "demo.h"
#include "frame.h"
#include "stepper.h"
#include "trace.h"

namespace {

wrist::StepPlanner g_planner[board::kMotors];
wrist::FrameParser g_parser(wrist::proto::Accept::kBoth);

uint8_t g_pattern;      // running demo pattern (0: none)
uint8_t g_level;
uint32_t g_pattern_t;   // ticks since the pattern started
int32_t g_target[board::kMotors];
wrist::StepperLimits g_limits = demo::limits(0, 0);

uint8_t read_demo_select() {
  return static_cast<uint8_t>(~WRIST_DEMO_PIN & (board::kDemoPatternMask | board::kDemoLevelMask));
}

// One control tick: choose targets, plan the next window of every motor, queue it.
void control_tick(uint16_t tick) {
  const uint8_t sel = read_demo_select();
  const uint8_t pattern = sel & board::kDemoPatternMask;
  const uint8_t level = static_cast<uint8_t>((sel & board::kDemoLevelMask) >> board::kDemoLevelShift);
  if (pattern != g_pattern || level != g_level) {
    g_pattern = pattern;
    g_level = level;
    g_pattern_t = 0;
    g_limits = demo::limits(pattern, level);
    for (uint8_t m = 0; m < board::kMotors; ++m) board::steps_enable(m, pattern != 0);
  }
  if (g_pattern) demo::targets(g_pattern, g_level, g_pattern_t++, g_target);

  trace::mark(trace::kPlanBegin);
  const uint16_t origin = board::window_origin(tick);
  for (uint8_t m = 0; m < board::kMotors; ++m) {
    const wrist::StepSegment s = g_planner[m].plan(g_target[m], g_limits, board::kStepTiming);
    board::steps_push(m, s, origin);
  }
  trace::mark(trace::kPlanEnd);
}

// Frame loopback: at most `budget` bytes per call so a tick is never kept waiting long.
void service_uart(uint8_t budget) {
  uint8_t b;
  while (budget-- && board::uart_read(&b)) {
    if (!g_parser.feed(b)) continue;
    uint8_t out[wrist::proto::kMaxWire];
    const uint8_t n = wrist::encode_frame(g_parser.id(), g_parser.seq(), g_parser.payload(),
                                          g_parser.payload_len(), out);
    if (n && board::uart_tx_free() >= n) board::uart_write_buf(out, n);
  }
}

}  // namespace

int main() {
  trace::mark(trace::kBoot, board::reset_cause());
  WRIST_DEMO_DDR = 0;
  WRIST_DEMO_PORT = 0xFF;  // pull-ups on the demo select inputs
  board::uart_init();
  board::steps_init();
  board::tick_init();
  board::watchdog_start();
  board::timers_start();
  sei();

  set_sleep_mode(SLEEP_MODE_IDLE);
  uint16_t last = board::tick_count();
  for (;;) {
    board::watchdog_kick();
    service_uart(32);
    const uint16_t now = board::tick_count();
    if (now != last) {
      const uint16_t missed = static_cast<uint16_t>(now - last - 1u);
      if (missed) trace::mark(trace::kOverrun, missed);
      last = now;
      trace::mark(trace::kTickBegin);
      control_tick(now);
      trace::mark(trace::kTickEnd);
      continue;
    }
    // Nothing to do: idle until the next interrupt (tick, byte, step edge).
    cli();
    if (board::tick_count() == last && !board::uart_rx_pending()) {
      sleep_enable();
      sei();
      sleep_cpu();
      sleep_disable();
    }
    sei();
  }
}
