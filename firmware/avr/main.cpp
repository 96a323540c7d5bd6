// main() of the ATmega2560 image: the board layer around wrist::Device (firmware/core/device.h).
//
//   USART0 RX ring  -> dev.rx_bytes(p, n, now_us)      (in place, at most kRxBudget per pass)
//   dev.tx_ring()   -> USART0 UDRE interrupt            (in place: tx_sent_to / tx_ready_end)
//   every 1 ms:        dev.tick(now_us); dev.steps()[m] -> step planner m -> STEP timer m;
//                      dev.drivers_enabled() -> ENABLE of every DM542
//   EEPROM          =  the device's ParamStorage (parameter block at address 0)
//   MCU time        =  Timer2 ticks x 1000 us (the clock the host's targets and camera use)
//
// Step test pattern (for the step benchmarks, firmware/avr/demo.h): selected on PK0..PK2
// (grounded = on; the pins have pull-ups, so an unwired board runs the device only). While a
// pattern runs, the device still ticks (and its controller runs whenever it is armed), but the
// motors follow the pattern instead of dev.steps(). PK6 grounded (bench only): tick overruns
// are still traced but not reported to the device, so a controller slower than 1 kHz keeps
// running and can be measured.
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "board.h"
#include "demo.h"
#include "device.h"
#include "stepper.h"
#include "trace.h"

// The git commit and dirty flag the hello reports: platformio.ini's build_flags define them
// (firmware/avr/build_id.py); a build without them says 0, unknown.
#ifndef WRIST_BUILD_ID
#define WRIST_BUILD_ID 0
#endif
#ifndef WRIST_BUILD_FLAGS
#define WRIST_BUILD_FLAGS 0
#endif

namespace {

constexpr uint8_t kRxBudget = 32;  // bytes per main-loop pass (a frame is at most 64)
// Between back-to-back ticks: about one camera frame (FEEDBACK is 15 bytes on the wire), so that
// the estimator keeps its feedback while the loop catches up.
constexpr uint8_t kRxCatchUp = 16;

// Planner limits for the device's targets: above the actuation's own limits (params
// act_vmax 17 steps/ms, act_amax 1.7 steps/ms^2), so the planner follows them closely.
constexpr wrist::StepperLimits kDeviceLimits =
    wrist::make_limits(30000UL, 4000000UL, board::kTickHz, board::kStepTiming);

wrist::Device g_dev;
wrist::StepPlanner g_planner[board::kMotors];

uint8_t g_pattern;      // running step pattern (0: none, the device drives the motors)
uint8_t g_level;
uint16_t g_pattern_t;   // ticks since the pattern started, modulo demo::kRepeatMs
int32_t g_target[board::kMotors];
wrist::StepperLimits g_limits = kDeviceLimits;
bool g_limits_new = true;  // g_limits changed since the planners took them (they start with none)
bool g_enabled;

bool ee_read(void*, uint16_t addr, uint8_t* dst, uint16_t n) {
  if (static_cast<uint32_t>(addr) + n > board::kEepromSize) return false;
  eeprom_read_block(dst, reinterpret_cast<const void*>(addr), n);
  return true;
}

bool ee_write(void*, uint16_t addr, const uint8_t* src, uint16_t n) {
  if (static_cast<uint32_t>(addr) + n > board::kEepromSize) return false;
  // A byte write takes 3.4 ms on the chip: kick the watchdog per byte (a save stalls the loop).
  for (uint16_t i = 0; i < n; ++i) {
    board::watchdog_kick();
    eeprom_update_byte(reinterpret_cast<uint8_t*>(addr + i), src[i]);
  }
  return true;
}

uint8_t read_pattern_select() {
  return static_cast<uint8_t>(~WRIST_DEMO_PIN & (board::kDemoPatternMask | board::kDemoLevelMask));
}

void set_drivers(bool on) {
  if (on == g_enabled) return;
  g_enabled = on;
  for (uint8_t m = 0; m < board::kMotors; ++m) board::steps_enable(m, on);
}

// One control tick: the device (command layer, safety, controller), then the step plans.
// Returns true when the tick dropped a telemetry frame (behind: Device::tick).
bool control_tick(uint32_t tick, bool behind) {
  const uint32_t dropped = g_dev.tx_dropped();
  g_dev.tick(tick * 1000UL, behind);
  const bool skipped = g_dev.tx_dropped() != dropped;

  const uint8_t sel = read_pattern_select();
  const uint8_t pattern = sel & board::kDemoPatternMask;
  const uint8_t level = static_cast<uint8_t>((sel & board::kDemoLevelMask) >> board::kDemoLevelShift);
  if (pattern != g_pattern || level != g_level) {
    g_pattern = pattern;
    g_level = level;
    g_pattern_t = 0;
    g_limits = pattern ? demo::limits(pattern, level) : kDeviceLimits;
    g_limits_new = true;
  }
  if (g_pattern) {
    demo::targets(g_pattern, g_level, g_pattern_t, g_target);
    if (++g_pattern_t == demo::kRepeatMs) g_pattern_t = 0;
    set_drivers(true);
  } else {
    const int32_t* s = g_dev.steps();
    for (uint8_t m = 0; m < board::kMotors; ++m) g_target[m] = s[m];
    set_drivers(g_dev.drivers_enabled());
  }

  trace::mark(trace::kPlanBegin);
  // The planners take new limits once per change (all four share them), not once per call.
  if (g_limits_new) {
    g_limits_new = false;
    const uint32_t p1 = wrist::StepPlanner::period_at_k1(g_limits, board::kStepTiming);
    for (uint8_t m = 0; m < board::kMotors; ++m) g_planner[m].set_limits(g_limits, board::kStepTiming, p1);
  }
  const uint16_t origin = board::window_origin(static_cast<uint16_t>(tick));
  // (pointers walking the arrays, the segment's fields to the queue: fewer registers and copies)
  wrist::StepPlanner* p = g_planner;
  board::StepQueue* sq = board::g_step_queue;
  const int32_t* t = g_target;
  for (uint8_t m = 0; m < board::kMotors; ++m, ++p, ++sq, ++t) {
    const int32_t target = *t;
    if (p->at_rest_on(target)) {
      p->rest(target);
      continue;
    }
    const wrist::StepSegment s = p->plan_moving(target);
    if (s.count != 0) board::steps_push(*sq, m, static_cast<uint16_t>(origin + s.first), s.period, s.count, s.dir);
  }
  trace::mark(trace::kPlanEnd);
  return skipped;
}

void service_uart(uint32_t now_us, uint8_t budget) {
  // In place from the RX ring (two spans when it wraps), at most `budget` bytes a pass.
  for (uint8_t k = 0; k < 2 && budget; ++k) {
    uint8_t n;
    const uint8_t* p = board::uart_rx_span(&n);
    if (n == 0) break;
    if (n > budget) n = budget;
    g_dev.rx_bytes(p, n, now_us);
    board::uart_rx_consume(n);
    budget = static_cast<uint8_t>(budget - n);
  }
  const uint16_t lost = board::uart_take_rx_lost();
  if (lost) g_dev.note_rx_overrun(lost);
}

// The device's ring is sent in place by the UDRE interrupt: what it has sent is freed, what is
// ready (the telemetry encoded first) handed to it.
void service_tx() {
  g_dev.tx_sent_to(board::uart_tx_tail());
  board::uart_tx_publish(g_dev.tx_ready_end());
}

}  // namespace

