// The per-axis state estimator: delayed, noisy camera angles plus the commanded force through
// the model -> theta and theta' every 1 ms tick, in fixed point.
//
// Prediction (every tick, the model m theta'' = u - c theta' - k theta, semi-implicit Euler
// with a trapezoidal angle step):
//     omega' = omega + (dt/m) (u + b - M),  M = k theta + c omega (est_model)
//     theta' = theta + dt (omega + omega') / 2
// u is the mean force over the last tick (the actuation ramps from one tick's force to the next).
// M is the smc law's model term of the same estimate: the tick's law computes it from the state
// the next prediction starts from, and the prediction takes it from there (AxisControl::model).
// Correction (on each camera sample, angle y captured at time t_c <= now): the innovation
// nu = y - theta_hat(t_c), theta_hat(t_c) interpolated in a 64-tick history of predictions;
// theta += L1 nu, omega += L2 nu, b += L3 nu: b is a force the model misses (stiffness error,
// payload, friction), added to u in the prediction, so model error leaves no bias in theta. The history is kept relative to the sum of all angle
// corrections so that a correction also applies to the stored past (no double counting when
// the latency spans several samples) at O(1) cost.
#pragma once
#include <stdint.h>
#include "fixed.h"
#include "tables_gen.h"

namespace wrist {

constexpr int kHistory = 64;  // ticks of prediction history: latency up to 62 ms

struct AxisEstimator {
    Angle theta;
    Rate omega;
    Force bias;
    int32_t corr;  // sum of angle corrections (Q3_28)
    uint8_t head;  // slot of the current tick (ahead of hist: a short displacement on the AVR)
    int32_t hist[kHistory];  // predicted angle at each tick minus corr at the time it was stored
};

void est_reset(AxisEstimator& e, Angle theta0);

// A sample's age as a place in the history: whole ticks back and the fraction of the next
// tick (Q15). The same for every axis of a sample: computed once per sample.
struct HistoryAge {
    uint16_t ticks;
    int16_t frac;  // Q15, 0 <= frac < 32768
    bool usable;   // false: older than the history
};
// Both forms below start here: false, with a zero place, for a sample older than the history.
__attribute__((always_inline)) inline bool est_age_usable(uint32_t age_us, HistoryAge& a) {
    a.usable = age_us < static_cast<uint32_t>(kHistory - 2) * uint32_t{1000};
    if (!a.usable) {
        a.ticks = 0;
        a.frac = 0;
    }
    return a.usable;
}
// (Inline: the tick calls it once per sample. est_age_c: the portable C++, on the AVR the
// reference of est_age's assembly.)
__attribute__((always_inline)) inline HistoryAge est_age_c(uint32_t age_us) {
    HistoryAge a;
    if (!est_age_usable(age_us, a)) return a;
    // age < 62,000: floor(age / 1000) from one 16x16 product (one less at most), then r / 1000
    // in Q15 as (r 16777) >> 9 (r 2^15 / 1000 within one LSB).
    const uint16_t u = static_cast<uint16_t>(age_us);
    uint16_t q = static_cast<uint16_t>(static_cast<uint32_t>(mul_us16(u, 16777)) >> 24);
    uint16_t r = static_cast<uint16_t>(u - static_cast<uint16_t>(q * 1000u));
    if (r >= 1000u) {
        ++q;
        r = static_cast<uint16_t>(r - 1000u);
    }
    a.ticks = q;
    a.frac = static_cast<int16_t>(sar32<9>(mul_us16(r, 16777)));
    return a;
}
__attribute__((always_inline)) inline HistoryAge est_age(uint32_t age_us) {
#if defined(__AVR__)
    // The same steps with byte products: q the top byte of u 0x4189 (u 16777 < 2^31), r = u - 1000 q
    // (q <= 61), then r 0x4189 < 2^24 shifted right by 9 (its bytes 2:1, one bit).
    HistoryAge a;
    if (!est_age_usable(age_us, a)) return a;
    const uint16_t u = static_cast<uint16_t>(age_us);
    uint8_t q, k, s, z;
    uint16_t r;
    int16_t f;
    __asm__("clr  %[z]\n\t"
            "clr  %[q]\n\t"
            "ldi  %[k], 0x89\n\t"
            "mul  %A[u], %[k]\n\t"
            "mov  %A[f], r1\n\t"
            "mul  %B[u], %[k]\n\t"
            "add  %A[f], r0\n\t"
            "mov  %[s], r1\n\t"
            "adc  %[s], %[z]\n\t"
            "ldi  %[k], 0x41\n\t"
            "mul  %A[u], %[k]\n\t"
            "add  %A[f], r0\n\t"
            "adc  %[s], r1\n\t"
            "adc  %[q], %[z]\n\t"
            "mul  %B[u], %[k]\n\t"
            "add  %[s], r0\n\t"
            "adc  %[q], r1\n\t"
            // r = u - 1000 q; r >= 1000: q + 1, r - 1000
            "movw %A[r], %A[u]\n\t"
            "ldi  %[k], 0xE8\n\t"
            "mul  %[q], %[k]\n\t"
            "sub  %A[r], r0\n\t"
            "sbc  %B[r], r1\n\t"
            "ldi  %[k], 0x03\n\t"
            "mul  %[q], %[k]\n\t"
            "sub  %B[r], r0\n\t"
            "cpi  %A[r], 0xE8\n\t"
            "cpc  %B[r], %[k]\n\t"
            "brlo 1f\n\t"
            "inc  %[q]\n\t"
            "subi %A[r], 0xE8\n\t"
            "sbci %B[r], 0x03\n"
            "1:\n\t"
            // frac = floor(r 0x4189 / 2^9)
            "ldi  %[k], 0x89\n\t"
            "mul  %A[r], %[k]\n\t"
            "mov  %A[f], r1\n\t"
            "mul  %B[r], %[k]\n\t"
            "add  %A[f], r0\n\t"
            "mov  %B[f], r1\n\t"
            "adc  %B[f], %[z]\n\t"
            "ldi  %[k], 0x41\n\t"
            "mul  %A[r], %[k]\n\t"
            "add  %A[f], r0\n\t"
            "adc  %B[f], r1\n\t"
            "mul  %B[r], %[k]\n\t"
            "add  %B[f], r0\n\t"
            "lsr  %B[f]\n\t"
            "ror  %A[f]\n\t"
            "clr  r1"
            : [q] "=&r"(q), [k] "=&d"(k), [s] "=&r"(s), [z] "=&r"(z), [r] "=&d"(r), [f] "=&r"(f)
            : [u] "r"(u)
            : "r0");
    a.ticks = q;
    a.frac = f;
    return a;
#else
    return est_age_c(age_us);
#endif
}
// est_correct() with the age in microseconds (tests, the C API); the tick uses the inline one
// below with the age computed once for both axes.
bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, uint32_t age_us);
// The predicted angle at the current tick's time minus age_us (for tests and telemetry).
Angle est_history(const AxisEstimator& e, uint32_t age_us);

