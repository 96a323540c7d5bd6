// Fixed-point arithmetic of the firmware core: one named type per format, saturating.
//
// Formats (all stored in int32_t, value = raw * 2^-F):
//   Q3_28   angles (rad) and tendon lengths (m)      range +-8,    LSB 3.7e-9
//   Q7_24   rates (rad/s), forces and tensions (N)   range +-128,  LSB 6.0e-8
//   Q11_20  accelerations (rad/s^2), sliding var.    range +-2048, LSB 9.5e-7
//   Q15_16  generic, motor positions (steps)         range +-32768,LSB 1.5e-5
// Coefficients (gains, model constants) are int16_t mantissas with a fixed number of
// fractional bits per role: K<F>, value = raw * 2^-F (F may exceed 15 for small constants).
//
// Why: on the ATmega2560 a 32x32->64 product costs ~300 cycles, a 16x16->32 one ~20.
// Every product in the per-tick path is state (int32) x coefficient (int16), computed exactly
// from two 16x16->32 products (mulk below); no int64 and no float in the per-tick path.
//
// Rounding (stated and tested): every right shift rounds to nearest, ties towards +infinity,
// i.e. result = floor(exact + 1/2). Every operation saturates to [INT32_MIN, INT32_MAX]
// instead of wrapping. Identical bits on avr-g++ and host g++ (only int32/int16 arithmetic;
// right shifts of negative values are arithmetic on both compilers).
#pragma once
#include <stdint.h>

// A function the PIL bench times by its entry point (host/wristctl/pil.py MEASURED): kept out of
// line on the AVR; elsewhere the compiler may inline it (the SIL's speed).
#if defined(__AVR__)
#define WRIST_TIMED __attribute__((noinline))
#else
#define WRIST_TIMED
#endif