int main() {
  trace::mark(trace::kBoot, board::reset_cause());
  WRIST_DEMO_DDR = 0;
  WRIST_DEMO_PORT = 0xFF;  // pull-ups on the pattern select inputs

  wrist::DeviceBoard b;
  b.storage.ctx = nullptr;
  b.storage.size = board::kEepromSize;
  b.storage.read = ee_read;
  b.storage.write = ee_write;
  b.mcu_clock_hz = board::kCpuHz;
  b.board = static_cast<uint8_t>(wrist::proto::Board::kAvrMega2560);
  b.build_id = WRIST_BUILD_ID;
  b.build_flags = WRIST_BUILD_FLAGS;
  b.params = nullptr;  // the generated defaults (tables_gen.h), overridden by the EEPROM block
  b.tables = nullptr;  // the generated tables, in flash
  b.actuation_delay = board::kPlanAhead;  // each tick's steps run kPlanAhead windows later
  g_dev.init(b);

  board::uart_init();
  board::uart_tx_attach(g_dev.tx_ring());
  board::steps_init();
  board::tick_init();
  board::watchdog_start();
  board::timers_start();
  trace::mark(trace::kTimersStarted);
  sei();

  set_sleep_mode(SLEEP_MODE_IDLE);
  uint32_t last = board::tick_count();
  bool behind = false;  // the last tick ended after the next one was due
  for (;;) {
    board::watchdog_kick();
    // A due tick first: a late tick catches up before the next frame is handled (the frames wait
    // in the RX ring; the TX interrupt sends from the device's ring meanwhile).
    const uint32_t now = board::tick_count();
    if (now != last) {
      // Ticks the loop did not see (the previous tick's work, or a save, ran past them).
      const uint32_t missed = now - last - 1u;
      last = now;
      trace::mark(trace::kTickBegin, static_cast<uint16_t>(now));
      // What the TX interrupt sent while the loop slept is free again before the tick queues
      // its telemetry (the wakes for sent bytes no longer pass through service_tx).
      g_dev.tx_sent_to(board::uart_tx_tail());
      const bool skipped = control_tick(now, behind);
      trace::mark(trace::kTickEnd);
      // Overrun: ticks were missed before this one (their windows have no plan), or this tick's
      // work ended after the window it planned began (board::kPlanAhead). Ending within the
      // next period is in time (traced as late, no fault).
      const uint32_t late = board::tick_count() - now;
      if (missed || late >= board::kPlanAhead) {
        trace::mark(trace::kOverrun, static_cast<uint16_t>(missed + (late >= board::kPlanAhead ? 1u : 0u)));
        if (WRIST_DEMO_PIN & board::kBenchNoOverrunFault) g_dev.note_tick_overrun();
      } else if (late) {
        trace::mark(trace::kTickLate);
      }
      behind = board::tick_count() != last;
      if (behind && skipped) service_uart(last * 1000UL, kRxCatchUp);
      continue;
    }
    // No tick due: the device's work ahead (the next target segment, one step a pass, with
    // interrupts enabled; an inline check while there is none) before the frames (the RX ring
    // holds sixteen camera frames): else a loaded loop leaves it to the tick, the longest ticks.
    if (g_dev.background_pending()) {
      g_dev.background();
      if (board::tick_count() != last) continue;
    }
    service_uart(last * 1000UL, kRxBudget);
    service_tx();
    if (board::tick_count() != last) continue;
    // Nothing to do: idle until a tick is due or a byte arrives. The other interrupts (a step
    // edge, a byte sent) leave the loop nothing to do: back to sleep at once, not a whole pass
    // (with a camera frame each tick and telemetry streaming, some twenty such wakes a ms).
    for (;;) {
      cli();
      if (board::tick_count() != last || board::uart_rx_pending()) break;
      sleep_enable();
      sei();
      sleep_cpu();
      sleep_disable();
    }
    sei();
  }
}
