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

// (also act_params_changed())
void act_reset(MotorState m[kMotors]);

// The act_* params changed: the next act_steps re-derives its limiter's constants from them.
void act_params_changed();

// Spool targets for those tensions at the bend (theta_u, theta_f), then limit and step; shortfall
// gets each motor's whole microsteps short of its spool target after the limits: the high word of
// the target (Q15_16 microsteps) less the planned position's, wrapping (0 for a motor the limits
// did not hold back; act_delivered's input). (Made where both are in registers: act_delivered
// reloading the targets and positions cost a limited tick 8 cycles a motor more.)
// limits_kept: the limiter's constants (derived from p's act_amax, act_vmax) may be the previous
// call's, i.e. that call had the same p and act_params_changed() was called on every change of
// them since (the controller's ticks: the device calls it whenever it writes its params). By
// default every call derives them (on the AVR: 50 cycles).
uint8_t act_steps(const gen::Params& p, const Tables& t, const Force tension[kMotors], Angle theta_u,
                  Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors], int16_t shortfall[kMotors],
                  bool limits_kept = false);

#if defined(__AVR__)
namespace detail {

extern bool g_act_limits_stale;  // the limiter's constants need deriving before a limits_kept call
// The limiter's constants from p; kept: they may serve the next limits_kept calls (act_steps's).
void act_derive_limits(const gen::Params& p, bool kept);
// act_delivered's two constants from p (act_cos_per_step, force_max), derived with the limiter's:
// the tick's delivered force (Controller's detail::deliver2) reads them by address, no pointer held.
struct DeliverConsts {
    int16_t cos_step;
    int32_t fmax;
};
extern DeliverConsts g_act_deliver;

}  // namespace detail

// act_steps's work once the limiter's constants are derived (detail::act_derive_limits): the tick's
// call. OS_task: it saves no register, Y (r28:r29) included, so that the control tick, which has
// saved them all for its own calls, does not pay for their saving twice; call it only through
// detail::act_steps_call, whose asm tells the compiler so. (Its arguments fill r8..r25: t r25:r24,
// tension r23:r22, theta_u r21..r18, theta_f r17..r14, m r13:r12, steps r11:r10, shortfall r9:r8;
// the flags come back in r24.)
__attribute__((OS_task, noinline)) uint8_t act_steps(const Tables& t, const Force tension[kMotors], Angle theta_u,
                                                    Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors],
                                                    int16_t shortfall[kMotors]);

namespace detail {

__attribute__((always_inline)) inline uint8_t act_steps_call(const Tables& t, const Force tension[kMotors],
                                                             Angle theta_u, Angle theta_f, MotorState m[kMotors],
                                                             int32_t steps[kMotors], int16_t shortfall[kMotors]) {
    register uint16_t a24 asm("r24") = reinterpret_cast<uint16_t>(&t);
    register const Force* a22 asm("r22") = tension;
    register int32_t a18 asm("r18") = theta_u.raw;
    register int32_t a14 asm("r14") = theta_f.raw;
    register MotorState* a12 asm("r12") = m;
    register int32_t* a10 asm("r10") = steps;
    register int16_t* a8 asm("r8") = shortfall;
    uint8_t (*const f)(const Tables&, const Force*, Angle, Angle, MotorState*, int32_t*, int16_t*) = &act_steps;
    __asm__ volatile("push r28\n\t"
                     "push r29\n\t"
                     "call %x[f]\n\t"
                     "pop  r29\n\t"
                     "pop  r28"
                     : "+r"(a24), "+r"(a22), "+r"(a18), "+r"(a14), "+r"(a12), "+r"(a10), "+r"(a8)
                     : [f] "i"(f)
                     : "r0", "r2", "r3", "r4", "r5", "r6", "r7", "r26", "r27", "r30", "r31", "memory");
    return static_cast<uint8_t>(a24);
}

}  // namespace detail
#endif

