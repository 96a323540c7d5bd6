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

uint8_t act_tensions(const gen::Params& p, Force u0, Force u1, Force tension[kMotors]) {
    uint8_t flags = 0;
    const Force a0 = mulk<24>(u0, p.act_half_cos);
    const Force rad = p.act_pre - a0, uln = p.act_pre + a0;
    if (u1.raw == 0) {  // no flexion force (one-axis runs): x - 0 and x + 0 are x, bit for bit
        tension[0] = tension[1] = rad;
        tension[2] = tension[3] = uln;
    } else {
        const Force a1 = mulk<24>(u1, p.act_half_cos);
        tension[0] = rad - a1;  // tendon 1: radial + extension
        tension[1] = rad + a1;  // tendon 2: radial + flexion
        tension[2] = uln - a1;  // tendon 4: ulnar + extension
        tension[3] = uln + a1;  // tendon 5: ulnar + flexion
    }
    // the lowest tension, on the raw values (a select of Fx structs compiles to a chain through memory)
    int32_t lo = tension[0].raw;
    for (int i = 1; i < kMotors; ++i) lo = tension[i].raw < lo ? tension[i].raw : lo;
    if (lo < p.act_tmin.raw) {
        const Force lift = p.act_tmin - Force{lo};
        for (int i = 0; i < kMotors; ++i) tension[i] = tension[i] + lift;
        flags |= kActLifted;
    }
    for (int i = 0; i < kMotors; ++i) {
        if (tension[i] > p.act_tmax) {
            tension[i] = p.act_tmax;
            flags |= kActTensionMax;
        }
    }
    return flags;
}

namespace {

// One motor: move towards its target within the speed and acceleration limits.
// a8 = the acceleration limit in Q8.8, clamped to [1, 32767] (the same for every motor).
// Always inlined (twice per pair): the state stays in registers, and copying it to the pair's
// twin does not read back what was just stored field by field (a stalled store forward).
__attribute__((always_inline)) inline uint8_t motor_step(const gen::Params& p, int16_t a8, Steps target,
                                                         MotorState& s, int32_t& steps) {
    uint8_t flags = 0;
    const Steps d = target - s.pos;
    Steps v = d;  // reach the target this tick if the limits allow
    if ((s.vel.raw > 0 && d.raw > 0) || (s.vel.raw < 0 && d.raw < 0)) {
        // braking: already too fast to stop within the distance left (v^2 >= 2 a |d|),
        // in Q8.8 so that both products are 16x16 -> 32 bits
        const int16_t v8 = static_cast<int16_t>(clamp32(abs32(s.vel.raw) >> 8, 0, 32767));
        const int16_t d8 = static_cast<int16_t>(clamp32(abs32(d.raw) >> 8, 0, 32767));
        const int32_t v2 = mul_ss16(v8, v8);
        const int32_t two_ad = sat_shl32<1>(mul_ss16(a8, d8));
        if (v2 >= two_ad) v = s.vel.raw > 0 ? s.vel - p.act_amax : s.vel + p.act_amax;
    }
    const Steps vlo = s.vel - p.act_amax;
    const Steps vhi = s.vel + p.act_amax;
    if (v < vlo || v > vhi) {
        v = clamp(v, vlo, vhi);
        flags |= kActAccel;
    }
    if (v > p.act_vmax || v < -p.act_vmax) {
        v = clamp(v, -p.act_vmax, p.act_vmax);
        flags |= kActSpeed;
    }
    s.vel = v;
    s.pos = s.pos + v;
    steps = rshr32<16>(s.pos.raw);
    return flags;
}

// The spool target of a tendon: s = (T - T_pre) / k_t - dl, in microsteps.
inline Steps target_of(const gen::Params& p, Force tension, Length dl) {
    return mulk<16>(tension - p.act_pre, p.act_steps_per_n) - mulk<16>(dl, p.act_steps_per_m);
}

}  // namespace

uint8_t act_steps(const gen::Params& p, const Tables& t, const Force tension[kMotors], Angle theta_u,
                  Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors]) {
    uint8_t flags = 0;
    Length dl[kMotors];
    tendon_dl(theta_u, theta_f, t, dl);
    static_assert(kMotors == 4, "motors in pairs: tendons (1, 2), (4, 5)");
    const int16_t a8 = static_cast<int16_t>(clamp32(p.act_amax.raw >> 8, 1, 32767));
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
