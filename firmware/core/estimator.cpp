#include "estimator.h"

namespace wrist {

void est_reset(AxisEstimator& e, Angle theta0) {
    e.theta = theta0;
    e.omega = Rate{0};
    e.bias = Force{0};
    e.corr = 0;
    for (int i = 0; i < kHistory; ++i) e.hist[i] = theta0.raw;
    e.head = 0;
}

Angle est_history(const AxisEstimator& e, uint32_t age_us) {
    if (age_us >= uint32_t{65536}) age_us = uint32_t{65535};
    HistoryAge a = est_age(age_us);
    if (!a.usable) {  // beyond the corrections' limit: the oldest stored point
        a.ticks = kHistory - 1;
        a.frac = 0;
    }
    return detail::est_history_at(e, a);
}

bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, uint32_t age_us) {
    return est_correct(e, p, y, est_age(age_us));
}

}  // namespace wrist
