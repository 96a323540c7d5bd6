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

// min(|x| >> 8, 32767) of a nonnegative-valued 32-bit magnitude u (u = |x| as unsigned, so
// |INT32_MIN| = 2^31 saturates as sat_neg32's 2^31 - 1 does): from the high bytes, no 32-bit compare.
__attribute__((always_inline)) inline int16_t q88_sat(uint32_t u) {
    const uint8_t b3 = static_cast<uint8_t>(u >> 24), b2 = static_cast<uint8_t>(u >> 16);
    if (b3 != 0 || (b2 & 0x80) != 0) return 32767;
    return static_cast<int16_t>(static_cast<uint16_t>(u >> 8));
}

// Braking test on the magnitudes: min(uv >> 8, 32767)^2 >= 2 a8 min(ud >> 8, 32767).
// Out of line: a leaf in the call-clobbered registers, so the caller keeps its state in place.
// a8 in [1, 32767], d8 in [0, 32767]: 2 a8 d8 < 2^31, no saturation.
__attribute__((noinline)) bool too_fast(uint32_t uv, uint32_t ud, int16_t a8) {
    const int16_t v8 = q88_sat(uv), d8 = q88_sat(ud);
    return static_cast<uint32_t>(mul_ss16(v8, v8)) >= (static_cast<uint32_t>(mul_ss16(a8, d8)) << 1);
}

// One motor: move towards its target within the speed and acceleration limits.
// a8 = the acceleration limit in Q8.8, clamped to [1, 32767] (the same for every motor).
// amax, vmax >= 0 (positive in the config); always inlined: the state stays in registers.
__attribute__((always_inline)) inline uint8_t motor_step(const gen::Params& p, int16_t a8, int32_t target,
                                                         MotorState& s, int32_t& steps) {
    uint8_t flags = 0;
    const int32_t vel = s.vel.raw, amax = p.act_amax.raw;
    const int32_t pos0 = s.pos.raw;
    const int32_t d = sat_sub32(target, pos0);
    int32_t v = d;  // reach the target this tick if the limits allow
    bool braked = false;
    if (vel != 0 && d != 0 && static_cast<int8_t>(static_cast<uint8_t>(static_cast<uint32_t>(vel) >> 24) ^
                                                  static_cast<uint8_t>(static_cast<uint32_t>(d) >> 24)) >= 0) {
        // moving towards the target (vel, d nonzero, of one sign).
        // braking: already too fast to stop within the distance left (v^2 >= 2 a |d|),
        // in Q8.8 so that both products are 16x16 -> 32 bits
        const bool fwd = vel > 0;
        const uint32_t uv = fwd ? static_cast<uint32_t>(vel) : 0u - static_cast<uint32_t>(vel);
        const uint32_t ud = fwd ? static_cast<uint32_t>(d) : 0u - static_cast<uint32_t>(d);
        if (too_fast(uv, ud, a8)) {
            // vel -+ amax: one of the acceleration limits (amax >= 0), so that check passes
            v = fwd ? vel - amax : vel + amax;
            braked = true;
        }
    }
    if (!braked) {
        // |vel| <= vmax and amax, vmax are Q15_16 parameters below 2^15: vel +- amax cannot overflow
        const int32_t vlo = vel - amax;
        if (v < vlo) {
            v = vlo;
            flags |= kActAccel;
        } else {
            const int32_t vhi = vel + amax;
            if (v > vhi) {
                v = vhi;
                flags |= kActAccel;
            }
        }
    }
    const int32_t vmax = p.act_vmax.raw;
    if (v > vmax) {
        v = vmax;
        flags |= kActSpeed;
    } else if (v < -vmax) {
        v = -vmax;
        flags |= kActSpeed;
    }
    s.vel = Steps{v};
    const int32_t pos = sat_add32(pos0, v);
    s.pos = Steps{pos};
    steps = rshr32<16>(pos);
    return flags;
}

// The spool target of a tendon in Q15_16 microsteps: s = (T - T_pre) / k_t - dl, from two 16 x 16
// products: T - T_pre in Q10 (+-32 N, LSB 0.98 mN: 0.08 microsteps; the generator refuses a
// config whose tension span does not fit) and dl in the table's m * 2^21.
inline int32_t target_of(const gen::Params& p, Force tension, int16_t dl21) {
    static_assert(10 + 7 - 16 == 1 && gen::kDlFracBits - 3 - 16 == 2, "the product shifts below");
    const int32_t x = tension.raw - p.act_pre.raw;  // T, T_pre in [0, 128) N
    // x >> 14 fits 16 bits iff x's top three bits agree: (top byte + 0x20) mod 256 < 0x40
    const uint8_t top = static_cast<uint8_t>(static_cast<uint32_t>(x) >> 24);
    int16_t t10;
    if (static_cast<uint8_t>(top + 0x20) >= 0x40) {
        t10 = static_cast<int8_t>(top) < 0 ? -32768 : 32767;
    } else {
        t10 = static_cast<int16_t>(sar32<24 - 10>(x));
    }
    return sar32<1>(mul_ss16(t10, p.act_steps_per_n.raw)) - sar32<2>(mul_ss16(dl21, p.act_steps_per_m.raw));
}

// Tendons 1, 2 (and 4, 5) have the same tension and path change whenever the flexion
// force and angle are 0 (one-axis runs): a motor in the same state as its pair's then
// makes the same move, bit for bit.
__attribute__((always_inline)) inline uint8_t motor_pair(const gen::Params& p, int16_t a8, const Force* tension,
                                                         const int16_t* dl, MotorState* m, int32_t* steps) {
    const bool same = tension[1] == tension[0] && dl[1] == dl[0] && m[1].pos == m[0].pos && m[1].vel == m[0].vel;
    uint8_t flags = motor_step(p, a8, target_of(p, tension[0], dl[0]), m[0], steps[0]);
    if (same) {
        m[1] = m[0];
        steps[1] = steps[0];  // and the same flags
    } else {
        flags = static_cast<uint8_t>(flags | motor_step(p, a8, target_of(p, tension[1], dl[1]), m[1], steps[1]));
    }
    return flags;
}

}  // namespace

uint8_t act_steps(const gen::Params& p, const Tables& t, const Force tension[kMotors], Angle theta_u,
                  Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors]) {
    uint8_t flags;
    int16_t dl[kMotors];
    tendon_dl21(theta_u, theta_f, t, dl);
    static_assert(kMotors == 4, "motors in pairs: tendons (1, 2), (4, 5)");
    const int16_t a8 = static_cast<int16_t>(clamp32(sar32<8>(p.act_amax.raw), 1, 32767));
    // unrolled: constant offsets instead of the loop's pointers (which avr-gcc spills)
    flags = motor_pair(p, a8, tension, dl, m, steps);
    flags = static_cast<uint8_t>(flags | motor_pair(p, a8, tension + 2, dl + 2, m + 2, steps + 2));
    return flags;
}

}  // namespace wrist
