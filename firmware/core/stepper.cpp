// Step-timing planner (see stepper.h for the model).
#include "stepper.h"

namespace wrist {

constexpr int32_t StepPlanner::kNoEdge;

namespace {
constexpr int32_t kMaxDistance = 16383;                           // steps; keeps Q16 in 30 bits
}  // namespace

uint16_t udiv_q16(uint32_t n, uint32_t d) {
  uint32_t rem = n >> 16;
  uint16_t lo = static_cast<uint16_t>(n & 0xFFFFu);
  uint16_t q = 0;
  for (uint8_t i = 0; i < 16; ++i) {
    rem = (rem << 1) | static_cast<uint32_t>(lo >> 15);
    lo = static_cast<uint16_t>(lo << 1);
    q = static_cast<uint16_t>(q << 1);
    if (rem >= d) {
      rem -= d;
      q = static_cast<uint16_t>(q | 1u);
    }
  }
  return q;
}

void StepPlanner::reset(int32_t position) {
  pos_ = position;
  frac_ = 0;
  k_ = 0;
  dir_ = 1;
  last_dir_ = 0;
  a_ = 0;
  v_ = 0;
  brake_ = 0;
  disp_ = 0;
  p_disp_ = 0;
  period_ = 0;
  p_window_ = 0;
  last_edge_ = kNoEdge;
  prev_target_ = position;
}

void StepPlanner::requantize(uint32_t a_q16) {
  uint32_t k = 0;
  if (k_ != 0 && a_q16 != 0) {
    k = v_ / a_q16;
    if (k > 0xFFFFu) k = 0xFFFFu;
  }
  a_ = a_q16;
  k_ = static_cast<uint16_t>(k);
  v_ = k * a_q16;
  brake_ = (k > 0) ? a_q16 * ((k * (k - 1u)) / 2u) : 0u;
}

StepSegment StepPlanner::plan_moving(int32_t target, const StepperLimits& lim, const StepperTiming& tim) {
  const uint16_t window = tim.window;
  if (last_edge_ > kNoEdge) last_edge_ -= window;
  if (lim.a_q16 != a_) requantize(lim.a_q16);

  // Remaining distance, Q16, signed.
  int32_t d = target - pos_;
  if (d > kMaxDistance) d = kMaxDistance;
  if (d < -kMaxDistance) d = -kMaxDistance;
  const int32_t rem = d * 65536 - static_cast<int32_t>(frac_);

  if (k_ == 0) {
    if (rem == 0) {
      disp_ = 0;
      prev_target_ = target;
      return StepSegment{0, 0, 0, 0};
    }
    const int8_t dir = rem > 0 ? 1 : -1;
    if (dir != dir_ && disp_ != 0) {
      // Crept the other way last window: rest one window, so |dv| <= a across the reversal.
      dir_ = dir;
      disp_ = 0;
      prev_target_ = target;
      return StepSegment{0, 0, 0, 0};
    }
    dir_ = dir;
  }
  const int32_t along = dir_ > 0 ? rem : -rem;  // distance in the direction of motion

  // Feed-forward of a moving target: compare the braking distance with the distance to where
  // the target will be.
  // Jumps faster than the top speed are not a velocity (vt = 0).
  int32_t vt = target - prev_target_;
  prev_target_ = target;
  const int32_t vt_cap = static_cast<int32_t>((static_cast<uint32_t>(lim.k_max) * (lim.a_q16 >> 8)) >> 8) + 1;
  if (vt > vt_cap || vt < -vt_cap || vt > 127 || vt < -127) vt = 0;
  if (dir_ < 0) vt = -vt;
  // Relative to a target at vt the braking distance is about B(k) - vt k / 2 when following
  // it (k near vt / a); k / 2 under-estimates the lead when faster than the target (safe).
  // (vt and k are small: one 16 x 16 -> 32 product; halved by shifts, no division.)
  const uint32_t vk = static_cast<uint32_t>(static_cast<uint16_t>(vt < 0 ? -vt : vt)) * k_;
  int32_t lead = static_cast<int32_t>(vk >> 1);
  if (vt < 0) lead = -lead;
  if (lead > kMaxDistance) lead = kMaxDistance;
  if (lead < -kMaxDistance) lead = -kMaxDistance;
  int32_t ahead = along + lead * 65536;  // |.| < 2^31 by the two clamps
  if (ahead > (static_cast<int32_t>(1) << 30)) ahead = static_cast<int32_t>(1) << 30;

  uint32_t disp;
  if (along < 0 || ahead < 0 || k_ > lim.k_max) {
    // Target behind us, or the top speed was lowered: brake one lattice step.
    --k_;
    v_ -= a_;
    brake_ -= v_;
    disp = v_;
  } else {
    const uint32_t r = static_cast<uint32_t>(ahead);
    const uint32_t v_up = v_ + a_;
    if (k_ < lim.k_max && r >= v_up && r - v_up >= brake_ + v_) {
      brake_ += v_;  // B(k+1) = B(k) + k a
      v_ = v_up;
      ++k_;
    } else if (k_ > 0 && !(r >= v_ && r - v_ >= brake_)) {
      --k_;
      v_ -= a_;
      brake_ -= v_;  // B(k-1) = B(k) - (k-1) a
    }
    disp = v_;
    if (k_ == 0) {  // creep the last sub-lattice distance
      const uint32_t left = static_cast<uint32_t>(along);
      disp = left < a_ ? left : 0;
    }
  }
  disp_ = disp;
  if (disp == 0) return StepSegment{0, 0, 0, 0};

  // Integer crossings in this window, and the distance to the first one.
  uint32_t n;
  uint32_t d1;
  if (dir_ > 0) {
    const uint32_t s = static_cast<uint32_t>(frac_) + disp;
    n = s >> 16;
    d1 = 65536u - frac_;
    frac_ = static_cast<uint16_t>(s & 0xFFFFu);
    pos_ += static_cast<int32_t>(n);
  } else {
    n = (disp > frac_) ? ((disp - frac_ - 1u) >> 16) + 1u : 0u;
    d1 = frac_;
    frac_ = static_cast<uint16_t>((static_cast<uint32_t>(frac_) - disp) & 0xFFFFu);
    pos_ -= static_cast<int32_t>(n);
  }
  if (n == 0) return StepSegment{0, 0, 0, 0};

  uint32_t t1;
  uint16_t period = 0;
  if (disp > window) {  // the period fits 16 bits
    if (disp != p_disp_ || window != p_window_) {
      period_ = udiv_q16(static_cast<uint32_t>(window) << 16, disp);
      p_disp_ = disp;
      p_window_ = window;
    }
    period = period_;
    t1 = (d1 * period) >> 16;
  } else {  // slow: at most one step in this window
    t1 = udiv_q16(d1 * window, disp);
  }

  const int32_t gap = static_cast<int32_t>(tim.step_high) +
                      static_cast<int32_t>(dir_ == last_dir_ ? tim.step_low_min : tim.dir_setup);
  int32_t first = static_cast<int32_t>(t1);
  if (first < last_edge_ + gap) first = last_edge_ + gap;
  last_edge_ = first + static_cast<int32_t>(static_cast<uint32_t>(static_cast<uint16_t>(n - 1u)) * period);
  last_dir_ = dir_;
  return StepSegment{static_cast<uint16_t>(first), period, static_cast<uint8_t>(n), dir_};
}

}  // namespace wrist