namespace detail {

// History and correction sum wrap modulo 2^32: only their sum (an angle in range) is used.
inline int32_t wrap_add(int32_t a, int32_t b) {
    return static_cast<int32_t>(static_cast<uint32_t>(a) + static_cast<uint32_t>(b));
}
inline int32_t wrap_sub(int32_t a, int32_t b) {
    return static_cast<int32_t>(static_cast<uint32_t>(a) - static_cast<uint32_t>(b));
}

// For age.ticks + 1 < kHistory (a usable age). No bound for a history not yet filled since the
// reset: the slots not yet written hold the reset angle (est_reset), its oldest prediction.
inline Angle est_history_at(const AxisEstimator& e, const HistoryAge& age) {
    const int32_t ha = e.hist[(e.head - age.ticks) & (kHistory - 1)];
    if (age.frac == 0) return Angle{wrap_add(ha, e.corr)};
    const int32_t hb = e.hist[(e.head - age.ticks - 1) & (kHistory - 1)];
    // b - a: one tick of motion (|b - a| << 2^31), the interpolated point lies between them;
    // (b + corr) - (a + corr) = b - a modulo 2^32: the stored values' difference
    return Angle{wrap_add(wrap_add(ha, e.corr), mulf_raw<15>(wrap_sub(hb, ha), age.frac))};
}

}  // namespace detail


