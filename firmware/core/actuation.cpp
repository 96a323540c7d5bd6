// The per-tick path: speed over size (avr-gcc -Os keeps the fixed-point helpers out of line).
#pragma GCC optimize("O2")
#include "actuation.h"

#include <stddef.h>

namespace wrist {

void act_reset(MotorState m[kMotors]) {
    for (int i = 0; i < kMotors; ++i) {
        m[i].pos = Steps{0};
        m[i].vel = Steps{0};
    }
    act_params_changed();
}

namespace {

// min(|x| >> 8, 32767) of a nonnegative-valued 32-bit magnitude u (u = |x| as unsigned, so
// |INT32_MIN| = 2^31 saturates as sat_neg32's 2^31 - 1 does): from the high bytes, no 32-bit compare.
__attribute__((always_inline)) inline int16_t q88_sat(uint32_t u) {
    const uint8_t b3 = static_cast<uint8_t>(u >> 24), b2 = static_cast<uint8_t>(u >> 16);
    if (b3 != 0 || (b2 & 0x80) != 0) return 32767;
    return static_cast<int16_t>(static_cast<uint16_t>(u >> 8));
}

// The per-tick constants of the four motors, from the params. On the AVR a static that the
// assembly below reads by its address (lds: no pointer register held), at these offsets.
struct Limits {
    int16_t a8;          // the acceleration limit in Q8.8, clamped to [1, 32767]
    int32_t amax, vmax;  // >= 0 (positive in the config)
    int32_t pre;         // T_pre
    int16_t per_n, per_m;
};
#if defined(__AVR__)
static_assert(offsetof(Limits, amax) == 2 && offsetof(Limits, vmax) == 6 && offsetof(Limits, pre) == 10 &&
                  offsetof(Limits, per_n) == 14 && offsetof(Limits, per_m) == 16,
              "the assembly's reads");
Limits g_lim;  // act_steps's, derived from the params when they may have changed (limits_kept)
#endif

// The spool target of a tendon in Q15_16 microsteps: s = (T - T_pre) / k_t - dl, from two 16 x 16
// products: T - T_pre in Q10 (+-32 N, LSB 0.98 mN: 0.08 microsteps; the generator refuses a
// config whose tension span does not fit) and dl in the table's m * 2^21.
__attribute__((always_inline)) inline int32_t target_of(const Limits& L, Force tension, int16_t dl21) {
    static_assert(10 + 7 - 16 == 1 && gen::kDlFracBits - 3 - 16 == 2, "the product shifts below");
#if defined(__AVR__)
    // The C below: x = T - T_pre; t10 (x's bytes 2, 3 after two bits left, or the saturated end) times
    // per_n into R (the hardware's signed multiplies: their operands in r16..r23), dl times per_m
    // into x (unsigned byte products and mul_ss16's sign corrections), R / 2 - x / 4.
    int32_t x = tension.raw, R;
    int16_t k;
    uint8_t z;
    (void)L;
    __asm__(
        "lds  %A[k], %[lim]+10\n\t"
        "lds  %B[k], %[lim]+11\n\t"
        "sub  %A[x], %A[k]\n\t"
        "sbc  %B[x], %B[k]\n\t"
        "lds  %A[k], %[lim]+12\n\t"
        "lds  %B[k], %[lim]+13\n\t"
        "sbc  %C[x], %A[k]\n\t"
        "sbc  %D[x], %B[k]\n\t"
        // x >> 14 fits 16 bits iff x's top three bits agree
        "mov  %A[k], %D[x]\n\t"
        "lsl  %A[k]\n\t"
        "eor  %A[k], %D[x]\n\t"
        "andi %A[k], 0xC0\n\t"
        "breq 1f\n\t"
        "bst  %D[x], 7\n\t"
        "clr  %C[x]\n\t"
        "clr  %D[x]\n\t"
        "brts 2f\n\t"
        "dec  %C[x]\n\t"
        "dec  %D[x]\n\t"
        "lsr  %D[x]\n\t"
        "rjmp 3f\n"
        "2:\n\t"
        "sec\n\t"
        "ror  %D[x]\n\t"
        "rjmp 3f\n"
        "1:\n\t"
        "lsl  %B[x]\n\t"
        "rol  %C[x]\n\t"
        "rol  %D[x]\n\t"
        "lsl  %B[x]\n\t"
        "rol  %C[x]\n\t"
        "rol  %D[x]\n"
        "3:\n\t"  // R = t10 per_n (t10 = %D[x]:%C[x]; signed 16 x 16: the high x low products by
        // mulsu, sign-extended by sbc)
        "lds  %A[k], %[lim]+14\n\t"
        "lds  %B[k], %[lim]+15\n\t"
        "clr  %[z]\n\t"
        "muls %D[x], %B[k]\n\t"
        "movw %C[R], r0\n\t"
        "mul  %C[x], %A[k]\n\t"
        "movw %A[R], r0\n\t"
        "mulsu %D[x], %A[k]\n\t"
        "sbc  %D[R], %[z]\n\t"
        "add  %B[R], r0\n\t"
        "adc  %C[R], r1\n\t"
        "adc  %D[R], %[z]\n\t"
        "mulsu %B[k], %C[x]\n\t"
        "sbc  %D[R], %[z]\n\t"
        "add  %B[R], r0\n\t"
        "adc  %C[R], r1\n\t"
        "adc  %D[R], %[z]\n\t"
        // x = dl per_m (unsigned byte products and the sign corrections of mul_ss16: dl's register
        // is the compiler's)
        "lds  %A[k], %[lim]+16\n\t"
        "lds  %B[k], %[lim]+17\n\t"
        "mul  %A[d], %A[k]\n\t"
        "movw %A[x], r0\n\t"
        "mul  %B[d], %B[k]\n\t"
        "movw %C[x], r0\n\t"
        "mul  %B[d], %A[k]\n\t"
        "add  %B[x], r0\n\t"
        "adc  %C[x], r1\n\t"
        "adc  %D[x], %[z]\n\t"
        "mul  %A[d], %B[k]\n\t"
        "add  %B[x], r0\n\t"
        "adc  %C[x], r1\n\t"
        "adc  %D[x], %[z]\n\t"
        "clr  r1\n\t"
        "sbrs %B[d], 7\n\t"
        "rjmp 6f\n\t"
        "sub  %C[x], %A[k]\n\t"
        "sbc  %D[x], %B[k]\n"
        "6:\n\t"
        "sbrs %B[k], 7\n\t"
        "rjmp 7f\n\t"
        "sub  %C[x], %A[d]\n\t"
        "sbc  %D[x], %B[d]\n"
        "7:\n\t"  // R / 2 - x / 4 (arithmetic shifts)
        "asr  %D[R]\n\t"
        "ror  %C[R]\n\t"
        "ror  %B[R]\n\t"
        "ror  %A[R]\n\t"
        "asr  %D[x]\n\t"
        "ror  %C[x]\n\t"
        "ror  %B[x]\n\t"
        "ror  %A[x]\n\t"
        "asr  %D[x]\n\t"
        "ror  %C[x]\n\t"
        "ror  %B[x]\n\t"
        "ror  %A[x]\n\t"
        "sub  %A[R], %A[x]\n\t"
        "sbc  %B[R], %B[x]\n\t"
        "sbc  %C[R], %C[x]\n\t"
        "sbc  %D[R], %D[x]"
        : [x] "+a"(x), [R] "=&r"(R), [k] "=&a"(k), [z] "=&r"(z)
        : [d] "r"(dl21), [lim] "i"(&g_lim)
        : "r0");
    return R;
#else
    const int32_t x = tension.raw - L.pre;  // T, T_pre in [0, 128) N
    // x >> 14 fits 16 bits iff x's top three bits agree: (top byte + 0x20) mod 256 < 0x40
    const uint8_t top = static_cast<uint8_t>(static_cast<uint32_t>(x) >> 24);
    int16_t t10;
    if (static_cast<uint8_t>(top + 0x20) >= 0x40) {
        t10 = static_cast<int8_t>(top) < 0 ? -32768 : 32767;
    } else {
        t10 = static_cast<int16_t>(sar32<24 - 10>(x));
    }
    return sar32<1>(mul_ss16(t10, L.per_n)) - sar32<2>(mul_ss16(dl21, L.per_m));
#endif
}

#if defined(__AVR__)
// S = X, negated when vel (V) is negative (so |X| when X has vel's sign, as the braking test's
// operands do); then min(S >> 8, 32767) (q88_sat) in %B[S], %C[S]. Labels 4..6.
#define WRIST_MAG_Q88(X)               \
    "movw %A[S], %A[" X "]\n\t"        \
    "movw %C[S], %C[" X "]\n\t"        \
    "sbrs %D[V], 7\n\t"               \
    "rjmp 4f\n\t"                     \
    "clr  %A[S]\n\t"                  \
    "clr  %B[S]\n\t"                  \
    "clr  %C[S]\n\t"                  \
    "clr  %D[S]\n\t"                  \
    "sub  %A[S], %A[" X "]\n\t"        \
    "sbc  %B[S], %B[" X "]\n\t"        \
    "sbc  %C[S], %C[" X "]\n\t"        \
    "sbc  %D[S], %D[" X "]\n"          \
    "4:\n\t"                          \
    "tst  %D[S]\n\t"                  \
    "brne 5f\n\t"                     \
    "sbrs %C[S], 7\n\t"               \
    "rjmp 6f\n"                        \
    "5:\n\t"                          \
    "clr  %B[S]\n\t"                  \
    "dec  %B[S]\n\t"                  \
    "clr  %C[S]\n\t"                  \
    "dec  %C[S]\n\t"                  \
    "lsr  %C[S]\n"                     \
    "6:\n\t"
#endif

// One motor: move towards its target within the speed and acceleration limits; short_out: the
// target's high word less the new position's (its whole microsteps short, act_delivered's input);
// twin (only if MaybeTwin): leave the next motor of the array (&s + 1) in the same state, and its
// step count and shortfall (&steps + 1, &short_out + 1) the same (stored from the registers they
// are made in). The braking test (already too fast to stop within the distance left,
// v^2 >= 2 a |d|) in Q8.8, so that both products are 16x16 -> 32 bits.
template <bool MaybeTwin>
__attribute__((always_inline)) inline uint8_t motor_step(const Limits& L, Force tension, int16_t dl21, MotorState& s,
                                                         int32_t& steps, int16_t& short_out, bool twin) {
    const int32_t target = target_of(L, tension, dl21);
#if defined(__AVR__)
    // The C below, in registers: d = target - pos (saturating); V = vel; S, Q scratch; F the flags
    // (set by bit; still 0 in the braking test, which uses it as the zero of its carries). The
    // magnitudes of vel and d are negated by vel's sign (d's: the test needs them of one sign).
    static_assert(kActAccel == 1 << 3 && kActSpeed == 1 << 2, "the flags' bits below");
    int32_t r = target, V, S, Q;
    int16_t h;
    uint8_t F;
    __asm__(
        "clr  %[F]\n\t"
        "movw %A[h], %C[r]\n\t"  // h = the target's high word
        "ld   %A[S], Z\n\t"
        "ldd  %B[S], Z+1\n\t"
        "ldd  %C[S], Z+2\n\t"
        "ldd  %D[S], Z+3\n\t"
        "sub  %A[r], %A[S]\n\t"
        "sbc  %B[r], %B[S]\n\t"
        "sbc  %C[r], %C[S]\n\t"
        "sbc  %D[r], %D[S]\n\t" WRIST_SAT_TAIL "\n\t"
        // Z: d = 0 (the sbc chain's; a saturated d, nonzero, leaves it clear)
        "ldd  %A[V], Z+4\n\t"
        "ldd  %B[V], Z+5\n\t"
        "ldd  %C[V], Z+6\n\t"
        "ldd  %D[V], Z+7\n\t"
        "breq 16f\n\t"
        // moving towards the target: vel, d nonzero and of one sign
        "mov  %A[Q], %A[V]\n\t"
        "or   %A[Q], %B[V]\n\t"
        "or   %A[Q], %C[V]\n\t"
        "or   %A[Q], %D[V]\n\t"
        "breq 3f\n\t"
        "mov  %A[Q], %D[V]\n\t"
        "eor  %A[Q], %D[r]\n\t"
        "brpl 13f\n"
        "3:\n\t"  // not: S = amax
        "lds  %A[S], %[lim]+2\n\t"
        "lds  %B[S], %[lim]+3\n\t"
        "lds  %C[S], %[lim]+4\n\t"
        "lds  %D[S], %[lim]+5\n\t"
        "rjmp 7f\n"
        "16:\n\t"  // d = 0: at rest (vel = 0) on the target stays so, the state as it is (the twin's too:
        // it is this one's), r = pos (still in S); else as above
        "mov  %A[Q], %A[V]\n\t"
        "or   %A[Q], %B[V]\n\t"
        "or   %A[Q], %C[V]\n\t"
        "or   %A[Q], %D[V]\n\t"
        "brne 3b\n\t"
        "movw %A[r], %A[S]\n\t"
        "movw %C[r], %C[S]\n\t"
        "rjmp 17f\n"
        "13:\n\t"  // S = |vel|; v8 = min(S >> 8, 32767) in %B[S], %C[S]; Q = v8^2
        WRIST_MAG_Q88("V")
        "mul  %B[S], %B[S]\n\t"
        "movw %A[Q], r0\n\t"
        "mul  %C[S], %C[S]\n\t"
        "movw %C[Q], r0\n\t"
        "mul  %B[S], %C[S]\n\t"
        "add  %B[Q], r0\n\t"
        "adc  %C[Q], r1\n\t"
        "adc  %D[Q], %[F]\n\t"
        "add  %B[Q], r0\n\t"
        "adc  %C[Q], r1\n\t"
        "adc  %D[Q], %[F]\n\t"
        // S = |d|; d8 the same way
        WRIST_MAG_Q88("r")
        // Q -= a8 (2 d8) by its partial products (a8 in %A[S], %D[S]; 2 d8 < 2^16: all unsigned):
        // v8^2 < 2^30 and 2 a8 d8 < 2^31, so Q's sign is the test's (v8^2 < 2 a8 d8); vel stays in V
        "lsl  %B[S]\n\t"
        "rol  %C[S]\n\t"
        "lds  %A[S], %[lim]\n\t"
        "lds  %D[S], %[lim]+1\n\t"
        "mul  %A[S], %B[S]\n\t"
        "sub  %A[Q], r0\n\t"
        "sbc  %B[Q], r1\n\t"
        "sbc  %C[Q], %[F]\n\t"
        "sbc  %D[Q], %[F]\n\t"
        "mul  %A[S], %C[S]\n\t"
        "sub  %B[Q], r0\n\t"
        "sbc  %C[Q], r1\n\t"
        "sbc  %D[Q], %[F]\n\t"
        "mul  %D[S], %B[S]\n\t"
        "sub  %B[Q], r0\n\t"
        "sbc  %C[Q], r1\n\t"
        "sbc  %D[Q], %[F]\n\t"
        "mul  %D[S], %C[S]\n\t"
        "sub  %C[Q], r0\n\t"
        "sbc  %D[Q], r1\n\t"
        "clr  r1\n\t"
        "lds  %A[S], %[lim]+2\n\t"
        "lds  %B[S], %[lim]+3\n\t"
        "lds  %C[S], %[lim]+4\n\t"
        "lds  %D[S], %[lim]+5\n\t"
        "sbrc %D[Q], 7\n\t"
        "rjmp 7f\n\t"
        // braking: v = vel -+ amax (one of the acceleration limits, so their test would pass)
        "movw %A[r], %A[V]\n\t"
        "movw %C[r], %C[V]\n\t"
        "sbrc %D[V], 7\n\t"
        "rjmp 8f\n\t"
        "sub  %A[r], %A[S]\n\t"
        "sbc  %B[r], %B[S]\n\t"
        "sbc  %C[r], %C[S]\n\t"
        "sbc  %D[r], %D[S]\n\t"
        "rjmp 9f\n"
        "8:\n\t"
        "add  %A[r], %A[S]\n\t"
        "adc  %B[r], %B[S]\n\t"
        "adc  %C[r], %C[S]\n\t"
        "adc  %D[r], %D[S]\n\t"
        "rjmp 9f\n"
        "7:\n\t"  // v = clamp(d, vel - amax, vel + amax)
        "movw %A[Q], %A[V]\n\t"
        "movw %C[Q], %C[V]\n\t"
        "sub  %A[Q], %A[S]\n\t"
        "sbc  %B[Q], %B[S]\n\t"
        "sbc  %C[Q], %C[S]\n\t"
        "sbc  %D[Q], %D[S]\n\t"
        "cp   %A[r], %A[Q]\n\t"
        "cpc  %B[r], %B[Q]\n\t"
        "cpc  %C[r], %C[Q]\n\t"
        "cpc  %D[r], %D[Q]\n\t"
        "brge 10f\n\t"
        "movw %A[r], %A[Q]\n\t"
        "movw %C[r], %C[Q]\n\t"
        "set\n\tbld  %[F], %[acc]\n\t"
        "rjmp 9f\n"
        "10:\n\t"
        "movw %A[Q], %A[V]\n\t"
        "movw %C[Q], %C[V]\n\t"
        "add  %A[Q], %A[S]\n\t"
        "adc  %B[Q], %B[S]\n\t"
        "adc  %C[Q], %C[S]\n\t"
        "adc  %D[Q], %D[S]\n\t"
        "cp   %A[Q], %A[r]\n\t"
        "cpc  %B[Q], %B[r]\n\t"
        "cpc  %C[Q], %C[r]\n\t"
        "cpc  %D[Q], %D[r]\n\t"
        "brge 9f\n\t"
        "movw %A[r], %A[Q]\n\t"
        "movw %C[r], %C[Q]\n\t"
        "set\n\tbld  %[F], %[acc]\n"
        "9:\n\t"  // v = clamp(v, -vmax, vmax) by v's sign (vmax >= 0): v > vmax, or v + vmax < 0 (no overflow)
        "lds  %A[S], %[lim]+6\n\t"
        "lds  %B[S], %[lim]+7\n\t"
        "lds  %C[S], %[lim]+8\n\t"
        "lds  %D[S], %[lim]+9\n\t"
        "sbrc %D[r], 7\n\t"
        "rjmp 11f\n\t"
        "cp   %A[S], %A[r]\n\t"
        "cpc  %B[S], %B[r]\n\t"
        "cpc  %C[S], %C[r]\n\t"
        "cpc  %D[S], %D[r]\n\t"
        "brge 12f\n\t"
        "movw %A[r], %A[S]\n\t"
        "movw %C[r], %C[S]\n\t"
        "set\n\tbld  %[F], %[spd]\n\t"
        "rjmp 12f\n"
        "11:\n\t"
        "add  %A[S], %A[r]\n\t"
        "adc  %B[S], %B[r]\n\t"
        "adc  %C[S], %C[r]\n\t"
        "adc  %D[S], %D[r]\n\t"
        "brpl 12f\n\t"
        "sub  %A[r], %A[S]\n\t"  // v - (v + vmax) = -vmax
        "sbc  %B[r], %B[S]\n\t"
        "sbc  %C[r], %C[S]\n\t"
        "sbc  %D[r], %D[S]\n\t"
        "set\n\tbld  %[F], %[spd]\n"
        "12:\n\t"  // vel = v; pos += v (saturating); the same into the twin (the next state)
        "std  Z+4, %A[r]\n\t"
        "std  Z+5, %B[r]\n\t"
        "std  Z+6, %C[r]\n\t"
        "std  Z+7, %D[r]\n\t"
        ".if %[mt]\n\t"
        "tst  %[tw]\n\t"
        "breq 14f\n\t"
        "std  Z+12, %A[r]\n\t"
        "std  Z+13, %B[r]\n\t"
        "std  Z+14, %C[r]\n\t"
        "std  Z+15, %D[r]\n"
        "14:\n\t"
        ".endif\n\t"
        "ld   %A[S], Z\n\t"
        "ldd  %B[S], Z+1\n\t"
        "ldd  %C[S], Z+2\n\t"
        "ldd  %D[S], Z+3\n\t"
        "add  %A[r], %A[S]\n\t"
        "adc  %B[r], %B[S]\n\t"
        "adc  %C[r], %C[S]\n\t"
        "adc  %D[r], %D[S]\n\t" WRIST_SAT_TAIL "\n\t"
        "st   Z, %A[r]\n\t"
        "std  Z+1, %B[r]\n\t"
        "std  Z+2, %C[r]\n\t"
        "std  Z+3, %D[r]\n\t"
        ".if %[mt]\n\t"
        "tst  %[tw]\n\t"
        "breq 15f\n\t"
        "std  Z+8, %A[r]\n\t"
        "std  Z+9, %B[r]\n\t"
        "std  Z+10, %C[r]\n\t"
        "std  Z+11, %D[r]\n"
        "15:\n\t"
        ".endif\n"
        "17:\n\t"  // the shortfall: h less the position's high word
        "sub  %A[h], %C[r]\n\t"
        "sbc  %B[h], %D[r]"
        : [r] "+r"(r), [V] "=&r"(V), [S] "=&r"(S), [Q] "=&r"(Q), [F] "=&r"(F), [h] "=&r"(h)
        : "z"(&s), [tw] "r"(static_cast<uint8_t>(twin)), [mt] "n"(MaybeTwin ? 1 : 0), [lim] "i"(&g_lim), [acc] "n"(3), [spd] "n"(2)
        : "r0", "memory");
    static_assert(sizeof(MotorState) == 8, "the twin at Z+8");
    short_out = h;
    if (MaybeTwin && twin) (&short_out)[1] = h;
    steps = rshr32<16>(r);
    if (MaybeTwin && twin) (&steps)[1] = steps;
    return F;
#else
    uint8_t flags = 0;
    const int32_t vel = s.vel.raw, amax = L.amax;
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
        const int16_t v8 = q88_sat(uv), d8 = q88_sat(ud);
        // a8 in [1, 32767], d8 in [0, 32767]: 2 a8 d8 < 2^31, no saturation
        if (static_cast<uint32_t>(mul_ss16(v8, v8)) >= (static_cast<uint32_t>(mul_ss16(L.a8, d8)) << 1)) {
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
    const int32_t vmax = L.vmax;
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
    short_out = static_cast<int16_t>(static_cast<uint16_t>(detail::high_word(target) - detail::high_word(pos)));
    if (MaybeTwin && twin) {
        (&s)[1] = s;
        (&steps)[1] = steps;
        (&short_out)[1] = short_out;
    }
    return flags;
#endif
}
#if defined(__AVR__)
#undef WRIST_MAG_Q88
#endif

// m[1] in m[0]'s state (position and velocity)
__attribute__((always_inline)) inline bool same_state(const MotorState* m) {
#if defined(__AVR__)
    // their eight bytes compared in one cp/cpc chain by Z with displacements (avr-gcc's code
    // walks the states by X with adiw/sbiw: 56 cycles a pair, 43 here)
    static_assert(sizeof(MotorState) == 8, "m[1] at Z + 8");
    uint8_t a, b, r;
#define WRIST_SAME(OP, I) "ldd  %[a], Z+" #I "\n\t" "ldd  %[b], Z+8+" #I "\n\t" OP "  %[a], %[b]\n\t"
    __asm__(WRIST_SAME("cp ", 0) WRIST_SAME("cpc", 1) WRIST_SAME("cpc", 2) WRIST_SAME("cpc", 3)
            WRIST_SAME("cpc", 4) WRIST_SAME("cpc", 5) WRIST_SAME("cpc", 6) WRIST_SAME("cpc", 7)
            "ldi  %[r], 0\n\t"
            "brne 1f\n\t"
            "ldi  %[r], 1\n"
            "1:"
            : [a] "=&r"(a), [b] "=&r"(b), [r] "=&d"(r)
            : "z"(m), "m"(*reinterpret_cast<const MotorState(*)[2]>(m)));
#undef WRIST_SAME
    return r != 0;
#else
    return m[1].pos == m[0].pos && m[1].vel == m[0].vel;
#endif
}

// Tendons 1, 2 (and 4, 5) have the same tension and path change in one-axis runs (no flexion
// force, angle 0): a motor in the same state as its pair's then makes the same move, bit for bit.
__attribute__((always_inline)) inline uint8_t motor_pair(const Limits& L, const Force* tension, const int16_t* dl,
                                                         MotorState* m, int32_t* steps, int16_t* shortfall, bool one) {
    const bool same = one && same_state(m);
    uint8_t flags = motor_step<true>(L, tension[0], dl[0], m[0], steps[0], shortfall[0], same);
    if (!same) {  // (else the twin's step count, shortfall and flags are these)
        flags = static_cast<uint8_t>(flags | motor_step<false>(L, tension[1], dl[1], m[1], steps[1], shortfall[1], false));
    }
    return flags;
}

}  // namespace

void act_params_changed() {
#if defined(__AVR__)
    detail::g_act_limits_stale = true;
#endif
}

namespace {

// Both pairs of motors for the limiter's constants L.
__attribute__((always_inline)) inline uint8_t steps_of(const Limits& L, const Tables& t, const Force tension[kMotors],
                                                       Angle theta_u, Angle theta_f, MotorState m[kMotors],
                                                       int32_t steps[kMotors], int16_t shortfall[kMotors]) {
    int16_t dl[kMotors];
    tendon_dl21(theta_u, theta_f, t, dl);
    static_assert(kMotors == 4, "motors in pairs: tendons (1, 2), (4, 5)");
    // one axis: tendon_dl21 gives tendons 1, 2 (4, 5) the same path change when theta_f is 0
    const bool one = theta_f.raw == 0 && tension[1] == tension[0] && tension[3] == tension[2];
    const uint8_t flags = motor_pair(L, tension, dl, m, steps, shortfall, one);
    return static_cast<uint8_t>(flags | motor_pair(L, tension + 2, dl + 2, m + 2, steps + 2, shortfall + 2, one));
}

}  // namespace

#if defined(__AVR__)
namespace detail {

bool g_act_limits_stale = true;
DeliverConsts g_act_deliver;

void act_derive_limits(const gen::Params& p, bool kept) {
    g_lim = Limits{detail::accel_q88(p.act_amax.raw), p.act_amax.raw, p.act_vmax.raw, p.act_pre.raw,
                   p.act_steps_per_n.raw, p.act_steps_per_m.raw};
    g_act_deliver = DeliverConsts{p.act_cos_per_step.raw, p.force_max.raw};
    g_act_limits_stale = !kept;
}

}  // namespace detail

uint8_t act_steps(const Tables& t, const Force tension[kMotors], Angle theta_u, Angle theta_f, MotorState m[kMotors],
                  int32_t steps[kMotors], int16_t shortfall[kMotors]) {
    return steps_of(g_lim, t, tension, theta_u, theta_f, m, steps, shortfall);
}
#endif

uint8_t act_steps(const gen::Params& p, const Tables& t, const Force tension[kMotors], Angle theta_u,
                  Angle theta_f, MotorState m[kMotors], int32_t steps[kMotors], int16_t shortfall[kMotors],
                  bool limits_kept) {
#if defined(__AVR__)
    // the constants into their static when they may have changed (a call without limits_kept
    // leaves them stale: its p need not be the next call's)
    if (!limits_kept || detail::g_act_limits_stale) detail::act_derive_limits(p, limits_kept);
    return detail::act_steps_call(t, tension, theta_u, theta_f, m, steps, shortfall);
#else
    (void)limits_kept;
    const Limits L{detail::accel_q88(p.act_amax.raw), p.act_amax.raw, p.act_vmax.raw, p.act_pre.raw,
                   p.act_steps_per_n.raw, p.act_steps_per_m.raw};
    return steps_of(L, t, tension, theta_u, theta_f, m, steps, shortfall);
#endif
}

}  // namespace wrist
