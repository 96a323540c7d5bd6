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


// Spool targets for those tensions at the bend (theta_u, theta_f), then limit and step; target
// gets each motor's spool target (Q15_16 microsteps) before the limits.
uint8_t act_steps(const gen::Params& p, const Tables& t, const Force tension[kMotors], Angle theta_u,
                  Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors], int32_t target[kMotors]);

// The forces (u_ulnar, u_flexion) that the motors' planned positions deliver where the law
// asked for u: less the shortfall of each motor its speed or acceleration limit held back (a
// spool d microsteps short of its target carries d k_t / steps_per_m less tension), clipped to
// +-force_max. For one act_steps call (its target, m after it).
void act_delivered(const gen::Params& p, const int32_t target[kMotors], const MotorState m[kMotors], Force u[2]);

// Tensions for the forces (u_ulnar, u_flexion). (Inline: the tick calls it once.)
__attribute__((always_inline)) inline uint8_t act_tensions(const gen::Params& p, Force u0, Force u1, Force tension[kMotors]) {
    uint8_t flags = 0;
    // |u| <= force_max and half_cos < 1/2: |a| < 64 N, so pre +- a fits, the second split saturates
    const int32_t a0 = mulf_raw<16 + 24 - 24>(u0.raw, p.act_half_cos.raw);
    const int32_t rad = p.act_pre.raw - a0, uln = p.act_pre.raw + a0;
    int32_t t0, t1, t2, t3;
    if (u1.raw == 0) {  // no flexion force (one-axis runs): x - 0 and x + 0 are x, bit for bit
        t0 = t1 = rad;
        t2 = t3 = uln;
    } else {
        const int32_t a1 = mulf_raw<16 + 24 - 24>(u1.raw, p.act_half_cos.raw);
        t0 = sat_sub32(rad, a1);  // tendon 1: radial + extension
        t1 = sat_add32(rad, a1);  // tendon 2: radial + flexion
        t2 = sat_sub32(uln, a1);  // tendon 4: ulnar + extension
        t3 = sat_add32(uln, a1);  // tendon 5: ulnar + flexion
    }
    int32_t lo = t0 < t1 ? t0 : t1;
    const int32_t lo2 = t2 < t3 ? t2 : t3;
    lo = lo2 < lo ? lo2 : lo;
    if (lo < p.act_tmin.raw) {
        const int32_t lift = p.act_tmin.raw - lo;  // >= 0; the lowest goes to tmin, none overflows past tmax's clip
        t0 = sat_add32(t0, lift);
        t1 = sat_add32(t1, lift);
        t2 = sat_add32(t2, lift);
        t3 = sat_add32(t3, lift);
        flags |= kActLifted;
    }
    const int32_t tmax = p.act_tmax.raw;
    if (t0 > tmax || t1 > tmax || t2 > tmax || t3 > tmax) {
        flags |= kActTensionMax;
        t0 = t0 > tmax ? tmax : t0;
        t1 = t1 > tmax ? tmax : t1;
        t2 = t2 > tmax ? tmax : t2;
        t3 = t3 > tmax ? tmax : t3;
    }
    tension[0] = Force{t0};
    tension[1] = Force{t1};
    tension[2] = Force{t2};
    tension[3] = Force{t3};
    return flags;
}

}  // namespace wrist
