#include "estimator.h"

namespace wrist {

void est_reset(AxisEstimator& e, Angle theta0) {
    e.theta = theta0;
    e.omega = Rate{0};
    e.bias = Force{0};
    e.corr = 0;
    for (int i = 0; i < kHistory; ++i) e.hist[i] = theta0.raw;
    e.head = 0;
    e.filled = 1;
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

Angle est_history(const AxisEstimator& e, uint32_t age_us) {
    if (age_us >= uint32_t{65536}) age_us = uint32_t{65535};
    HistoryAge a = est_age(age_us);
    if (!a.usable) {  // beyond the corrections' limit: the oldest stored point
        a.ticks = kHistory;
        a.frac = 0;
    }
    return detail::est_history_at(e, a);
}

bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, uint32_t age_us) {
    return est_correct(e, p, y, est_age(age_us));
}

}  // namespace wrist
