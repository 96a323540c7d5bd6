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
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include "fixed.h"
#include "lookup.h"
#include "tables_gen.h"

namespace wrist {

constexpr int kMotors = 4;

namespace detail {

// x's high word: its whole microsteps for a Q15_16 step count (floor).
__attribute__((always_inline)) inline uint16_t high_word(const int32_t& x) {
#if defined(__AVR__)
    uint16_t h;  // (little-endian: two loads, where avr-gcc loads all four bytes for x >> 16)
    memcpy(&h, reinterpret_cast<const uint8_t*>(&x) + 2, sizeof h);
    return h;
#else
    return static_cast<uint16_t>(static_cast<uint32_t>(x) >> 16);
#endif
}

}  // namespace detail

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


namespace detail {

// A motor's shortfall in whole microsteps: the difference of the target's and the position's
// high words (within a step of the exact one, no bias on average; a step is 0.008 N of force at
// the default config), clipped to [-1024, 1023] (8.5 N of tension at the default config; the
// high byte's range) so that the sums below stay within +-4094 and their forces (a K<21>
// coefficient) in 32 bits.
// Every spool target lies within +-5,422 microsteps at the default config (T - T_pre within
// +-32 N, the path change within the grid's) and positions follow targets, so the difference
// is far from wrapping; in a state beyond, it wraps, and the force stays clipped.
__attribute__((always_inline)) inline int16_t short_steps(const int32_t& target, const MotorState& m) {
    const int16_t d = static_cast<int16_t>(static_cast<uint16_t>(high_word(target) - high_word(m.pos.raw)));
    return d > 1023 ? int16_t{1023} : (d < -1024 ? int16_t{-1024} : d);
}

// u less the force of `steps` microsteps of shortfall, clipped to +-force_max
__attribute__((always_inline)) inline Force less_steps(Force u, int16_t steps, const gen::Params& p) {
    static_assert(0 + 21 + 3 == 24, "microsteps times K<21> N, three bits up to Q7_24");
    const int32_t s = static_cast<int32_t>(static_cast<uint32_t>(mul_ss16(steps, p.act_cos_per_step.raw)) << 3);
    return Force{clamp32(sat_sub32(u.raw, s), sat_neg32(p.force_max.raw), p.force_max.raw)};
}

}  // namespace detail

// The forces (u_ulnar, u_flexion) that the motors' planned positions deliver where the law
// asked for u: less the shortfall of each motor its speed or acceleration limit held back (a
// spool d microsteps short of its target carries d k_t / steps_per_m less tension), clipped to
// +-force_max. For one act_steps call (its target, m after it).
// (Inline: the tick calls it on the ticks a motor was limited, with its registers saved already.)
__attribute__((always_inline)) inline void act_delivered(const gen::Params& p, const int32_t target[kMotors],
                                                        const MotorState m[kMotors], Force u[2]) {
    // the tendons' cosines (1, 2, 4, 5 at 225, 135, 315, 45 deg) have the signs -, -, +, +; sines -, +, -, +
#if defined(__AVR__)
    // short_steps of each motor in a (X: the targets' high words in turn, Z: the positions'),
    // summed into su, sf with those signs
    static_assert(sizeof(MotorState) == 8 && offsetof(MotorState, pos) == 0, "the positions' offsets below");
    int16_t su, sf, a, b;
    uint8_t t;
    const int32_t* x = target;
#define WRIST_SHORT(I)                   \
    "adiw %A[x], 2\n\t"                  \
    "ld   %A[a], %a[x]+\n\t"             \
    "ld   %B[a], %a[x]+\n\t"             \
    "ldd  %A[b], Z+" #I "*8+2\n\t"       \
    "ldd  %B[b], Z+" #I "*8+3\n\t"       \
    "sub  %A[a], %A[b]\n\t"              \
    "sbc  %B[a], %B[b]\n\t"              \
    "mov  %[t], %B[a]\n\t"               \
    "subi %[t], 0xFC\n\t"                \
    "cpi  %[t], 8\n\t"                   \
    "brlo 1f\n\t"                        \
    "ldi  %A[a], 0xFF\n\t"               \
    "sbrc %B[a], 7\n\t"                  \
    "rjmp 2f\n\t"                        \
    "ldi  %B[a], 0x03\n\t"               \
    "rjmp 1f\n"                           \
    "2:\n\t"                             \
    "ldi  %A[a], 0x00\n\t"               \
    "ldi  %B[a], 0xFC\n"                  \
    "1:\n\t"
    __asm__(
        WRIST_SHORT(0)
        "clr  %A[su]\n\t"
        "clr  %B[su]\n\t"
        "sub  %A[su], %A[a]\n\t"
        "sbc  %B[su], %B[a]\n\t"
        "movw %A[sf], %A[su]\n\t"
        WRIST_SHORT(1)
        "sub  %A[su], %A[a]\n\t"
        "sbc  %B[su], %B[a]\n\t"
        "add  %A[sf], %A[a]\n\t"
        "adc  %B[sf], %B[a]\n\t"
        WRIST_SHORT(2)
        "add  %A[su], %A[a]\n\t"
        "adc  %B[su], %B[a]\n\t"
        "sub  %A[sf], %A[a]\n\t"
        "sbc  %B[sf], %B[a]\n\t"
        WRIST_SHORT(3)
        "add  %A[su], %A[a]\n\t"
        "adc  %B[su], %B[a]\n\t"
        "add  %A[sf], %A[a]\n\t"
        "adc  %B[sf], %B[a]"
        : [su] "=&r"(su), [sf] "=&r"(sf), [a] "=&d"(a), [b] "=&r"(b), [t] "=&d"(t), [x] "+x"(x)
        : "z"(m)
        : "memory");
#undef WRIST_SHORT
#else
    const int16_t r0 = detail::short_steps(target[0], m[0]), r1 = detail::short_steps(target[1], m[1]);
    const int16_t r2 = detail::short_steps(target[2], m[2]), r3 = detail::short_steps(target[3], m[3]);
    const int16_t su = static_cast<int16_t>((r2 + r3) - (r0 + r1));
    const int16_t sf = static_cast<int16_t>((r1 + r3) - (r0 + r2));
#endif
    u[0] = detail::less_steps(u[0], su, p);
    u[1] = detail::less_steps(u[1], sf, p);
}

}  // namespace wrist