// The model's spring and damper force at an estimate, k theta + c theta' (N, Q24; s_k, s_c:
// [dynamics] stiffness and damping, as est_dt_m's m), from the estimate's rounded high words
// (theta in Q12, theta' in Q8): half an LSB (1.2e-4 rad, 2e-3 rad/s) times k or c is below 2e-4 N,
// unbiased, and what the bias state absorbs. Both products in Q24 (c 2^4: for |c| < 0.5 N s/rad
// one 16-bit factor). The smc law's model term, and the prediction's.
__attribute__((always_inline)) inline Force est_model(const gen::Params& p, Angle theta, Rate omega) {
    return Force{sat_add32(mul_ss16(hi16_round(theta.raw), p.s_k.raw),
                           sat_shl32<4>(mul_ss16(hi16_round(omega.raw), p.s_c.raw)))};
}

// Advance one tick with the mean force over it and the model force `model` = est_model(p,
// e.theta, e.omega) of the estimate as it is, and record the prediction for the new tick. The
// product truncates (mulf, fixed.h); u + b is within +-2 force_max (clipped, clamped): it does not
// overflow, its difference with the model saturates; the two state updates saturate.
// (est_predict_c and est_correct_c are the portable C++: the host's est_predict and est_correct,
// on the AVR the reference of estimator_avr.cpp's assembly, tests/test_avr_estimator.py.)
__attribute__((always_inline)) inline void est_predict_c(AxisEstimator& e, const gen::Params& p, Force u_mean,
                                                         Force model) {
    const int32_t w0 = e.omega.raw;
    const int32_t th = e.theta.raw;
    const int32_t f = sat_sub32(u_mean.raw + e.bias.raw, model.raw);
    const int32_t dw = mulf_raw<19 + 24 - 24>(f, p.est_dt_m.raw);
    const int32_t w1 = sat_add32(w0, dw);
    const int32_t wm = sar32<1>(w0) + sar32<1>(w1);
    e.theta = Angle{sat_add32(th, mulf_raw<24 + 24 - 28>(wm, p.est_dt.raw))};
    e.omega = Rate{w1};
    const uint8_t h = static_cast<uint8_t>((e.head + 1) & (kHistory - 1));
    e.head = h;
    e.hist[h] = detail::wrap_sub(e.theta.raw, e.corr);
}

