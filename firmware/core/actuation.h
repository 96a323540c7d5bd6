// Actuation: the two axis forces -> four tendon tensions (antagonistic, pretensioned, pull
// only) -> spool positions (tendon stiffness plus the geometric path-length change at the
// estimated angle) -> a step target per motor, with speed and acceleration limits.
//
// Tendons/motors in the paper's numbering: index 0..3 = tendons 1, 2, 4, 5 (motors 1..4) at
// azimuths 225, 135, 315, 45 deg. Minimum-norm split: T_i = T_pre + (cos a_i u_0 + sin a_i u_1)/2,
// then a common lift (which changes no force) keeps every tendon >= T_min, then each is
// clipped to T_max. A tendon of stiffness k_t stretched by s_i + dl_i(theta) from its
// pretensioned rest carries T_i = T_pre + k_t (s_i + dl_i), so the spool must wind in
// s_i = (T_i - T_pre) / k_t - dl_i(theta). The speed/acceleration limiter moves each motor's
// (fractional) position towards that target by at most v_max per tick, changing its speed by
// at most a_max per tick; the step target is the position rounded to whole microsteps.
#pragma once
#include <stdint.h>
#include "fixed.h"
#include "lookup.h"
#include "tables_gen.h"

namespace wrist {

constexpr int kMotors = 4;

struct MotorState {
    Steps pos;  // planned position, microsteps (fractional)
    Steps vel;  // microsteps per tick
};

enum ActFlags : uint8_t {
    kActLifted = 1,      // the common tension lift was needed (a tendon would have gone slack)
    kActTensionMax = 2,  // a tension was clipped at T_max
    kActSpeed = 4,       // a motor was speed limited
    kActAccel = 8,       // a motor was acceleration limited
};

void act_reset(MotorState m[kMotors]);

// Tensions for the forces (u_ulnar, u_flexion).
uint8_t act_tensions(const gen::Params& p, Force u0, Force u1, Force tension[kMotors]);

// Spool targets for those tensions at the bend (theta_u, theta_f), then limit and step.
uint8_t act_steps(const gen::Params& p, const Tables& t, const Force tension[kMotors], Angle theta_u,
                  Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors]);

}  // namespace wrist
