// Step-timing planner: from a new target step position each control tick, plans the STEP
// edges of the next tick under speed and acceleration limits, in timer ticks, honouring the
// DM542's timing (STEP high >= 2.5 us, DIR set >= 5 us before a STEP edge).
//
// Portable C++14 (namespace wrist): no heap, no STL, no floating point, no <cmath>, no
// registers. Built by avr-g++ for the board and by g++ for tests/native_stepper.
//
// Model. Time is cut into windows of `window` timer ticks (one control tick, 16,000 ticks at
// 16 MHz and 1 kHz). Within a window the velocity is constant, so the window's steps are
// evenly spaced: the plan of one window is one StepSegment (first edge, period, count,
// direction). Between windows the velocity moves on a lattice v = k * a (a: the acceleration
// limit in steps per window^2, Q16), at most one lattice step per window: |dv| <= a always.
// On that lattice the braking distance B(k) = a k (k - 1) / 2 is kept incrementally (additions
// only, no square root, no division): accelerate if the target can still be reached at rest
// after accelerating, else cruise if it can after cruising, else brake. A remaining distance
// below one lattice step is crept in one window. No overshoot for a fixed target. A moving
// target is followed with its velocity fed forward (target difference between calls).
//
// Step times: with the window's displacement d (Q16 steps) the period is P = 65536 W / d.
// On the lattice (d = k a) it is floor(P1 / k) with P1 = floor(65536 W / a) (exactly, since
// floor(floor(x / a) / k) = floor(x / (a k))): P1 is divided once per limit change, and / k is
// a product by a reciprocal from a flash table (k <= 256, exact for a 16-bit P1); so is a creep
// of m <= 256 whole steps (floor(W / m)). Other displacements (fractional creeps, k > 256,
// a < W) use the exact 16-iteration division (asm on the AVR), only when d changes. Same
// results on both compilers, bit for bit.
// Edges: first = time of the first integer crossing, then every P. The first edge is pushed
// later if it would come closer to the previous window's last edge than step_high +
// step_low_min (same direction) or step_high + dir_setup (direction change); the segment then
// ends a little after its window (spill), which the next window absorbs.
// Per window the firmware's loop calls at_rest_on()/rest() or plan_moving() (the limits are
// set once per change, for all four planners: set_limits() with a shared period_at_k1());
// plan() does all of it for one planner, with the same results.
#ifndef WRIST_STEPPER_H
#define WRIST_STEPPER_H

#include <stdint.h>

