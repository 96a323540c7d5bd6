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

void est_predict(AxisEstimator& e, const gen::Params& p, Force u_mean) {
    const Rate w0 = e.omega;
    Rate w1 = w0 + mulk<24>(u_mean + e.bias, p.est_dt_m);
    w1 = w1 - mulk<24>(w0, p.est_cdt_m);
    w1 = w1 - mulk<24>(e.theta, p.est_kdt_m);
    const Rate wm{rshr32<1>(w0.raw) + rshr32<1>(w1.raw)};
    e.theta = e.theta + mulk<28>(wm, p.est_dt);
    e.omega = w1;
    e.head = static_cast<uint8_t>((e.head + 1) & (kHistory - 1));
    e.hist[e.head] = wrap_sub(e.theta.raw, e.corr);
    if (e.filled < kHistory) ++e.filled;
}

namespace {
// age in microseconds -> whole ticks q and the remainder r (0..999), exactly, without a division.
inline void split_age(uint32_t age_us, uint16_t& q, uint16_t& r) {
    // (age < 65536: one 16x16 product, then 16-bit arithmetic; the same values as in 32 bits)
    const uint16_t a = static_cast<uint16_t>(age_us);
    uint16_t qq = static_cast<uint16_t>(static_cast<uint32_t>(mul_us16(a, 16777)) >> 24);  // floor(age / 1000) or one less
    uint16_t rr = static_cast<uint16_t>(a - static_cast<uint16_t>(qq * 1000u));
    if (rr >= 1000u) {
        ++qq;
        rr = static_cast<uint16_t>(rr - 1000u);
    }
    q = qq;
    r = rr;
}

inline int32_t hist_at(const AxisEstimator& e, uint16_t back) {
    return wrap_add(e.hist[(e.head - back) & (kHistory - 1)], e.corr);
}

inline Angle history(const AxisEstimator& e, uint32_t age_us) {
    if (age_us >= uint32_t{65536}) age_us = uint32_t{65535};
    uint16_t q, r;
    split_age(age_us, q, r);
    const uint16_t avail = static_cast<uint16_t>(e.filled - 1);  // oldest usable age in ticks
    if (q >= avail) return Angle{hist_at(e, avail)};
    const int32_t a = hist_at(e, q);
    if (r == 0) return Angle{a};
    const int32_t b = hist_at(e, static_cast<uint16_t>(q + 1));
    const int16_t fr = static_cast<int16_t>(sar32<9>(mul_us16(r, 16777)));  // r/1000 in Q15: (r 33554) >> 10
    return Angle{a + mulk_raw<15>(b - a, fr)};
}

}  // namespace

Angle est_history(const AxisEstimator& e, uint32_t age_us) { return history(e, age_us); }

bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, uint32_t age_us) {
    if (age_us >= static_cast<uint32_t>(kHistory - 2) * uint32_t{1000}) return false;
    const Angle pred = history(e, age_us);
    const Angle nu = y - pred;
    const Angle dth = mulk<28>(nu, p.est_l1);
    e.theta = e.theta + dth;
    e.omega = e.omega + mulk<24>(nu, p.est_l2);
    e.bias = clamp(e.bias + mulk<24>(nu, p.est_l3), -p.force_max, p.force_max);
    e.corr = wrap_add(e.corr, dth.raw);
    return true;
}

}  // namespace wrist
