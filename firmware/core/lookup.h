// Table lookups: tanh, the TMB map and the tendon path-length changes. Tables are read through
// the progmem shim; a Tables struct points at them (flash on the AVR, any memory natively).
#pragma once
#include <stdint.h>
#include "fixed.h"
#include "progmem.h"
#include "tables_gen.h"

namespace wrist {

struct Tables {
    const uint16_t* tanh;  // gen::kTanhN entries, tanh(|x|) Q0.16 at |x| = i 2^-kTanhShift
    const int16_t* dl;     // (2 dl_half + 1)^2 entries, tendon 5's dl, m * 2^21
    const int32_t* tmb;    // 2 tmb_half + 1 entries, theta_b Q3_28
    int16_t dl_half;
    int16_t tmb_half;
};

// The generated tables of the default config.
Tables default_tables();

// tanh(a 2^-F) for a magnitude a >= 0 (|x|.raw of an Fx<F>) as Q16 in [0, 65535]: linear
// interpolation on the 2^-5 grid over [0, 8], saturated beyond 8. tanh_q16 below is this with
// the sign. (Inline: the control laws call it every tick.)
// How: below 8, a 2^(16 - SH) < 2^24 (SH: the fraction bits below one table step) holds the cell
// in its byte 2 and the fraction, scaled to 16 bits, in its low half; one unsigned 16 x 16
// product and the top half of it, rounded, are then floor(d fr / 2^SH + 1/2) exactly.
template <int F>
__attribute__((always_inline)) inline uint16_t tanh_mag_q16(uint32_t a, const Tables& t) {
    constexpr int SH = F - gen::kTanhShift;
    static_assert(SH >= 1 && SH <= 15, "tanh argument format");
    static_assert(gen::kTanhN == 257, "the cell is one byte");
    if (a >= (uint32_t{256} << SH)) return rd_u16(&t.tanh[gen::kTanhN - 1]);
    const uint32_t a16 = shl32<16 - SH>(a);
    const uint16_t* q = t.tanh + static_cast<uint8_t>(a16 >> 16);
    const uint16_t t0 = rd_u16(q);
    const int16_t d = static_cast<int16_t>(rd_u16(q + 1) - t0);  // 0 .. 2048
    return static_cast<uint16_t>(t0 + rshr32<16>(mul_us16(static_cast<uint16_t>(a16), d)));
}

// tanh of a fixed-point argument (Q11_20 or any Fx with at least kTanhShift + 1 fraction bits)
// as Q16 in [-65535, 65535] (65536 would be 1). Linear interpolation on a 2^-5 grid over
// [0, 8], odd symmetry, saturated beyond 8: |error| < 1.2e-4 (plus 2^-F of the argument).
template <int F>
__attribute__((always_inline)) inline int32_t tanh_q16(Fx<F> x, const Tables& t) {
    const int32_t mag = tanh_mag_q16<F>(static_cast<uint32_t>(abs32(x.raw)), t);
    return x.raw < 0 ? -mag : mag;
}

// TMB: desired force -> desired bending angle theta_b (linear interpolation, clipped to the table).
Angle tmb_angle(Force f, const Tables& t);

// Path-length change (m) of the tendons 1, 2, 4, 5 at the bend (theta_u, theta_f), bilinear in
// the generated grid (clipped at its edge, +-dl_half 2^-4 rad): tendon_dl below.

namespace detail {

// Grid coordinate of an angle: cell index and Q15 fraction, clipped to the grid.
inline void grid(int32_t theta_raw, int32_t half, int16_t& idx, int16_t& fr) {
    constexpr int SH = 28 - gen::kDlShift;  // raw angle units per cell
    if (SH == 24) {
        // A cell is the top byte (the same values as below, from bytes: no 32-bit clamp or shift):
        // in the grid, idx = top byte + half and fr = bits 9..23; beyond it, the clamped ends.
        const int16_t top = static_cast<int8_t>(static_cast<uint32_t>(theta_raw) >> 24);
        const int16_t h = static_cast<int16_t>(half);
        if (top >= h) {
            idx = static_cast<int16_t>(2 * h - 1);
            fr = 32767;
        } else if (top < -h) {
            idx = 0;
            fr = 0;
        } else {
            idx = static_cast<int16_t>(top + h);
            fr = static_cast<int16_t>(static_cast<uint16_t>(static_cast<uint32_t>(theta_raw) >> 8) >> 1);
        }
        return;
    }
    const int32_t lim = half << SH;
    int32_t p = clamp32(theta_raw, -lim, lim - 1);
    p += lim;
    idx = static_cast<int16_t>(p >> SH);
    fr = static_cast<int16_t>(sar32<SH - 15>(p & ((int32_t{1} << SH) - 1)));
}

#if defined(__AVR__)
// grid() for 1 <= h <= 127 of the angle operand X into the index byte I and the fraction F (t: scratch)
#define WRIST_GRID(X, I, F)                 \
    "mov  %[t], %[h]\n\t"                  \
    "neg  %[t]\n\t"                        \
    "cp   %D[" X "], %[h]\n\t"             \
    "brge 1f\n\t"                          \
    "cp   %D[" X "], %[t]\n\t"             \
    "brlt 2f\n\t"                          \
    "mov  %[" I "], %D[" X "]\n\t"         \
    "add  %[" I "], %[h]\n\t"              \
    "mov  %A[" F "], %B[" X "]\n\t"        \
    "mov  %B[" F "], %C[" X "]\n\t"        \
    "lsr  %B[" F "]\n\t"                   \
    "ror  %A[" F "]\n\t"                   \
    "rjmp 3f\n"                             \
    "1:\n\t"                               \
    "mov  %[" I "], %[h]\n\t"              \
    "lsl  %[" I "]\n\t"                    \
    "dec  %[" I "]\n\t"                    \
    "clr  %A[" F "]\n\t"                   \
    "dec  %A[" F "]\n\t"                   \
    "mov  %B[" F "], %A[" F "]\n\t"        \
    "lsr  %B[" F "]\n\t"                   \
    "rjmp 3f\n"                             \
    "2:\n\t"                               \
    "clr  %[" I "]\n\t"                    \
    "clr  %A[" F "]\n\t"                   \
    "clr  %B[" F "]\n"                      \
    "3:"

// grid() of an angle and of its negation (sat_neg32) for 1 <= h <= 127 (a whole grid within the
// top byte's range): the top byte against +-h, the fraction from bytes 1..2; a negation that
// overflows (INT32_MIN) is INT32_MAX's end.
__attribute__((always_inline)) inline void grid_pm_avr(int32_t theta_raw, uint8_t h, uint8_t& i, uint16_t& f,
                                                       uint8_t& j, uint16_t& g) {
    static_assert(28 - gen::kDlShift == 24, "a grid cell is the angle's top byte");
    uint8_t t;
    uint32_t y;
    __asm__(WRIST_GRID("x", "i", "f") "\n\t"
            "clr  %A[y]\n\t"
            "clr  %B[y]\n\t"
            "clr  %C[y]\n\t"
            "clr  %D[y]\n\t"
            "sub  %A[y], %A[x]\n\t"
            "sbc  %B[y], %B[x]\n\t"
            "sbc  %C[y], %C[x]\n\t"
            "sbc  %D[y], %D[x]\n\t"
            "brvs 1f\n\t" WRIST_GRID("y", "j", "g")
            : [i] "=&r"(i), [f] "=&r"(f), [j] "=&r"(j), [g] "=&r"(g), [y] "=&r"(y), [t] "=&r"(t)
            : [x] "r"(theta_raw), [h] "r"(h));
}
#endif

inline int32_t lerp36(int16_t a, int16_t b, int16_t fr) {
    // a 2^15 + (b - a) fr: Q(21+15) in int32 (|a| < 2^15, |b - a| fr < 2^30 for smooth tables)
    // (a 2^16 is register moves; the product is one 16x16 multiply)
    return sar32<1>(static_cast<int32_t>(static_cast<uint32_t>(static_cast<int32_t>(a)) << 16)) +
           mul_ss16(static_cast<int16_t>(b - a), fr);
}

// Linear interpolation a + (b - a) fr in the table's own units (m * 2^21), rounded: three bytes of
// work (|b - a| fr < 2^30 for smooth tables; the sum is within the two ends, so it fits int16).
// fr is a Q15 fraction in [0, 32768) (grid() above).
#if defined(__AVR__)
// d = b - a (int16, wrapping as the C++ does), then bytes 1..3 of d fr from four unsigned byte
// products (fr >= 0: only d's sign is corrected), rounded at bit 14 as mul_q15 does, plus a.
// In: a, b, f; out: r; scratch: d (16 bits), p1, z. Clobbers r0, r1 (r1 cleared after).
#define WRIST_LERP15                 \
    "clr  %[z]\n\t"                  \
    "movw %A[d], %A[b]\n\t"          \
    "sub  %A[d], %A[a]\n\t"          \
    "sbc  %B[d], %B[a]\n\t"          \
    "mul  %A[d], %A[f]\n\t"          \
    "mov  %[p1], r1\n\t"             \
    "mul  %B[d], %B[f]\n\t"          \
    "movw %A[r], r0\n\t"             \
    "mul  %A[d], %B[f]\n\t"          \
    "add  %[p1], r0\n\t"             \
    "adc  %A[r], r1\n\t"             \
    "adc  %B[r], %[z]\n\t"           \
    "mul  %B[d], %A[f]\n\t"          \
    "add  %[p1], r0\n\t"             \
    "adc  %A[r], r1\n\t"             \
    "adc  %B[r], %[z]\n\t"           \
    "sbrs %B[d], 7\n\t"              \
    "rjmp 1f\n\t"                    \
    "sub  %A[r], %A[f]\n\t"          \
    "sbc  %B[r], %B[f]\n"             \
    "1:\n\t"                         \
    "lsl  %[p1]\n\t"                 \
    "rol  %A[r]\n\t"                 \
    "rol  %B[r]\n\t"                 \
    "lsl  %[p1]\n\t"                 \
    "adc  %A[r], %[z]\n\t"           \
    "adc  %B[r], %[z]\n\t"           \
    "add  %A[r], %A[a]\n\t"          \
    "adc  %B[r], %B[a]\n\t"          \
    "clr  r1"
#endif
inline int16_t lerp21(int16_t a, int16_t b, int16_t fr) {
#if defined(__AVR__)
    int16_t r, d;
    uint8_t p1, z;
    __asm__(WRIST_LERP15
            : [r] "=&r"(r), [d] "=&r"(d), [p1] "=&r"(p1), [z] "=&r"(z)
            : [a] "r"(a), [b] "r"(b), [f] "r"(fr)
            : "r0");
    return r;
#else
    return static_cast<int16_t>(a + mul_q15(static_cast<int16_t>(b - a), fr));
#endif
}

// lerp21(tab[r], tab[r + n], fr) for the table entry at p (tab + r) and n2m1 = 2 n - 1 (bytes
// from the second byte of tab[r] to tab[r + n]): on the AVR the two flash words by lpm Z+.
inline int16_t lerp21_rows(const int16_t* p, uint16_t n2m1, int16_t fr) {
#if defined(__AVR__)
    int16_t r, d, a, b;
    uint8_t p1, z;
    __asm__("lpm  %A[a], Z+\n\t"
            "lpm  %B[a], Z\n\t"
            "add  r30, %A[n]\n\t"
            "adc  r31, %B[n]\n\t"
            "lpm  %A[b], Z+\n\t"
            "lpm  %B[b], Z\n\t" WRIST_LERP15
            : [r] "=&r"(r), [d] "=&r"(d), [p1] "=&r"(p1), [z] "=&r"(z), [a] "=&r"(a), [b] "=&r"(b), "+z"(p)
            : [f] "r"(fr), [n] "r"(n2m1)
            : "r0");
    return r;
#else
    return lerp21(rd_i16(p), rd_i16(p + (n2m1 + 1u) / 2u), fr);
#endif
}

#if defined(__AVR__)
// A += round((B - A) F / 2^15), B clobbered (it holds B - A). Scratch: q (16 bits), p1; z = 0.
#define WRIST_LERP15_IN(A, B, F)           \
    "sub  %A[" B "], %A[" A "]\n\t"          \
    "sbc  %B[" B "], %B[" A "]\n\t"          \
    "mul  %A[" B "], %A[" F "]\n\t"          \
    "mov  %[p1], r1\n\t"                    \
    "mul  %B[" B "], %B[" F "]\n\t"          \
    "movw %A[q], r0\n\t"                    \
    "mul  %A[" B "], %B[" F "]\n\t"          \
    "add  %[p1], r0\n\t"                    \
    "adc  %A[q], r1\n\t"                    \
    "adc  %B[q], %[z]\n\t"                  \
    "mul  %B[" B "], %A[" F "]\n\t"          \
    "add  %[p1], r0\n\t"                    \
    "adc  %A[q], r1\n\t"                    \
    "adc  %B[q], %[z]\n\t"                  \
    "sbrs %B[" B "], 7\n\t"                 \
    "rjmp 1f\n\t"                           \
    "sub  %A[q], %A[" F "]\n\t"             \
    "sbc  %B[q], %B[" F "]\n"                \
    "1:\n\t"                                \
    "lsl  %[p1]\n\t"                        \
    "rol  %A[q]\n\t"                        \
    "rol  %B[q]\n\t"                        \
    "lsl  %[p1]\n\t"                        \
    "adc  %A[q], %[z]\n\t"                  \
    "adc  %B[q], %[z]\n\t"                  \
    "add  %A[" A "], %A[q]\n\t"             \
    "adc  %B[" A "], %B[q]\n\t"
// A += round((B - A) F / 2^15) as lerp21 (WRIST_LERP15's arithmetic, the sum into A), B kept:
// WRIST_LERP15_IN on a copy of B in d. Scratch: d (16 bits), q (16 bits), p1, z. Clobbers r0, r1.
#define WRIST_LERP15_ACC(A, B, F) \
    "clr  %[z]\n\t"               \
    "movw %A[d], %A[" B "]\n\t"   \
    WRIST_LERP15_IN(A, "d", F)
#endif

// Tendon length change in m * 2^21: along u at the two f columns, then along f. On the AVR one
// block: the four flash words by lpm Z+, the three lerps in registers.
inline int16_t bilinear21(const int16_t* tab, int16_t n, int16_t iu, int16_t fu, int16_t jf, int16_t ff) {
    const int16_t* p = tab + static_cast<int16_t>(iu * n + jf);
#if defined(__AVR__)
    const uint16_t n2m4 = static_cast<uint16_t>(2 * n - 4);  // from tab[r0 + 2] to tab[r0 + n]
    int16_t a0, c0, a1, c1, d, q;
    uint8_t p1, z;
    __asm__("lpm  %A[a0], Z+\n\t"
            "lpm  %B[a0], Z+\n\t"
            "lpm  %A[c0], Z+\n\t"
            "lpm  %B[c0], Z+\n\t"
            "add  r30, %A[n]\n\t"
            "adc  r31, %B[n]\n\t"
            "lpm  %A[a1], Z+\n\t"
            "lpm  %B[a1], Z+\n\t"
            "lpm  %A[c1], Z+\n\t"
            "lpm  %B[c1], Z\n\t"
            WRIST_LERP15_ACC("a0", "a1", "fu")  // along u at f_j
            WRIST_LERP15_ACC("c0", "c1", "fu")  // along u at f_j+1
            WRIST_LERP15_ACC("a0", "c0", "ff")  // along f
            "clr  r1"
            : [a0] "=&r"(a0), [c0] "=&r"(c0), [a1] "=&r"(a1), [c1] "=&r"(c1), [d] "=&r"(d), [q] "=&r"(q),
              [p1] "=&r"(p1), [z] "=&r"(z), "+z"(p)
            : [fu] "r"(fu), [ff] "r"(ff), [n] "r"(n2m4)
            : "r0");
    return a0;
#else
    const uint16_t n2m1 = static_cast<uint16_t>(2 * n - 1);
    const int16_t a = lerp21_rows(p, n2m1, fu);      // along u at f_j
    const int16_t b = lerp21_rows(p + 1, n2m1, fu);  // along u at f_j+1
    return lerp21(a, b, ff);
#endif
}

inline int16_t linear21_u(const int16_t* tab, int16_t n, int16_t iu, int16_t fu, int16_t jf) {
    return lerp21_rows(tab + static_cast<int16_t>(iu * n + jf), static_cast<uint16_t>(2 * n - 1), fu);
}

#if defined(__AVR__)
// The four bilinear lookups of tendon_dl21 (half in [1, 127]) as one asm block: the grid
// coordinates through a scratch in RAM (lds: fewer registers held), a lookup's flash words by
// lpm Z+ and its three lerps in place by WRIST_LERP15_IN (the same values).
struct DlGrid {
    uint8_t iu, ju, jf, kf;
    uint16_t fu, gu, ff, hf;
};
// (a template's static member: one definition from a header. Not reentrant: tendon_dl21's one
// caller on the AVR is the control tick, in the main loop.)
template <int N>
struct DlScratch {
    static DlGrid g;
};
template <int N>
DlGrid DlScratch<N>::g;


// One tendon: the cell at (row, col) of the scratch's bytes R, C, its fractions at FU, FF; out by X+.
#define WRIST_DL_ONE(R, C, FU, FF)                  \
    "lds  %[t], %[g]+" R "\n\t"                      \
    "mul  %[t], %[n]\n\t"                           \
    "lds  %[t], %[g]+" C "\n\t"                      \
    "add  r0, %[t]\n\t"                             \
    "adc  r1, %[z]\n\t"                             \
    "lsl  r0\n\t"                                   \
    "rol  r1\n\t"                                   \
    "add  r0, %A[tab]\n\t"                          \
    "adc  r1, %B[tab]\n\t"                          \
    "movw r30, r0\n\t"                              \
    "lpm  %A[a0], Z+\n\t"                           \
    "lpm  %B[a0], Z+\n\t"                           \
    "lpm  %A[c0], Z+\n\t"                           \
    "lpm  %B[c0], Z+\n\t"                           \
    "add  r30, %A[m]\n\t"                           \
    "adc  r31, %B[m]\n\t"                           \
    "lpm  %A[b], Z+\n\t"                            \
    "lpm  %B[b], Z+\n\t"                            \
    "lds  %A[f], %[g]+" FU "\n\t"                    \
    "lds  %B[f], %[g]+" FU "+1\n\t"                  \
    WRIST_LERP15_IN("a0", "b", "f")                  \
    "lpm  %A[b], Z+\n\t"                            \
    "lpm  %B[b], Z\n\t"                             \
    WRIST_LERP15_IN("c0", "b", "f")                  \
    "lds  %A[f], %[g]+" FF "\n\t"                    \
    "lds  %B[f], %[g]+" FF "+1\n\t"                  \
    WRIST_LERP15_IN("a0", "c0", "f")                 \
    "st   X+, %A[a0]\n\t"                           \
    "st   X+, %B[a0]\n\t"

static_assert(sizeof(DlGrid) == 12, "the scratch's offsets below");
// (the scratch's iu, ju, fu, gu set)
__attribute__((always_inline)) inline void dl4_avr(int32_t theta_f, const Tables& t, int16_t out[4]) {
    DlGrid& g = DlScratch<0>::g;
    grid_pm_avr(theta_f, static_cast<uint8_t>(t.dl_half), g.jf, g.ff, g.kf, g.hf);
    const uint8_t n = static_cast<uint8_t>(2 * t.dl_half + 1);
    const uint16_t m = static_cast<uint16_t>(2 * n - 4);  // from tab[r + 2] to tab[r + n]
    int16_t a0, c0, b, q, f;
    uint8_t tt, p1, z;
    int16_t* o = out;
    // offsets: iu 0, ju 1, jf 2, kf 3, fu 4, gu 6, ff 8, hf 10
    __asm__ volatile(
        "clr  %[z]\n\t"
        WRIST_DL_ONE("1", "3", "6", "10")  // tendon 1 (225 deg): (-u, -f)
        WRIST_DL_ONE("1", "2", "6", "8")   // tendon 2 (135 deg): (-u, +f)
        WRIST_DL_ONE("0", "3", "4", "10")  // tendon 4 (315 deg): (+u, -f)
        WRIST_DL_ONE("0", "2", "4", "8")   // tendon 5 (45 deg): (+u, +f)
        "clr  r1"
        : [a0] "=&r"(a0), [c0] "=&r"(c0), [b] "=&r"(b), [q] "=&r"(q), [f] "=&r"(f), [t] "=&r"(tt), [p1] "=&r"(p1),
          [z] "=&r"(z), "+x"(o)
        : [n] "r"(n), [m] "r"(m), [tab] "r"(t.dl), [g] "i"(&g)
        : "r0", "r30", "r31", "memory");
}

// One-axis runs (no flexion): two linear lookups along u in the column half, each for two tendons.
#define WRIST_DL_U(R, FU)                           \
    "lds  %[t], %[g]+" R "\n\t"                      \
    "mul  %[t], %[n]\n\t"                           \
    "add  r0, %[h]\n\t"                             \
    "adc  r1, %[z]\n\t"                             \
    "lsl  r0\n\t"                                   \
    "rol  r1\n\t"                                   \
    "add  r0, %A[tab]\n\t"                          \
    "adc  r1, %B[tab]\n\t"                          \
    "movw r30, r0\n\t"                              \
    "lpm  %A[a0], Z+\n\t"                           \
    "lpm  %B[a0], Z\n\t"                            \
    "add  r30, %A[m]\n\t"                           \
    "adc  r31, %B[m]\n\t"                           \
    "lpm  %A[b], Z+\n\t"                            \
    "lpm  %B[b], Z\n\t"                             \
    "lds  %A[f], %[g]+" FU "\n\t"                    \
    "lds  %B[f], %[g]+" FU "+1\n\t"                  \
    WRIST_LERP15_IN("a0", "b", "f")                  \
    "st   X+, %A[a0]\n\t"                           \
    "st   X+, %B[a0]\n\t"                           \
    "st   X+, %A[a0]\n\t"                           \
    "st   X+, %B[a0]\n\t"

// (the scratch's iu, ju, fu, gu set)
__attribute__((always_inline)) inline void dl2_avr(const Tables& t, int16_t out[4]) {
    const uint8_t h = static_cast<uint8_t>(t.dl_half);
    const uint8_t n = static_cast<uint8_t>(2 * h + 1);
    const uint16_t m = static_cast<uint16_t>(2 * n - 1);  // from tab[r]'s second byte to tab[r + n]
    int16_t a0, b, q, f;
    uint8_t tt, p1, z;
    int16_t* o = out;
    __asm__ volatile(
        "clr  %[z]\n\t"
        WRIST_DL_U("1", "6")  // tendons 1, 2: -u
        WRIST_DL_U("0", "4")  // tendons 4, 5: +u
        "clr  r1"
        : [a0] "=&r"(a0), [b] "=&r"(b), [q] "=&r"(q), [f] "=&r"(f), [t] "=&r"(tt), [p1] "=&r"(p1), [z] "=&r"(z),
          "+x"(o)
        : [n] "r"(n), [h] "r"(h), [m] "r"(m), [tab] "r"(t.dl), [g] "i"(&DlScratch<0>::g)
        : "r0", "r30", "r31", "memory");
}
#undef WRIST_DL_U
#undef WRIST_DL_ONE
#undef WRIST_LERP15_IN
#endif

}  // namespace detail

namespace detail {
// tendon_dl21 in portable C++ (on the AVR for a grid beyond its assembly's range, out of line).
#if defined(__AVR__)
__attribute__((noinline))
#endif
inline void tendon_dl21_c(Angle theta_u, Angle theta_f, const Tables& t, int16_t out[4]) {
    const int32_t half = static_cast<int32_t>(t.dl_half);
    const int16_t n = static_cast<int16_t>(2 * t.dl_half + 1);
    int16_t iu, fu, ju, gu, jf, ff, kf, hf;
    grid(theta_u.raw, half, iu, fu);
    grid(sat_neg32(theta_u.raw), half, ju, gu);
    if (theta_f.raw == 0) {  // no flexion (one-axis runs): +f and -f are the same grid column
        out[0] = out[1] = linear21_u(t.dl, n, ju, gu, static_cast<int16_t>(half));
        out[2] = out[3] = linear21_u(t.dl, n, iu, fu, static_cast<int16_t>(half));
        return;
    }
    grid(theta_f.raw, half, jf, ff);
    grid(sat_neg32(theta_f.raw), half, kf, hf);
    out[0] = bilinear21(t.dl, n, ju, gu, kf, hf);  // tendon 1 (225 deg): (-u, -f)
    out[1] = bilinear21(t.dl, n, ju, gu, jf, ff);  // tendon 2 (135 deg): (-u, +f)
    out[2] = bilinear21(t.dl, n, iu, fu, kf, hf);  // tendon 4 (315 deg): (+u, -f)
    out[3] = bilinear21(t.dl, n, iu, fu, jf, ff);  // tendon 5 (45 deg): (+u, +f)
}
}  // namespace detail

// Path-length change of the tendons 1, 2, 4, 5 in the table's units, m * 2^21 (LSB 0.48 um,
// 0.04 motor microsteps), every product a 16 x 16 one.
WRIST_TIMED inline void tendon_dl21(Angle theta_u, Angle theta_f, const Tables& t, int16_t out[4]) {
#if defined(__AVR__)
    if (t.dl_half >= 1 && t.dl_half <= 127) {  // the same values in assembly
        detail::DlGrid& g = detail::DlScratch<0>::g;
        detail::grid_pm_avr(theta_u.raw, static_cast<uint8_t>(t.dl_half), g.iu, g.fu, g.ju, g.gu);
        if (theta_f.raw == 0) {  // no flexion (one-axis runs): +f and -f are the same grid column
            detail::dl2_avr(t, out);
        } else {
            detail::dl4_avr(theta_f.raw, t, out);
        }
        return;
    }
#endif
    detail::tendon_dl21_c(theta_u, theta_f, t, out);
}

// The same as lengths (Q3_28): for tests and telemetry.
inline void tendon_dl(Angle theta_u, Angle theta_f, const Tables& t, Length out[4]) {
    int16_t d[4];
    tendon_dl21(theta_u, theta_f, t, d);
    for (int i = 0; i < 4; ++i) out[i] = Length{static_cast<int32_t>(d[i]) * (int32_t{1} << (28 - gen::kDlFracBits))};
}

}  // namespace wrist