namespace wrist {

// Control ticks between a tick and the step window it plans on the ATmega2560 (firmware/avr/
// board.h): a tick's motion runs kStepPlanAhead windows later, so that a tick may end anywhere
// within the next period. The native twin (wristctl vdev) mirrors it; the controller knows it
// (Controller::set_actuation_delay).
constexpr uint8_t kStepPlanAhead = 2;

// The DM542's input timing, from its datasheet.
namespace dm542 {
constexpr uint32_t kStepHighMinNs = 2500;  // STEP pulse width (high) at least 2.5 us
constexpr uint32_t kStepLowMinNs = 2500;   // and low at least 2.5 us between pulses
constexpr uint32_t kDirSetupMinNs = 5000;  // DIR stable at least 5 us before the STEP edge
}  // namespace dm542

constexpr uint32_t ns_to_ticks_ceil(uint32_t ns, uint32_t timer_hz) {
  return static_cast<uint32_t>((static_cast<uint64_t>(ns) * timer_hz + 999999999ull) / 1000000000ull);
}

// Timing of the emitted pulses, in timer ticks.
struct StepperTiming {
  uint16_t window;        // timer ticks per control tick
  uint16_t step_high;     // STEP high time the board emits
  uint16_t step_low_min;  // minimum STEP low time the planner leaves between pulses
  uint16_t dir_setup;     // time the planner leaves from a pulse's falling edge to the next
                          // rising edge when the direction changes (DIR is written there)
};

// Defaults for a timer_hz timer and a tick_hz control tick: STEP high 16 us (DM542: 2.5; the
// falling edge is loaded by the interrupt after the rising one, so the pulse must outlast that
// interrupt's latency with all four motors and the USART busy), low at least 4 us, and 40 us
// around a reversal (DM542: 5 us of DIR setup; the rest is slack for the interrupt that writes
// DIR after the falling edge). Top speed per motor: 1 / 20 us = 50,000 steps/s.
constexpr StepperTiming make_timing(uint32_t timer_hz, uint32_t tick_hz) {
  return StepperTiming{static_cast<uint16_t>(timer_hz / tick_hz),
                       static_cast<uint16_t>(ns_to_ticks_ceil(16000, timer_hz)),
                       static_cast<uint16_t>(ns_to_ticks_ceil(4000, timer_hz)),
                       static_cast<uint16_t>(ns_to_ticks_ceil(40000, timer_hz))};
}

// Limits in the planner's units; make them with make_limits().
struct StepperLimits {
  uint32_t a_q16;  // acceleration, steps per window^2, Q16 (>= 1): the velocity lattice step
  uint16_t k_max;  // top speed = k_max * a_q16 (Q16 steps per window)
};

// Limits from steps/s and steps/s^2. The top speed is also capped so that pulses keep the
// timing's spacing, and so that the braking distance stays below 16,384 steps (Q16 in 30 bits).
constexpr StepperLimits make_limits(uint32_t v_max_steps_s, uint32_t a_max_steps_s2, uint32_t tick_hz,
                                    const StepperTiming& t) {
  // (C++14 constexpr: locals and branches are fine.)
  uint64_t a = (static_cast<uint64_t>(a_max_steps_s2) << 16) / (static_cast<uint64_t>(tick_hz) * tick_hz);
  if (a < 1) a = 1;
  if (a > 0x3FFFFFFFull) a = 0x3FFFFFFFull;
  uint64_t v = (static_cast<uint64_t>(v_max_steps_s) << 16) / tick_hz;
  const uint64_t spacing = static_cast<uint64_t>(t.step_high) + t.step_low_min;
  const uint64_t v_spacing = (static_cast<uint64_t>(t.window) << 16) / (spacing ? spacing : 1);
  if (v > v_spacing) v = v_spacing;
  uint64_t k = v / a;
  if (k < 1) {  // top speed below one acceleration step: reach it in one window
    a = v > 0 ? v : 1;
    k = 1;
  }
  if (k > 0xFFFFu) k = 0xFFFFu;
  while (k > 1 && a * k * (k - 1) / 2 >= (1ull << 30)) --k;
  return StepperLimits{static_cast<uint32_t>(a), static_cast<uint16_t>(k)};
}

// The steps of one window: count edges, evenly spaced, all in direction dir.
struct StepSegment {
  uint16_t first;   // ticks from the window's start to the first STEP rising edge
  uint16_t period;  // ticks between rising edges (meaningful when count >= 2)
  uint8_t count;
  int8_t dir;       // +1 or -1 (0 when count == 0)
};

// Exact floor(n / d) for quotients below 2^16 (n < d * 2^16) and d < 2^31; 16 iterations.
uint16_t udiv_q16(uint32_t n, uint32_t d);

class StepPlanner {
 public:
  StepPlanner() { reset(0); }

  // Forget motion: at rest at `position` steps (limits: none until set_limits()).
  void reset(int32_t position);

  // Limits and timing for the following windows (cold: a few divisions). The speed is
  // re-quantized onto the new lattice when the acceleration changes.
  // Assumes 3 (step_high + dir_setup) <= window <= 30000: edge times are kept in 16 bits, and
  // an edge two windows back (a spill is at most two gaps) never constrains the next one.
  void set_limits(const StepperLimits& lim, const StepperTiming& tim);
  // The same with period_at_k1(lim, tim) computed once for several planners (a division).
  void set_limits(const StepperLimits& lim, const StepperTiming& tim, uint32_t p1);
  static uint32_t period_at_k1(const StepperLimits& lim, const StepperTiming& tim);
  bool has_limits(const StepperLimits& lim, const StepperTiming& tim) const {
    return lim.a_q16 == a_ && lim.k_max == k_max_ && tim.window == window_ &&
           static_cast<int16_t>(tim.step_high + tim.step_low_min) == gap_same_ &&
           static_cast<int16_t>(tim.step_high + tim.dir_setup) == gap_rev_;
  }