// act_steps(p, t, ..., true): the control tick's call (the device calls act_params_changed()
// whenever it writes p).
__attribute__((always_inline)) inline uint8_t act_steps_kept(const gen::Params& p, const Tables& t,
                                                             const Force tension[kMotors], Angle theta_u,
                                                             Angle theta_f, MotorState m[kMotors],
                                                             int32_t steps[kMotors], int16_t shortfall[kMotors]) {
#if defined(__AVR__)
    if (detail::g_act_limits_stale) detail::act_derive_limits(p, true);
    return detail::act_steps_call(t, tension, theta_u, theta_f, m, steps, shortfall);
#else
    return act_steps(p, t, tension, theta_u, theta_f, m, steps, shortfall, true);
#endif
}

// Tensions for the forces (u_ulnar, u_flexion). (Inline: the tick calls it once. act_tensions_c:
// the portable C++, the host's act_tensions and on the AVR the reference of its assembly below,
// tests/test_avr_glue.py.)
__attribute__((always_inline)) inline uint8_t act_tensions_c(const gen::Params& p, Force u0, Force u1, Force tension[kMotors]) {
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


#if defined(__AVR__)
// After a 32-bit add or subtract into operand R: on overflow (V) the saturated value (sat_add32,
// sat_sub32: WRIST_SAT_TAIL for a named operand). Labels 1, 2; uses the T flag.
#define WRIST_ACT_SAT(R)      \
    "brvc 1f\n\t"              \
    "bst  %D[" R "], 7\n\t"    \
    "clr  %A[" R "]\n\t"       \
    "clr  %B[" R "]\n\t"       \
    "clr  %C[" R "]\n\t"       \
    "clr  %D[" R "]\n\t"       \
    "brtc 2f\n\t"              \
    "com  %A[" R "]\n\t"       \
    "com  %B[" R "]\n\t"       \
    "com  %C[" R "]\n\t"       \
    "com  %D[" R "]\n\t"       \
    "lsr  %D[" R "]\n\t"       \
    "rjmp 1f\n"                \
    "2:\n\t"                   \
    "sec\n\t"                  \
    "ror  %D[" R "]\n"         \
    "1:\n\t"
// X op= Y on 32-bit operands (OP, OPC: the low byte's and the carry chain's instructions)
#define WRIST_ACT_OP4(OP, OPC, X, Y) \
    OP "  %A[" X "], %A[" Y "]\n\t"  \
    OPC "  %B[" X "], %B[" Y "]\n\t" \
    OPC "  %C[" X "], %C[" Y "]\n\t" \
    OPC "  %D[" X "], %D[" Y "]\n\t"
#define WRIST_ACT_MOV4(X, Y) "movw %A[" X "], %A[" Y "]\n\t" "movw %C[" X "], %C[" Y "]\n\t"
#define WRIST_ACT_LD4(X) "ld   %A[" X "], X+\n\t" "ld   %B[" X "], X+\n\t" "ld   %C[" X "], X+\n\t" "ld   %D[" X "], X+\n\t"
#define WRIST_ACT_LDD4(X, O) \
    "ldd  %A[" X "], Z+" O "\n\t" "ldd  %B[" X "], Z+" O "+1\n\t" "ldd  %C[" X "], Z+" O "+2\n\t" "ldd  %D[" X "], Z+" O "+3\n\t"
#define WRIST_ACT_STD4(O, X) \
    "std  Z+" O ", %A[" X "]\n\t" "std  Z+" O "+1, %B[" X "]\n\t" "std  Z+" O "+2, %C[" X "]\n\t" "std  Z+" O "+3, %D[" X "]\n\t"
// tension O = sat(B OP a1), stored
#define WRIST_ACT_TENSION(O, B, OP, OPC) WRIST_ACT_MOV4("t", B) WRIST_ACT_OP4(OP, OPC, "t", "b") WRIST_ACT_SAT("t") WRIST_ACT_STD4(O, "t")
// a, u = min, max of a, u
#define WRIST_ACT_SORT                       \
    WRIST_ACT_OP4("cp ", "cpc", "u", "a")    \
    "brge 3f\n\t"                            \
    WRIST_ACT_MOV4("t", "a")                 \
    WRIST_ACT_MOV4("a", "u")                 \
    WRIST_ACT_MOV4("u", "t")                 \
    "3:\n\t"
// The same values as act_tensions_c, each tension stored as it is made, with few registers held
// (avr-gcc's code keeps all four and the bounds live, and spills the tick's state around them).
// The lowest and the highest tension come from the two bases (pre -+ a0) and |a1| (saturation
// is monotonic); the lift and the clip, when needed, work on the stored tensions. For a1 = 0
// there are two tensions, each for two tendons: lifted and clipped before they are stored. The two
// products stay mulh16 (fixed.h); the flexion one is skipped for u1 = 0 (a1 = 0: x - 0 and x + 0
// are x, as act_tensions_c's branch).
__attribute__((always_inline)) inline uint8_t act_tensions(const gen::Params& p, Force u0, Force u1, Force tension[kMotors]) {
    static_assert(offsetof(gen::Params, act_tmin) == offsetof(gen::Params, act_pre) + 4 &&
                      offsetof(gen::Params, act_tmax) == offsetof(gen::Params, act_pre) + 8,
                  "pre, tmin, tmax read in turn (ld X+)");
    static_assert(kActLifted == 1 && kActTensionMax == 2 && sizeof(Force) == 4, "the flags' bits, the offsets below");
    int32_t a = mulf_raw<16 + 24 - 24>(u0.raw, p.act_half_cos.raw);
    int32_t b = u1.raw == 0 ? 0 : mulf_raw<16 + 24 - 24>(u1.raw, p.act_half_cos.raw);
    int32_t u, t;
    uint8_t f;
    const Fx<24>* x = &p.act_pre;
    __asm__ volatile(
        WRIST_ACT_LD4("t")  // a = pre - a0 (radial), u = pre + a0 (ulnar)
        WRIST_ACT_MOV4("u", "t")
        WRIST_ACT_OP4("add", "adc", "u", "a")
        WRIST_ACT_OP4("sub", "sbc", "t", "a")
        WRIST_ACT_MOV4("a", "t")
        "clr  %[f]\n\t"
        "cp   %A[b], __zero_reg__\n\t"
        "cpc  %B[b], __zero_reg__\n\t"
        "cpc  %C[b], __zero_reg__\n\t"
        "cpc  %D[b], __zero_reg__\n\t"
        "breq 19f\n\t"
        "rjmp 20f\n"
        "19:\n\t"
        // a1 = 0: tendons 1, 2 radial (a), 4, 5 ulnar (u), lifted and clipped in registers, then
        // stored: a, u the lowest and the highest (T: swapped, a ulnar)
        "clt\n\t"
        WRIST_ACT_OP4("cp ", "cpc", "u", "a")
        "brge 30f\n\t"
        WRIST_ACT_MOV4("t", "a")
        WRIST_ACT_MOV4("a", "u")
        WRIST_ACT_MOV4("u", "t")
        "set\n"
        "30:\n\t"
        WRIST_ACT_LD4("t")  // below tmin: both up by tmin - lowest (wrapping as the C's)
        WRIST_ACT_OP4("cp ", "cpc", "a", "t")
        "brge 31f\n\t"
        WRIST_ACT_OP4("sub", "sbc", "t", "a")
        "bld  %[f], 7\n\t"  // (T kept in f's bit 7 across the saturations, which use T)
        WRIST_ACT_OP4("add", "adc", "a", "t") WRIST_ACT_SAT("a")
        WRIST_ACT_OP4("add", "adc", "u", "t") WRIST_ACT_SAT("u")
        "bst  %[f], 7\n\t"
        "ldi  %[f], 1\n"
        "31:\n\t"
        WRIST_ACT_LD4("b")  // above tmax: clipped (the highest first: the lowest can be only if it is)
        WRIST_ACT_OP4("cp ", "cpc", "b", "u")
        "brge 32f\n\t"
        WRIST_ACT_MOV4("u", "b")
        "ori  %[f], 2\n\t"
        WRIST_ACT_OP4("cp ", "cpc", "b", "a")
        "brge 32f\n\t"
        WRIST_ACT_MOV4("a", "b")
        "32:\n\t"
        "brts 33f\n\t"
        WRIST_ACT_STD4("0", "a")
        WRIST_ACT_STD4("4", "a")
        WRIST_ACT_STD4("8", "u")
        WRIST_ACT_STD4("12", "u")
        "rjmp 28f\n"
        "33:\n\t"
        WRIST_ACT_STD4("0", "u")
        WRIST_ACT_STD4("4", "u")
        WRIST_ACT_STD4("8", "a")
        WRIST_ACT_STD4("12", "a")
        "rjmp 28f\n"
        "20:\n\t"
        WRIST_ACT_TENSION("0", "a", "sub", "sbc")   // tendon 1: radial + extension
        WRIST_ACT_TENSION("4", "a", "add", "adc")   // tendon 2: radial + flexion
        WRIST_ACT_TENSION("8", "u", "sub", "sbc")   // tendon 4: ulnar + extension
        WRIST_ACT_TENSION("12", "u", "add", "adc")  // tendon 5: ulnar + flexion
        WRIST_ACT_SORT  // the lowest: the lower base -| a1|, the highest: the higher base +| a1|
        "sbrc %D[b], 7\n\t"
        "rjmp 23f\n\t"
        WRIST_ACT_OP4("sub", "sbc", "a", "b") WRIST_ACT_SAT("a")
        WRIST_ACT_OP4("add", "adc", "u", "b") WRIST_ACT_SAT("u")
        "rjmp 24f\n"
        "23:\n\t"
        WRIST_ACT_OP4("add", "adc", "a", "b") WRIST_ACT_SAT("a")
        WRIST_ACT_OP4("sub", "sbc", "u", "b") WRIST_ACT_SAT("u")
        "24:\n\t"  // below tmin: every tension (and the highest) up by tmin - lowest (wrapping as the C's)
        WRIST_ACT_LD4("b")
        WRIST_ACT_OP4("cp ", "cpc", "a", "b")
        "brlt 26f\n\t"
        "rjmp 25f\n"
        "26:\n\t"
        WRIST_ACT_OP4("sub", "sbc", "b", "a")
        WRIST_ACT_LDD4("t", "0") WRIST_ACT_OP4("add", "adc", "t", "b") WRIST_ACT_SAT("t") WRIST_ACT_STD4("0", "t")
        WRIST_ACT_LDD4("t", "4") WRIST_ACT_OP4("add", "adc", "t", "b") WRIST_ACT_SAT("t") WRIST_ACT_STD4("4", "t")
        WRIST_ACT_LDD4("t", "8") WRIST_ACT_OP4("add", "adc", "t", "b") WRIST_ACT_SAT("t") WRIST_ACT_STD4("8", "t")
        WRIST_ACT_LDD4("t", "12") WRIST_ACT_OP4("add", "adc", "t", "b") WRIST_ACT_SAT("t") WRIST_ACT_STD4("12", "t")
        WRIST_ACT_OP4("add", "adc", "u", "b") WRIST_ACT_SAT("u")
        "inc  %[f]\n"
        "25:\n\t"  // above tmax: clipped
        WRIST_ACT_LD4("b")
        WRIST_ACT_OP4("cp ", "cpc", "b", "u")
        "brlt 27f\n\t"
        "rjmp 28f\n"
        "27:\n\t"
        WRIST_ACT_LDD4("t", "0") WRIST_ACT_OP4("cp ", "cpc", "b", "t") "brge 3f\n\t" WRIST_ACT_STD4("0", "b") "3:\n\t"
        WRIST_ACT_LDD4("t", "4") WRIST_ACT_OP4("cp ", "cpc", "b", "t") "brge 3f\n\t" WRIST_ACT_STD4("4", "b") "3:\n\t"
        WRIST_ACT_LDD4("t", "8") WRIST_ACT_OP4("cp ", "cpc", "b", "t") "brge 3f\n\t" WRIST_ACT_STD4("8", "b") "3:\n\t"
        WRIST_ACT_LDD4("t", "12") WRIST_ACT_OP4("cp ", "cpc", "b", "t") "brge 3f\n\t" WRIST_ACT_STD4("12", "b") "3:\n\t"
        "set\n\t"
        "bld  %[f], 1\n"
        "28:"
        : [a] "+r"(a), [b] "+r"(b), [u] "=&r"(u), [t] "=&r"(t), [f] "=&d"(f), "+x"(x)
        : "z"(tension)
        : "memory");
    return f;
}
#undef WRIST_ACT_SAT
#undef WRIST_ACT_OP4
#undef WRIST_ACT_MOV4
#undef WRIST_ACT_LD4
#undef WRIST_ACT_LDD4
#undef WRIST_ACT_STD4
#undef WRIST_ACT_TENSION
#undef WRIST_ACT_SORT
#else
__attribute__((always_inline)) inline uint8_t act_tensions(const gen::Params& p, Force u0, Force u1, Force tension[kMotors]) {
    return act_tensions_c(p, u0, u1, tension);
}
#endif


namespace detail {

// The acceleration limit in Q8.8 for act_steps's braking test: amax >> 8 clamped to [1, 32767]
// (accel_q88_c: the portable C++, on the AVR the reference of the assembly, tests/test_avr_glue.py).
__attribute__((always_inline)) inline int16_t accel_q88_c(int32_t amax) {
    return static_cast<int16_t>(clamp32(sar32<8>(amax), 1, 32767));
}
__attribute__((always_inline)) inline int16_t accel_q88(int32_t amax) {
#if defined(__AVR__)
    // from amax's bytes: negative or below 2^8 -> 1, from 2^23 -> 32767, else bytes 2:1
    uint16_t a;
    __asm__("mov  %A[a], %B[x]\n\t"
            "mov  %B[a], %C[x]\n\t"
            "sbrc %D[x], 7\n\t"
            "rjmp 1f\n\t"
            "tst  %D[x]\n\t"
            "brne 2f\n\t"
            "sbrc %B[a], 7\n\t"
            "rjmp 2f\n\t"
            "cp   %A[a], __zero_reg__\n\t"
            "cpc  %B[a], __zero_reg__\n\t"
            "brne 3f\n"
            "1:\n\t"
            "clr  %B[a]\n\t"
            "clr  %A[a]\n\t"
            "inc  %A[a]\n\t"
            "rjmp 3f\n"
            "2:\n\t"
            "clr  %A[a]\n\t"
            "dec  %A[a]\n\t"
            "mov  %B[a], %A[a]\n\t"
            "lsr  %B[a]\n"
            "3:"
            : [a] "=&r"(a)
            : [x] "r"(amax));
    return static_cast<int16_t>(a);
#else
    return accel_q88_c(amax);
#endif
}

// A motor's shortfall in whole microsteps: act_steps's, the difference of the target's and the
// position's high words (within a step of the exact one, no bias on average; a step is 0.008 N of
// force at the default config), clipped to [-1024, 1023] (8.5 N of tension at the default config;
// the high byte's range) so that the sums below stay within +-4094 and their forces (a K<21>
// coefficient) in 32 bits.
// Every spool target lies within +-5,422 microsteps at the default config (T - T_pre within
// +-32 N, the path change within the grid's) and positions follow targets, so the difference
// is far from wrapping; in a state beyond, it wraps, and the force stays clipped.
__attribute__((always_inline)) inline int16_t short_steps(int16_t d) {
    return d > 1023 ? int16_t{1023} : (d < -1024 ? int16_t{-1024} : d);
}

// u less the force of `steps` microsteps of shortfall (|steps| <= 4094), clipped to
// [sat_neg32(fmax), fmax] (fmax: force_max, cos_step: act_cos_per_step), into u. Returns 1 when u may
// changed, 0 when it has not. (The tick's delivered forces, detail::deliver2 in controller.h, are
// these steps in assembly: tests/test_avr_glue.py checks them against deliver2_c, which calls this.)
__attribute__((always_inline)) inline uint8_t less_steps_c(Force& u, int16_t steps, int16_t cos_step, int32_t fmax) {
    static_assert(0 + 21 + 3 == 24, "microsteps times K<21> N, three bits up to Q7_24");
    // the three bits on steps (8 |steps| <= 32752: a 16-bit shift) instead of on the product
    const int16_t steps8 = static_cast<int16_t>(static_cast<uint16_t>(steps) << 3);
    const int32_t s = mul_ss16(steps8, cos_step);
    const int32_t d = clamp32(sat_sub32(u.raw, s), sat_neg32(fmax), fmax);
    const uint8_t changed = d != u.raw ? 1u : 0u;
    u = Force{d};
    return changed;
}

}  // namespace detail

// The shortfalls' sums for the forces (su: the ulnar axis's, sf: the flexion axis's), each
// motor's clipped (short_steps). (Inline: the tick calls it on the ticks a motor was limited.)
__attribute__((always_inline)) inline void act_shortfalls(const int16_t shortfall[kMotors], int16_t& su_out,
                                                          int16_t& sf_out) {
    // the tendons' cosines (1, 2, 4, 5 at 225, 135, 315, 45 deg) have the signs -, -, +, +; sines -, +, -, +
#if defined(__AVR__)
    // short_steps of motors 0, 3 into a, b (Z: the shortfalls, by displacement), p = r3 - r0; of
    // motors 1, 2 the same, q = r2 - r1; then su = p + q, sf = p - q (the same sums as the C's)
    int16_t su, sf, a, b;
    uint8_t t;
#define WRIST_SHORT(R, I)                \
    "ldd  %A[" R "], Z+2*" #I "\n\t"      \
    "ldd  %B[" R "], Z+2*" #I "+1\n\t"    \
    "mov  %[t], %B[" R "]\n\t"            \
    "subi %[t], 0xFC\n\t"                \
    "cpi  %[t], 8\n\t"                   \
    "brlo 1f\n\t"                        \
    "ldi  %A[" R "], 0xFF\n\t"            \
    "sbrc %B[" R "], 7\n\t"               \
    "rjmp 2f\n\t"                        \
    "ldi  %B[" R "], 0x03\n\t"            \
    "rjmp 1f\n"                           \
    "2:\n\t"                             \
    "ldi  %A[" R "], 0x00\n\t"            \
    "ldi  %B[" R "], 0xFC\n"               \
    "1:\n\t"
    __asm__(
        WRIST_SHORT("a", 0)
        WRIST_SHORT("b", 3)
        "movw %A[su], %A[b]\n\t"  // su = p = r3 - r0
        "sub  %A[su], %A[a]\n\t"
        "sbc  %B[su], %B[a]\n\t"
        WRIST_SHORT("a", 1)
        WRIST_SHORT("b", 2)
        "sub  %A[b], %A[a]\n\t"  // b = q = r2 - r1
        "sbc  %B[b], %B[a]\n\t"
        "movw %A[sf], %A[su]\n\t"
        "add  %A[su], %A[b]\n\t"
        "adc  %B[su], %B[b]\n\t"
        "sub  %A[sf], %A[b]\n\t"
        "sbc  %B[sf], %B[b]"
        : [su] "=&r"(su), [sf] "=&r"(sf), [a] "=&d"(a), [b] "=&d"(b), [t] "=&d"(t)
        : "z"(shortfall), "m"(*(const int16_t(*)[kMotors])shortfall));
#undef WRIST_SHORT
#else
    const int16_t r0 = detail::short_steps(shortfall[0]), r1 = detail::short_steps(shortfall[1]);
    const int16_t r2 = detail::short_steps(shortfall[2]), r3 = detail::short_steps(shortfall[3]);
    const int16_t su = static_cast<int16_t>((r2 + r3) - (r0 + r1));
    const int16_t sf = static_cast<int16_t>((r1 + r3) - (r0 + r2));
#endif
    su_out = su;
    sf_out = sf;
}

// The forces (u_ulnar, u_flexion) that the motors' planned positions deliver where the law
// asked for u: less the shortfall of each motor its speed or acceleration limit held back (a
// spool d microsteps short of its target carries d k_t / steps_per_m less tension), clipped to
// +-force_max. For one act_steps call (its shortfall). Returns which forces may have
// changed (bit a for u[a]; a clear bit: u[a] is as it was; an axis whose shortfalls cancel, as the
// flexion axis's in an ulnar move, where paired tendons lag alike, keeps its force). The tick's
// path is detail::deliver2 (controller.h: the same values, with the force ring's amends); this one
// is the actuation's own, which tests/native/actuation_check.cpp's checksum pins.
__attribute__((always_inline)) inline uint8_t act_delivered(const gen::Params& p, const int16_t shortfall[kMotors],
                                                           Force u[2]) {
    int16_t su, sf;
    act_shortfalls(shortfall, su, sf);
    const int16_t cos_step = p.act_cos_per_step.raw;
    const int32_t fmax = p.force_max.raw;
    const uint8_t changed = detail::less_steps_c(u[0], su, cos_step, fmax);
    return static_cast<uint8_t>(changed | (detail::less_steps_c(u[1], sf, cos_step, fmax) << 1));
}

}  // namespace wrist
