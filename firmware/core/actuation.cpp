// The per-tick path: speed over size (avr-gcc -Os keeps the fixed-point helpers out of line).
#pragma GCC optimize("O2")
#include "actuation.h"

namespace wrist {

void act_reset(MotorState m[kMotors]) {
    for (int i = 0; i < kMotors; ++i) {
        m[i].pos = Steps{0};
        m[i].vel = Steps{0};
    }
}

namespace {

// One motor: move towards its target within the speed and acceleration limits.
// a8 = the acceleration limit in Q8.8, clamped to [1, 32767] (the same for every motor).
// Always inlined (twice per pair): the state stays in registers.
__attribute__((always_inline)) inline uint8_t motor_step(const gen::Params& p, int16_t a8, int32_t target,
                                                         MotorState& s, int32_t& steps) {
    uint8_t flags = 0;
    const int32_t vel = s.vel.raw, amax = p.act_amax.raw, vmax = p.act_vmax.raw;
    const int32_t d = sat_sub32(target, s.pos.raw);
    int32_t v = d;  // reach the target this tick if the limits allow
    if ((vel > 0 && d > 0) || (vel < 0 && d < 0)) {
        // braking: already too fast to stop within the distance left (v^2 >= 2 a |d|),
        // in Q8.8 so that both products are 16x16 -> 32 bits
        const int16_t v8 = static_cast<int16_t>(clamp32(sar32<8>(abs32(vel)), 0, 32767));
        const int16_t d8 = static_cast<int16_t>(clamp32(sar32<8>(abs32(d)), 0, 32767));
        if (mul_ss16(v8, v8) >= sat_shl32<1>(mul_ss16(a8, d8))) v = vel > 0 ? vel - amax : vel + amax;
    }
    // |vel| <= vmax and amax, vmax are Q15_16 parameters below 2^15: vel +- amax cannot overflow
    const int32_t vlo = vel - amax, vhi = vel + amax;
    if (v < vlo || v > vhi) {
        v = v < vlo ? vlo : vhi;
        flags |= kActAccel;
    }
    if (v > vmax || v < -vmax) {
        v = v > vmax ? vmax : -vmax;
        flags |= kActSpeed;
    }
    s.vel = Steps{v};
    const int32_t pos = sat_add32(s.pos.raw, v);
    s.pos = Steps{pos};
    steps = rshr32<16>(pos);
    return flags;
}

// The spool target of a tendon in Q15_16 microsteps: s = (T - T_pre) / k_t - dl, from two 16 x 16
// products: T - T_pre in Q10 (+-32 N, LSB 0.98 mN: 0.08 microsteps; the generator refuses a
// config whose tension span does not fit) and dl in the table's m * 2^21.
inline int32_t target_of(const gen::Params& p, Force tension, int16_t dl21) {
    static_assert(10 + 7 - 16 == 1 && gen::kDlFracBits - 3 - 16 == 2, "the product shifts below");
    const int32_t dt = sar32<24 - 10>(tension.raw - p.act_pre.raw);  // T, T_pre in [0, 128) N
    const int16_t t10 = static_cast<int16_t>(clamp32(dt, -32768, 32767));
    return sar32<1>(mul_ss16(t10, p.act_steps_per_n.raw)) - sar32<2>(mul_ss16(dl21, p.act_steps_per_m.raw));
}

}  // namespace

uint8_t act_steps(const gen::Params& p, const Tables& t, const Force tension[kMotors], Angle theta_u,
                  Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors]) {
    uint8_t flags = 0;
    int16_t dl[kMotors];
    tendon_dl21(theta_u, theta_f, t, dl);
    static_assert(kMotors == 4, "motors in pairs: tendons (1, 2), (4, 5)");
    const int16_t a8 = static_cast<int16_t>(clamp32(sar32<8>(p.act_amax.raw), 1, 32767));
    for (int i = 0; i < kMotors; i += 2) {
        // Tendons 1, 2 (and 4, 5) have the same tension and path change whenever the flexion
        // force and angle are 0 (one-axis runs): a motor in the same state as its pair's then
        // makes the same move, bit for bit.
        const int j = i + 1;
        const bool same = tension[j] == tension[i] && dl[j] == dl[i] && m[j].pos == m[i].pos && m[j].vel == m[i].vel;
        MotorState s = m[i];
        int32_t st = 0;
        flags = static_cast<uint8_t>(flags | motor_step(p, a8, target_of(p, tension[i], dl[i]), s, st));
        m[i] = s;
        steps[i] = st;
        if (same) {
            m[j] = s;
            steps[j] = st;  // and the same flags
        } else {
            flags = static_cast<uint8_t>(flags | motor_step(p, a8, target_of(p, tension[j], dl[j]), m[j], steps[j]));
        }
    }
    return flags;
}

}  // namespace wrist