  // Plans the next window toward `target` (whole steps). Call once per control tick.
  StepSegment plan(int32_t target, const StepperLimits& lim, const StepperTiming& tim) {
    if (!has_limits(lim, tim)) set_limits(lim, tim);
    if (at_rest_on(target)) {
      rest(target);
      return StepSegment{0, 0, 0, 0};
    }
    return plan_moving(target);
  }
  // The same in parts, for a caller that sets the limits itself when they change: at rest on
  // the target, rest() (inline: no call, no register saves), else plan_moving().
  bool at_rest_on(int32_t target) const { return k_ == 0 && frac_ == 0 && target == pos_; }
  void rest(int32_t target) {
    last_edge_ = kNoEdge;
    prev_target_ = static_cast<uint16_t>(target);
    disp_ = 0;
  }
#if defined(__AVR__)
  __attribute__((always_inline)) StepSegment plan_moving(int32_t target) { return plan_moving(this, target); }
#else
  StepSegment plan_moving(int32_t target);
#endif
  // plan_moving in portable C++: on the AVR plan_moving is an assembly path for a moving planner
  // (1 <= k <= 255, still moving after the window, its period cached or from the reciprocal
  // table) and this for the rest; elsewhere this alone. (Public for tests/native_stepper.)
  StepSegment plan_moving_c(int32_t target);

  int32_t position() const { return pos_; }  // whole steps at the end of the planned window
  uint16_t frac() const { return frac_; }    // sub-step part, Q16
  // Signed velocity of the last planned window, Q16 steps per window.
  int32_t velocity_q16() const { return dir_ * static_cast<int32_t>(disp_); }
  uint16_t speed_index() const { return k_; }
  // Time of the last planned rising edge from the start of the next window (< 0 unless the
  // last window spilled over; kNoEdge: no edge in the last window).
  int16_t last_edge() const { return last_edge_; }
  static constexpr int16_t kNoEdge = -32768;

 private:
#if defined(__AVR__)
  __attribute__((naked, noinline)) static StepSegment plan_moving(StepPlanner* p, int32_t target);  // the assembly
#endif
  uint32_t next_speed(int32_t along, int32_t ahead);
  void brake();
  uint16_t period_for(uint32_t disp);

  int32_t pos_;        // whole steps
  uint16_t frac_;      // Q16 sub-step, position = pos_ + frac_ / 65536
  uint16_t k_;         // speed on the lattice
  int8_t dir_;         // direction of motion (+1/-1), kept while k_ == 0 until a new move
  int8_t last_dir_;    // direction of the last planned step
  uint8_t vt_cap_;     // min(127, k_max a_ / 65536 + 1): faster target moves are jumps
  uint32_t a_;         // lattice step (acceleration limit) the state is built with
  uint32_t v_;         // k_ * a_
  uint32_t stop_;      // B(k_ + 1) = a_ k_ (k_ + 1) / 2: cruise one window, then brake to rest (Q16)
  uint32_t disp_;      // displacement of the last planned window, Q16
  uint32_t p1_;        // floor(65536 * window_ / a_): the period at k = 1 (> 0xFFFF: use udiv_q16)
  uint16_t k_max_;     // the limits and timing (window_ 0: none yet)
  uint16_t window_;
  int16_t gap_same_;   // step_high + step_low_min: from an edge to the next, same direction
  int16_t gap_rev_;    // step_high + dir_setup: the same across a reversal
  uint16_t period_;    // period of lattice speed period_k_ (period_k_ 0: none cached)
  uint16_t period_k_;
  int16_t last_edge_;
  uint16_t prev_target_;  // low bits of the previous call's target (target velocity feed-forward)
};

}  // namespace wrist

#endif  // WRIST_STEPPER_H
