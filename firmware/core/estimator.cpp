// The per-tick path: speed over size (avr-gcc -Os keeps the fixed-point helpers out of line).
#pragma GCC optimize("O2")
#include "estimator.h"

namespace wrist {

namespace {
// History and correction sum wrap modulo 2^32: only their sum (an angle in range) is used.
inline int32_t wrap_add(int32_t a, int32_t b) {
    return static_cast<int32_t>(static_cast<uint32_t>(a) + static_cast<uint32_t>(b));
}
inline int32_t wrap_sub(int32_t a, int32_t b) {
    return static_cast<int32_t>(static_cast<uint32_t>(a) - static_cast<uint32_t>(b));
}
}  // namespace

void est_reset(AxisEstimator& e, Angle theta0) {
    e.theta = theta0;
    e.omega = Rate{0};
    e.bias = Force{0};
    e.corr = 0;
    for (int i = 0; i < kHistory; ++i) e.hist[i] = theta0.raw;
    e.head = 0;
    e.filled = 1;
}

// Products truncate (mulf, fixed.h). The three model terms are small (|u + b| <= 2 force_max
// times dt/m, the others by their tiny coefficients), so they sum without saturation; the two
// state updates saturate.
void est_predict(AxisEstimator& e, const gen::Params& p, Force u_mean) {
    const int32_t w0 = e.omega.raw;
    const int32_t th = e.theta.raw;
    const int32_t f = u_mean.raw + e.bias.raw;  // both within +-force_max (clipped, clamped)
    const int32_t dw = mulf_raw<19 + 24 - 24>(f, p.est_dt_m.raw) - mulf_raw<22 + 24 - 24>(w0, p.est_cdt_m.raw) -
                       mulf_raw<20 + 28 - 24>(th, p.est_kdt_m.raw);
    const int32_t w1 = sat_add32(w0, dw);
    const int32_t wm = sar32<1>(w0) + sar32<1>(w1);
    e.theta = Angle{sat_add32(th, mulf_raw<24 + 24 - 28>(wm, p.est_dt.raw))};
    e.omega = Rate{w1};
    const uint8_t h = static_cast<uint8_t>((e.head + 1) & (kHistory - 1));
    e.head = h;
    e.hist[h] = wrap_sub(e.theta.raw, e.corr);
    if (e.filled < kHistory) ++e.filled;
}

HistoryAge est_age(uint32_t age_us) {
    HistoryAge a;
    a.usable = age_us < static_cast<uint32_t>(kHistory - 2) * uint32_t{1000};
    if (!a.usable) {
        a.ticks = 0;
        a.frac = 0;
        return a;
    }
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

namespace {

inline int32_t hist_at(const AxisEstimator& e, uint16_t back) {
    return wrap_add(e.hist[(e.head - back) & (kHistory - 1)], e.corr);
}

inline Angle history(const AxisEstimator& e, const HistoryAge& age) {
    const uint16_t avail = static_cast<uint16_t>(e.filled - 1);  // oldest usable age in ticks
    if (age.ticks >= avail) return Angle{hist_at(e, avail)};
    const int32_t a = hist_at(e, age.ticks);
    if (age.frac == 0) return Angle{a};
    const int32_t b = hist_at(e, static_cast<uint16_t>(age.ticks + 1));
    // b - a: one tick of motion (|b - a| << 2^31), the interpolated point lies between them
    return Angle{a + mulf_raw<15>(b - a, age.frac)};
}

}  // namespace

Angle est_history(const AxisEstimator& e, uint32_t age_us) {
    if (age_us >= uint32_t{65536}) age_us = uint32_t{65535};
    HistoryAge a = est_age(age_us);
    if (!a.usable) {  // beyond the corrections' limit: the oldest stored point
        a.ticks = kHistory;
        a.frac = 0;
    }
    return history(e, a);
}

bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, const HistoryAge& age) {
    if (!age.usable) return false;
    const int32_t nu = sat_sub32(y.raw, history(e, age).raw);
    const int32_t dth = mulf_raw<14 + 28 - 28>(nu, p.est_l1.raw);
    e.theta = Angle{sat_add32(e.theta.raw, dth)};
    e.omega = Rate{sat_add32(e.omega.raw, mulf_raw<8 + 28 - 24>(nu, p.est_l2.raw))};
    e.bias = clamp(Force{sat_add32(e.bias.raw, mulf_raw<10 + 28 - 24>(nu, p.est_l3.raw))}, -p.force_max, p.force_max);
    e.corr = wrap_add(e.corr, dth);
    return true;
}

bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, uint32_t age_us) {
    return est_correct(e, p, y, est_age(age_us));
}

}  // namespace wrist
