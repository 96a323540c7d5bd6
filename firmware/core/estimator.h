// The per-axis state estimator: delayed, noisy camera angles plus the commanded force through
// the model -> theta and theta' every 1 ms tick, in fixed point.
//
// Prediction (every tick, the model m theta'' = u - c theta' - k theta, semi-implicit Euler
// with a trapezoidal angle step):
//     omega' = omega + (dt/m) (u + b) - (c dt/m) omega - (k dt/m) theta
//     theta' = theta + dt (omega + omega') / 2
// u is the mean force over the last tick (the actuation ramps from one tick's force to the next).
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
    int32_t hist[kHistory];  // predicted angle at each tick minus corr at the time it was stored
    uint8_t head;  // slot of the current tick
    uint8_t filled;
};

void est_reset(AxisEstimator& e, Angle theta0);
// Advance one tick with the mean force over it, and record the prediction for the new tick.
void est_predict(AxisEstimator& e, const gen::Params& p, Force u_mean);
// A sample's age as a place in the history: whole ticks back and the fraction of the next
// tick (Q15). The same for every axis of a sample: computed once per sample.
struct HistoryAge {
    uint16_t ticks;
    int16_t frac;  // Q15, 0 <= frac < 32768
    bool usable;   // false: older than the history
};
HistoryAge est_age(uint32_t age_us);
// Apply a camera sample captured at `age` before the current tick. Returns false (and changes
// nothing) when the sample is older than the history.
bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, const HistoryAge& age);
bool est_correct(AxisEstimator& e, const gen::Params& p, Angle y, uint32_t age_us);
// The predicted angle at the current tick's time minus age_us (for tests and telemetry).
Angle est_history(const AxisEstimator& e, uint32_t age_us);

}  // namespace wrist