namespace wrist {

static_assert(sizeof(int32_t) == 4 && sizeof(int16_t) == 2, "fixed-point needs exact-width ints");

constexpr int32_t kI32Max = 2147483647;
constexpr int32_t kI32Min = -2147483647 - 1;

// ---- raw int32 helpers ---------------------------------------------------------------
// On the AVR the overflow tests are spelled out; elsewhere (the native build: SIL, tests) the
// compilers' overflow builtins give the same values in fewer instructions.
// On the AVR the overflow is the V flag of the last adc/sbc: four instructions and a branch,
// the saturated value only when it is taken (its sign is the opposite of the wrapped result's).
#if defined(__AVR__)
#define WRIST_SAT_TAIL                                                              \
    "brvc 1f\n\t"                                                                   \
    "bst  %D[r], 7\n\t"                                                             \
    "clr  %A[r]\n\t"                                                                \
    "clr  %B[r]\n\t"                                                                \
    "clr  %C[r]\n\t"                                                                \
    "clr  %D[r]\n\t"                                                                \
    "brtc 2f\n\t"                                                                   \
    "com  %A[r]\n\t"                                                                \
    "com  %B[r]\n\t"                                                                \
    "com  %C[r]\n\t"                                                                \
    "com  %D[r]\n\t"                                                                \
    "lsr  %D[r]\n\t"                                                                \
    "rjmp 1f\n"                                                                      \
    "2:\n\t"                                                                        \
    "sec\n\t"                                                                       \
    "ror  %D[r]\n"                                                                   \
    "1:"
#endif
inline int32_t sat_add32(int32_t a, int32_t b) {
#if defined(__AVR__)
    __asm__("add  %A[r], %A[b]\n\t"
            "adc  %B[r], %B[b]\n\t"
            "adc  %C[r], %C[b]\n\t"
            "adc  %D[r], %D[b]\n\t" WRIST_SAT_TAIL
            : [r] "+r"(a) : [b] "r"(b));
    return a;
#else
    int32_t r;
    if (__builtin_add_overflow(a, b, &r)) return a < 0 ? kI32Min : kI32Max;
    return r;
#endif
}
inline int32_t sat_sub32(int32_t a, int32_t b) {
#if defined(__AVR__)
    __asm__("sub  %A[r], %A[b]\n\t"
            "sbc  %B[r], %B[b]\n\t"
            "sbc  %C[r], %C[b]\n\t"
            "sbc  %D[r], %D[b]\n\t" WRIST_SAT_TAIL
            : [r] "+r"(a) : [b] "r"(b));
    return a;
#else
    int32_t r;
    if (__builtin_sub_overflow(a, b, &r)) return a < 0 ? kI32Min : kI32Max;
    return r;
#endif
}
inline int32_t sat_neg32(int32_t a) { return a == kI32Min ? kI32Max : -a; }
inline int32_t abs32(int32_t a) { return a < 0 ? sat_neg32(a) : a; }
inline int32_t clamp32(int32_t v, int32_t lo, int32_t hi) { return v < lo ? lo : (v > hi ? hi : v); }

// ---- constant shifts ---------------------------------------------------------------------
// avr-gcc 5.4 (-Os and -O2) turns a 32-bit shift by a constant that is not a multiple of 8 into
// a loop of 7 cycles a bit (a >> 14: ~100 cycles). These give the same values: whole bytes by
// register moves, the remaining 0..7 bits unrolled (4 cycles a bit; 6 for a 48-bit value).
template <int B>
__attribute__((always_inline)) inline int32_t sar_bits(int32_t a) {  // a >> B, 0 <= B < 8
    static_assert(B >= 0 && B < 8, "bit shift");
#if defined(__AVR__)
    __asm__(".rept %[b]\n\tasr %D[a]\n\tror %C[a]\n\tror %B[a]\n\tror %A[a]\n\t.endr"
            : [a] "+r"(a) : [b] "n"(B));
    return a;
#else
    return a >> B;
#endif
}
template <int B>
__attribute__((always_inline)) inline uint32_t shl_bits(uint32_t a) {  // a << B, 0 <= B < 8
    static_assert(B >= 0 && B < 8, "bit shift");
#if defined(__AVR__)
    __asm__(".rept %[b]\n\tlsl %A[a]\n\trol %B[a]\n\trol %C[a]\n\trol %D[a]\n\t.endr"
            : [a] "+r"(a) : [b] "n"(B));
    return a;
#else
    return a << B;
#endif
}
// floor(hi 2^B + lo / 2^(8-B)) for B = 1..3: hi shifted left by B bits, the top B bits of the
// byte lo shifted in (the byte below hi in a wider value).
template <int B>
__attribute__((always_inline)) inline int32_t shl_in_bits(int32_t hi, uint8_t lo) {
    static_assert(B >= 1 && B <= 3, "bit shift");
#if defined(__AVR__)
    __asm__(".rept %[b]\n\tlsl %[l]\n\trol %A[h]\n\trol %B[h]\n\trol %C[h]\n\trol %D[h]\n\t.endr"
            : [h] "+r"(hi), [l] "+r"(lo) : [b] "n"(B));
    return hi;
#else
    return static_cast<int32_t>(static_cast<uint32_t>(hi) << B) | static_cast<int32_t>(lo >> (8 - B));
#endif
}
// a >> S (arithmetic), 0 <= S < 32. S = 8q + r: whole bytes by register moves, then r bits right
// (4 cycles a bit) or, for r >= 5, one byte more and 8 - r bits back left (5 cycles a bit).
template <int S>
__attribute__((always_inline)) inline int32_t sar32(int32_t a) {
    static_assert(S >= 0 && S < 32, "shift out of range");
#if defined(__AVR__)
    constexpr int Q = S / 8, R = S % 8;
    if (R >= 5 && Q < 3) {
        const int32_t hi = Q == 2 ? (a >> 24) : Q == 1 ? (a >> 16) : (a >> 8);
        const uint8_t lo = static_cast<uint8_t>(static_cast<uint32_t>(a) >> (8 * Q));
        return shl_in_bits<(R >= 5 ? 8 - R : 1)>(hi, lo);
    }
    return sar_bits<R>(S >= 24 ? (a >> 24) : S >= 16 ? (a >> 16) : S >= 8 ? (a >> 8) : a);
#else
    return a >> S;  // (the byte moves above are the AVR's; elsewhere one shift is the value)
#endif
}
// a << S as unsigned (no saturation), 0 <= S < 32.
template <int S>
__attribute__((always_inline)) inline uint32_t shl32(uint32_t a) {
    static_assert(S >= 0 && S < 32, "shift out of range");
    return shl_bits<S % 8>(S >= 24 ? (a << 24) : S >= 16 ? (a << 16) : S >= 8 ? (a << 8) : a);
}
// Arithmetic right shift of the 48-bit value hi 2^16 + lo by B (0..7) bits, in place.
template <int B>
__attribute__((always_inline)) inline void sar48_bits(int32_t& hi, uint16_t& lo) {
    static_assert(B >= 0 && B < 8, "bit shift");
#if defined(__AVR__)
    __asm__(".rept %[b]\n\tasr %D[h]\n\tror %C[h]\n\tror %B[h]\n\tror %A[h]\n\tror %B[l]\n\tror %A[l]\n\t.endr"
            : [h] "+r"(hi), [l] "+r"(lo) : [b] "n"(B));
#else
    const int64_t v = (static_cast<int64_t>(hi) * 65536 + lo) >> B;
    hi = static_cast<int32_t>(v >> 16);
    lo = static_cast<uint16_t>(v & 0xFFFF);
#endif
}

// 16 x 16 -> 32 bit products: on the AVR inline with the hardware multiplier (about 20 cycles;
// avr-gcc 5.4 -Os often widens both operands in larger functions and calls the 32 x 32 routine,
// about 90 cycles).
// The AVR products use only the unsigned `mul` (any registers: avr-gcc then moves fewer values
// into r16-r23, which muls/mulsu need) and correct the signs afterwards: with A, B the operands
// read as unsigned, a b = A B - 2^16 ([a < 0] B + [b < 0] A) (mod 2^32).
#if defined(__AVR__)
// The unsigned 16 x 16 -> 32 product of the operands a, b into r (z: a zero register).
#define WRIST_MUL16U                     \
    "clr  %[z]\n\t"                      \
    "mul  %A[a], %A[b]\n\t"              \
    "movw %A[r], r0\n\t"                 \
    "mul  %B[a], %B[b]\n\t"              \
    "movw %C[r], r0\n\t"                 \
    "mul  %B[a], %A[b]\n\t"              \
    "add  %B[r], r0\n\t"                 \
    "adc  %C[r], r1\n\t"                 \
    "adc  %D[r], %[z]\n\t"               \
    "mul  %A[a], %B[b]\n\t"              \
    "add  %B[r], r0\n\t"                 \
    "adc  %C[r], r1\n\t"                 \
    "adc  %D[r], %[z]\n\t"
#endif
__attribute__((always_inline)) inline int32_t mul_ss16(int16_t a, int16_t b) {
#if defined(__AVR__)
    int32_t r;
    uint8_t z;
    __asm__(WRIST_MUL16U
            "sbrs %B[a], 7\n\t"
            "rjmp 1f\n\t"
            "sub  %C[r], %A[b]\n\t"
            "sbc  %D[r], %B[b]\n"
            "1:\n\t"
            "sbrs %B[b], 7\n\t"
            "rjmp 2f\n\t"
            "sub  %C[r], %A[a]\n\t"
            "sbc  %D[r], %B[a]\n"
            "2:\n\t"
            "clr  r1"
            : [r] "=&r"(r), [z] "=&r"(z)
            : [a] "r"(a), [b] "r"(b)
            : "r0");
    return r;
#else
    return static_cast<int32_t>(a) * static_cast<int32_t>(b);
#endif
}
// (a unsigned: only b's sign is corrected)
__attribute__((always_inline)) inline int32_t mul_us16(uint16_t a, int16_t b) {
#if defined(__AVR__)
    int32_t r;
    uint8_t z;
    __asm__(WRIST_MUL16U
            "sbrs %B[b], 7\n\t"
            "rjmp 1f\n\t"
            "sub  %C[r], %A[a]\n\t"
            "sbc  %D[r], %B[a]\n"
            "1:\n\t"
            "clr  r1"
            : [r] "=&r"(r), [z] "=&r"(z)
            : [a] "r"(a), [b] "r"(b)
            : "r0");
    return r;
#else
    return static_cast<int32_t>(a) * static_cast<int32_t>(b);
#endif
}

// (both unsigned: no sign correction)
__attribute__((always_inline)) inline uint32_t mul_uu16(uint16_t a, uint16_t b) {
#if defined(__AVR__)
    uint32_t r;
    uint8_t z;
    __asm__(WRIST_MUL16U "clr  r1" : [r] "=&r"(r), [z] "=&r"(z) : [a] "r"(a), [b] "r"(b) : "r0");
    return r;
#else
    return static_cast<uint32_t>(a) * b;
#endif
}

// a b / 2^15 rounded (ties up) as int16, for |b| < 2^15 (a Q15 fraction: the result is within
// |a|). On the AVR the product's bytes 1..3 shifted left once, the next bit added back.
__attribute__((always_inline)) inline int16_t mul_q15(int16_t a, int16_t b) {
#if defined(__AVR__)
    int32_t p = mul_ss16(a, b);
    int16_t r;
    __asm__("lsl  %B[p]\n\t"
            "rol  %C[p]\n\t"
            "rol  %D[p]\n\t"
            "lsl  %B[p]\n\t"
            "adc  %C[p], __zero_reg__\n\t"
            "adc  %D[p], __zero_reg__\n\t"
            "movw %A[r], %C[p]"
            : [p] "+r"(p), [r] "=r"(r));
    return r;
#else
    return static_cast<int16_t>((static_cast<int32_t>(a) * static_cast<int32_t>(b) + 16384) >> 15);
#endif
}

// Left shift of the 48-bit value hi 2^16 + lo by B (0..7) bits, in place (no overflow check).
template <int B>
__attribute__((always_inline)) inline void shl48_bits(int32_t& hi, uint16_t& lo) {
    static_assert(B >= 0 && B < 8, "bit shift");
#if defined(__AVR__)
    __asm__(".rept %[b]\n\tlsl %A[l]\n\trol %B[l]\n\trol %A[h]\n\trol %B[h]\n\trol %C[h]\n\trol %D[h]\n\t.endr"
            : [h] "+r"(hi), [l] "+r"(lo) : [b] "n"(B));
#else
    const uint64_t v = ((static_cast<uint64_t>(static_cast<uint32_t>(hi)) << 16) | lo) << B;
    hi = static_cast<int32_t>(static_cast<uint32_t>(v >> 16));
    lo = static_cast<uint16_t>(v & 0xFFFF);
#endif
}

// Left shift with saturation (s compile-time, 0..31).
template <int S>
inline int32_t sat_shl32(int32_t a) {
    static_assert(S >= 0 && S < 32, "shift out of range");
    if (S == 0) return a;
    if (a > (kI32Max >> S)) return kI32Max;
    if (a < (kI32Min >> S)) return kI32Min;
    return static_cast<int32_t>(shl32<S>(static_cast<uint32_t>(a)));
}
// Right shift rounding to nearest, ties up: floor(a / 2^S + 1/2). No overflow possible.
template <int S>
inline int32_t rshr32(int32_t a) {
    static_assert(S >= 0 && S < 32, "shift out of range");
    if (S == 0) return a;
    // (a >> S) + bit (S-1) of a: floor(a/2^S) plus 1 when the remainder is >= 2^(S-1).
    // (the bit is tested in its byte: avr-gcc turns a 32-bit mask test into a shift loop)
#if defined(__AVR__)
    // the last bit shifted out is left in the carry flag and added back (adc with r1 = 0)
    constexpr int Q = S / 8, R = S % 8;
    if (R == 0) {  // whole bytes: the rounding bit is the top bit of the byte below
        int32_t hi = Q == 3 ? (a >> 24) : Q == 2 ? (a >> 16) : (a >> 8);
        uint8_t lo = static_cast<uint8_t>(static_cast<uint32_t>(a) >> (8 * (Q - 1 < 0 ? 0 : Q - 1)));
        __asm__("lsl  %[l]\n\tadc  %A[h], __zero_reg__\n\tadc  %B[h], __zero_reg__\n\t"
                "adc  %C[h], __zero_reg__\n\tadc  %D[h], __zero_reg__"
                : [h] "+r"(hi), [l] "+r"(lo));
        return hi;
    }
    if (R <= 4 || Q == 3) {
        int32_t x = Q == 3 ? (a >> 24) : Q == 2 ? (a >> 16) : Q == 1 ? (a >> 8) : a;
        __asm__(".rept %[b]\n\tasr  %D[x]\n\tror  %C[x]\n\tror  %B[x]\n\tror  %A[x]\n\t.endr\n\t"
                "adc  %A[x], __zero_reg__\n\tadc  %B[x], __zero_reg__\n\t"
                "adc  %C[x], __zero_reg__\n\tadc  %D[x], __zero_reg__"
                : [x] "+r"(x) : [b] "n"(R));
        return x;
    }
    {  // R >= 5: one byte more, 8 - R bits back left, then the next bit of that byte rounds
        int32_t hi = Q == 2 ? (a >> 24) : Q == 1 ? (a >> 16) : (a >> 8);
        uint8_t lo = static_cast<uint8_t>(static_cast<uint32_t>(a) >> (8 * Q));
        __asm__(".rept %[b]\n\tlsl  %[l]\n\trol  %A[h]\n\trol  %B[h]\n\trol  %C[h]\n\trol  %D[h]\n\t.endr\n\t"
                "lsl  %[l]\n\tadc  %A[h], __zero_reg__\n\tadc  %B[h], __zero_reg__\n\t"
                "adc  %C[h], __zero_reg__\n\tadc  %D[h], __zero_reg__"
                : [h] "+r"(hi), [l] "+r"(lo) : [b] "n"(R >= 5 ? 8 - R : 1));
        return hi;
    }
#else
    constexpr int BIT = S > 0 ? S - 1 : 0;
    return (a >> S) + ((a >> BIT) & 1);
#endif
}

// ---- the formats -----------------------------------------------------------------------
template <int F>
struct Fx {
    static_assert(F >= 0 && F <= 30, "fractional bits out of range");
    static constexpr int frac = F;
    int32_t raw;
    static constexpr Fx from_raw(int32_t r) { return Fx{r}; }
};

using Q3_28 = Fx<28>;
using Q7_24 = Fx<24>;
using Q11_20 = Fx<20>;
using Q15_16 = Fx<16>;

// Semantic names used by the controller.
using Angle = Q3_28;   // rad
using Length = Q3_28;  // m (tendon lengths, spool positions)
using Rate = Q7_24;    // rad/s
using Force = Q7_24;   // N
using Accel = Q11_20;  // rad/s^2
using Sigma = Q11_20;  // sliding variable (rad/s for the smc, mixed units for the paper's)
using Steps = Q15_16;  // motor microsteps

template <int F> inline Fx<F> operator+(Fx<F> a, Fx<F> b) { return Fx<F>{sat_add32(a.raw, b.raw)}; }
template <int F> inline Fx<F> operator-(Fx<F> a, Fx<F> b) { return Fx<F>{sat_sub32(a.raw, b.raw)}; }
template <int F> inline Fx<F> operator-(Fx<F> a) { return Fx<F>{sat_neg32(a.raw)}; }
template <int F> inline bool operator<(Fx<F> a, Fx<F> b) { return a.raw < b.raw; }
template <int F> inline bool operator>(Fx<F> a, Fx<F> b) { return a.raw > b.raw; }
template <int F> inline bool operator==(Fx<F> a, Fx<F> b) { return a.raw == b.raw; }
template <int F> inline Fx<F> clamp(Fx<F> v, Fx<F> lo, Fx<F> hi) { return Fx<F>{clamp32(v.raw, lo.raw, hi.raw)}; }
template <int F> inline Fx<F> fabs_fx(Fx<F> v) { return Fx<F>{abs32(v.raw)}; }

// Format conversion: rounding (ties up) when bits are dropped, saturating when added.
template <int Fo, int Fi>
inline Fx<Fo> convert(Fx<Fi> x) {
    return Fx<Fo>{Fo >= Fi ? sat_shl32<(Fo >= Fi ? Fo - Fi : 0)>(x.raw) : rshr32<(Fi > Fo ? Fi - Fo : 0)>(x.raw)};
}

// ---- coefficients ---------------------------------------------------------------------------
template <int F>
struct K {
    static constexpr int frac = F;
    int16_t raw;
};

// x * k with the result in Fx<Fo>; S = Fi + Fk - Fo bits are dropped (0 <= S <= 31).
// Exact: x = xh 2^16 + xl (xh signed, xl in [0, 65535]), so x k = (xh k) 2^16 + xl k, two
// 16x16->32 products; then one rounding shift of the 48-bit sum, saturated to int32. Off the
// AVR, where a 64-bit product is one instruction, the same value from the 48-bit product itself.
template <int S>
inline int32_t mulk_raw(int32_t x, int16_t k) {
    static_assert(S >= 0 && S <= 31, "product shift out of range");
#if !defined(__AVR__)
    const int64_t p = static_cast<int64_t>(x) * static_cast<int64_t>(k);  // |p| < 2^46
    const int64_t q = S == 0 ? p : (p + (int64_t{1} << (S > 0 ? S - 1 : 0))) >> S;  // floor(p/2^S + 1/2)
    if (q > kI32Max) return kI32Max;
    if (q < kI32Min) return kI32Min;
    return static_cast<int32_t>(q);
#else
    // P = x k = hi 2^16 + lo exactly (two 16x16->32 products, |hi| <= 2^30); add 2^(S-1)
    // (rounding, ties up); shift the 48 bits right by S % 8 (unrolled), take 4 bytes at
    // S / 8 (register moves), saturate when the bytes above them are not the sign.
    const int16_t xh = static_cast<int16_t>(x >> 16);
    const uint16_t xl = static_cast<uint16_t>(static_cast<uint32_t>(x) & 0xFFFFu);
    const int32_t ph = mul_ss16(xh, k);  // |ph| <= 2^30
    const int32_t pl = mul_us16(xl, k);  // |pl| < 2^31
    int32_t hi = ph + (pl >> 16);
    uint16_t lo = static_cast<uint16_t>(static_cast<uint32_t>(pl) & 0xFFFFu);
    if (S >= 16) {  // only hi matters: floor(P' / 2^S) = floor(floor(P' / 2^16) / 2^(S-16))
        if (S == 16) {
            if (lo & 0x8000u) ++hi;
        } else {
            hi += static_cast<int32_t>(1) << (S > 16 ? S - 17 : 0);
        }
        return sar32<(S >= 16 ? S - 16 : 0)>(hi);
    }
    if (S >= 1) {  // + 2^(S-1)
        const uint16_t c = static_cast<uint16_t>(1u << (S >= 1 && S < 16 ? S - 1 : 0));
        const uint16_t l2 = static_cast<uint16_t>(lo + c);
        if (l2 < lo) ++hi;
        lo = l2;
    }
    if (S >= 13) {  // 16 - S = 1..3 bits left, then hi is the result; |P'| >= 2^(47-n) saturates
        constexpr int NL = (S >= 13 && S < 16) ? 16 - S : 1;
        constexpr int32_t lim = static_cast<int32_t>(1) << (31 - NL);
        if (hi >= lim) return kI32Max;
        if (hi < -lim) return kI32Min;
        shl48_bits<NL>(hi, lo);
        return hi;
    }
    sar48_bits<S % 8>(hi, lo);
    if (S < 8) {  // the low 4 bytes: hi must fit 16 bits
        if (static_cast<uint32_t>(hi + 0x8000) >> 16) return hi < 0 ? kI32Min : kI32Max;
        return static_cast<int32_t>((static_cast<uint32_t>(hi) << 16) | lo);
    }
    // bytes 1..4: hi must fit 24 bits
    if (static_cast<uint32_t>(hi + 0x800000) >> 24) return hi < 0 ? kI32Min : kI32Max;
    return static_cast<int32_t>((static_cast<uint32_t>(hi) << 8) | static_cast<uint32_t>(lo >> 8));
#endif
}

template <int Fo, int Fi, int Fk>
inline Fx<Fo> mulk(Fx<Fi> x, K<Fk> k) {
    return Fx<Fo>{mulk_raw<Fi + Fk - Fo>(x.raw, k.raw)};
}

// u (unsigned 16-bit magnitude, Q0.16) times k, S bits dropped: one 16x16->32 product.
template <int S>
inline int32_t mul_u16k_raw(uint16_t u, int16_t k) {
    static_assert(S >= 0 && S <= 31, "product shift out of range");
    return rshr32<S>(mul_us16(u, k));
}

// ---- the per-tick products: truncating, one format step at a time -------------------------
// floor(x k / 2^16): bits 16..47 of the exact 48-bit product, from two 16x16->32 products
// (about 40 cycles on the AVR). |result| <= 2^30: it cannot overflow.
__attribute__((always_inline)) inline int32_t mulh16(int32_t x, int16_t k) {
#if defined(__AVR__)
    // unsigned byte products (any registers), then the signs: x k = X K - 2^16 [k < 0] X
    // - 2^32 [x < 0] K (mod 2^48), so floor(x k / 2^16) = floor(X K / 2^16) - [k<0] X - [x<0] K 2^16
    int32_t r;
    uint8_t a1, z;
    __asm__("clr  %[z]\n\t"
            "mul  %A[x], %A[k]\n\t"
            "mov  %[a1], r1\n\t"
            "mul  %B[x], %B[k]\n\t"
            "movw %A[r], r0\n\t"
            "mul  %D[x], %B[k]\n\t"
            "movw %C[r], r0\n\t"
            "mul  %B[x], %A[k]\n\t"
            "add  %[a1], r0\n\t"
            "adc  %A[r], r1\n\t"
            "adc  %B[r], %[z]\n\t"
            "adc  %C[r], %[z]\n\t"
            "adc  %D[r], %[z]\n\t"
            "mul  %A[x], %B[k]\n\t"
            "add  %[a1], r0\n\t"
            "adc  %A[r], r1\n\t"
            "adc  %B[r], %[z]\n\t"
            "adc  %C[r], %[z]\n\t"
            "adc  %D[r], %[z]\n\t"
            "mul  %C[x], %A[k]\n\t"
            "add  %A[r], r0\n\t"
            "adc  %B[r], r1\n\t"
            "adc  %C[r], %[z]\n\t"
            "adc  %D[r], %[z]\n\t"
            "mul  %C[x], %B[k]\n\t"
            "add  %B[r], r0\n\t"
            "adc  %C[r], r1\n\t"
            "adc  %D[r], %[z]\n\t"
            "mul  %D[x], %A[k]\n\t"
            "add  %B[r], r0\n\t"
            "adc  %C[r], r1\n\t"
            "adc  %D[r], %[z]\n\t"
            "sbrs %B[k], 7\n\t"
            "rjmp 1f\n\t"
            "sub  %A[r], %A[x]\n\t"
            "sbc  %B[r], %B[x]\n\t"
            "sbc  %C[r], %C[x]\n\t"
            "sbc  %D[r], %D[x]\n"
            "1:\n\t"
            "sbrs %D[x], 7\n\t"
            "rjmp 2f\n\t"
            "sub  %C[r], %A[k]\n\t"
            "sbc  %D[r], %B[k]\n"
            "2:\n\t"
            "clr  r1"
            : [r] "=&r"(r), [a1] "=&r"(a1), [z] "=&r"(z)
            : [x] "r"(x), [k] "r"(k)
            : "r0");
    return r;
#else  // the same value from one 64-bit product (|x k| < 2^46; >> of a negative value floors)
    return static_cast<int32_t>((static_cast<int64_t>(x) * k) >> 16);
#endif
}

// floor(floor(x / 2^8) k / 2^8): mulh16 without x's low byte (an assembly of it needs six byte
// products instead of eight; ref_ff's once a segment uses it). Off by at most |k| 2^-8 + 1 LSB from mulh16:
// for the terms whose input keeps far more fraction bits than it needs.
inline int32_t mulh24(int32_t x, int16_t k) {
    return mulh16(static_cast<int32_t>(static_cast<uint32_t>(x) & ~uint32_t{0xFF}), k);
}

// x k / 2^S for the per-tick path. S > 16: rounded to nearest from floor(x k / 2^16) (within
// one LSB of mulk's exact rounding, and unbiased: the integrators use these). S <= 16: floor,
// computed as floor(x k / 2^16) 2^(16 - S) (saturating), which keeps the 2^(16-S) granularity
// of that product. Why: mulk's exact rounding and 48-bit shifts cost about twice the cycles,
// and the per-tick formats carry far more fraction bits than the quantities need (a Q7_24
// force with S = 11 keeps steps of 2^-19 N = 1.9e-6 N). The same values on every compiler.
template <int S>
__attribute__((always_inline)) inline int32_t mulf_raw(int32_t x, int16_t k) {
    static_assert(S >= 8 && S <= 31, "product shift out of range");
    const int32_t h = mulh16(x, k);
    if (S > 16) return rshr32<(S > 16 ? S - 16 : 0)>(h);  // = floor((h + 2^(S-17)) / 2^(S-16))
    return sat_shl32<(S < 16 ? 16 - S : 0)>(h);
}

template <int Fo, int Fi, int Fk>
__attribute__((always_inline)) inline Fx<Fo> mulf(Fx<Fi> x, K<Fk> k) {
    return Fx<Fo>{mulf_raw<Fi + Fk - Fo>(x.raw, k.raw)};
}

// General state x state product (64-bit): for set-up and tests, never in the per-tick path.
template <int Fo, int Fa, int Fb>
inline Fx<Fo> mul_wide(Fx<Fa> a, Fx<Fb> b) {
    constexpr int S = Fa + Fb - Fo;
    static_assert(S >= 1 && S <= 62, "product shift out of range");
    int64_t p = static_cast<int64_t>(a.raw) * static_cast<int64_t>(b.raw);
    p = (p >> S) + ((p >> (S - 1)) & 1);
    if (p > kI32Max) return Fx<Fo>{kI32Max};
    if (p < kI32Min) return Fx<Fo>{kI32Min};
    return Fx<Fo>{static_cast<int32_t>(p)};
}

// ---- perf-est: the high word of a 32-bit value, rounded (ties up), saturating ---------------
// x / 2^16 to the nearest int16: register moves and one increment (a 16-bit operand for a
// 16 x 16 product where the low word's precision is not needed).
__attribute__((always_inline)) inline int16_t hi16_round(int32_t x) {
    const int16_t h = static_cast<int16_t>(x >> 16);
    return (static_cast<uint16_t>(x) & 0x8000u) && h != 32767 ? static_cast<int16_t>(h + 1) : h;
}

}  // namespace wrist