// Apply a camera sample captured at `age` before the current tick. Returns false (and changes
// nothing) when the sample is older than the history. (For the frac of est_age: 0 <= frac < 2^15.)
__attribute__((always_inline)) inline bool est_correct_c(AxisEstimator& e, const gen::Params& p, Angle y,
                                                         const HistoryAge& age) {
    if (!age.usable) return false;
    // The innovation in 16 bits, so that the three gain products are 16 x 16: in units of 2^-22
    // rad (2.4e-7) while below 0.0076 rad (tracking, camera noise), else of 2^-14 rad (Q1_14,
    // saturating beyond +-2 rad; within 0.4 %). Rounded: the corrections carry no bias.
    const int32_t d = sat_sub32(y.raw, detail::est_history_at(e, age).raw);  // Q3_28
    const int16_t top = static_cast<int16_t>(d >> 16);
    const bool fine = static_cast<uint16_t>(top + 31) < 62u;  // |d| < 31 2^16
    const int16_t nu = fine ? static_cast<int16_t>(rshr32<28 - 22>(d))
                            : static_cast<int16_t>(clamp32(rshr32<28 - 14>(d), -32768, 32767));
    // (each product's update stored before the next: fewer 32-bit values live at once)
    const int32_t p1 = mul_ss16(nu, p.est_l1.raw);
    const int32_t dth = fine ? rshr32<22 + 14 - 28>(p1) : p1;
    e.theta = Angle{sat_add32(e.theta.raw, dth)};
    e.corr = detail::wrap_add(e.corr, dth);
    const int32_t p2 = mul_ss16(nu, p.est_l2.raw);
    e.omega = Rate{sat_add32(e.omega.raw, fine ? rshr32<22 + 8 - 24>(p2) : sat_shl32<24 - 14 - 8>(p2))};
    const int32_t p3 = mul_ss16(nu, p.est_l3.raw);
    const int32_t db = fine ? rshr32<22 + 10 - 24>(p3) : p3;
    e.bias = clamp(Force{sat_add32(e.bias.raw, db)}, -p.force_max, p.force_max);
    return true;
}

#if defined(__AVR__)
// The same values by hand (estimator_avr.cpp: avr-gcc's code for these spends about as many
// cycles moving and saving registers as computing), out of line, called with their own register
// conventions: what they clobber the caller saves only if it lives there (the tick saves them
// all anyway). EstAsm: only for these declarations, no C++ call can match them.
struct EstAsm;
void est_predict(EstAsm*);
void est_correct(EstAsm*);
__attribute__((always_inline)) inline void est_predict(AxisEstimator& e, const gen::Params& p, Force u_mean,
                                                       Force model) {
    AxisEstimator* z = &e;
    const gen::Params* x = &p;
    register int32_t u asm("r18") = u_mean.raw;
    register int32_t m asm("r10") = model.raw;
    __asm__ volatile("call %x[f]"
                     : "+z"(z), "+x"(x), "+r"(u)
                     : [f] "i"(static_cast<void (*)(EstAsm*)>(&est_predict)), "r"(m)
                     : "r0", "r14", "r15", "r16", "r17", "r22", "r23", "r24", "r25", "memory");
}
__attribute__((always_inline)) inline bool est_correct(AxisEstimator& e, const gen::Params& p, const Angle& y,
                                                       const HistoryAge& age) {
    if (!age.usable) return false;
    register AxisEstimator* pe asm("r24") = &e;
    const gen::Params* x = &p;
    register const Angle* py asm("r20") = &y;
    register uint8_t ticks asm("r16") = static_cast<uint8_t>(age.ticks);
    register int16_t frac asm("r14") = age.frac;
    __asm__ volatile("call %x[f]"
                     : "+r"(pe), "+x"(x), "+r"(py), "+r"(ticks), "+r"(frac)
                     : [f] "i"(static_cast<void (*)(EstAsm*)>(&est_correct))
                     : "r0", "r6", "r7", "r8", "r9", "r10", "r11", "r12", "r13", "r17", "r18", "r19", "r22", "r23", "r30",
                       "r31", "memory");
    return true;
}
#else
// (Inline: the tick calls them per axis.)
__attribute__((always_inline)) inline void est_predict(AxisEstimator& e, const gen::Params& p, Force u_mean,
                                                       Force model) {
    est_predict_c(e, p, u_mean, model);
}
__attribute__((always_inline)) inline bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y,
                                                       const HistoryAge& age) {
    return est_correct_c(e, p, y, age);
}
#endif
// The estimator on its own (tests, the C API): the model force from the estimate itself.
inline void est_predict(AxisEstimator& e, const gen::Params& p, Force u_mean) {
    est_predict(e, p, u_mean, est_model(p, e.theta, e.omega));
}

}  // namespace wrist
