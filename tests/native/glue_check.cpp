// The control tick's own assembly helpers against their portable C++, over random and extreme
// inputs: built for the host (g++) and for the ATmega2560 (avr-g++, run in simavr) by
// tests/test_avr_glue.py. Each case runs the helper (on the AVR its assembly) and its _c
// reference (the portable C++, the host's only code) on the same inputs and compares every output.
// Output: the checksum of the helpers' results, the checksum of the references', the number of
// cases that differ (8 hex digits each). The test wants the first two equal to the host's and no
// difference.
//
// est_outputs: estimates from tracking to raw extremes (omega's rounding at 32767, the look-ahead
// saturating), any dt, every delay (0..2), both axes' slots; est_outputs2 the same for both axes.
// est_predict_from: every slot of the force ring and delay, raw forces in it, the prediction
// (est_predict's own assembly, tests/test_avr_estimator.py) from states in range.
// ForceHistory::push, amend: raw forces (INT32_MIN's half included) into every slot, a half that
// is another force's (|half| <= 2^30), slots that are sums of two such (the sums are in range).
// detail::accel_q88: amax of every magnitude, both signs, the clamp's edges.
// detail::deliver2 (the tick's delivered forces into both rings): see check_deliver2.
// act_tensions: forces in range, beyond it and raw extremes (INT32_MIN, INT32_MAX, 0, +-1), the
// flexion force 0 (one-axis runs) or not, the default parameters and random ones (any half_cos,
// pretension and bounds: lifted, clipped and saturated tensions, tmin > tmax). A case whose C++
// would overflow a plain (non-saturating) int32 operation is left out: its value is undefined.
#include <stdint.h>
#include <string.h>

#include "actuation.h"
#include "check_io.h"
#include "controller.h"

using namespace wrist;

namespace {

CheckXorshift g_rng{88172645u};
uint32_t rnd() { return g_rng.next(); }
int32_t sym(int32_t range) {
    const uint32_t r = static_cast<uint32_t>(range);
    return static_cast<int32_t>(rnd() % (2u * r + 1u) - r);
}
const int32_t kExt[] = {kI32Min, kI32Max, 0, -1, 1, kI32Min + 1, kI32Max - 1};
int32_t ext() { return kExt[rnd() % 7u]; }

uint32_t g_acc = 0, g_acc_c = 0, g_bad = 0;
void mix(uint32_t& acc, int32_t v) { acc = ((acc << 5) | (acc >> 27)) ^ static_cast<uint32_t>(v); }

int32_t state_word(int32_t scale) {
    switch (rnd() & 7u) {
        case 0: return ext();
        case 1: return static_cast<int32_t>(rnd());
        case 2: return static_cast<int32_t>((rnd() & 0xffff8000u) | 0x7fff8000u);  // high word 32767, rounding up
        default: return sym(scale);
    }
}

void check_outputs() {
    AxisEstimator e;
    memset(&e, 0, sizeof e);
    e.theta = Angle{state_word(INT32_C(1) << 28)};
    e.omega = Rate{state_word(INT32_C(5) << 24)};
    const K<24> dt{(rnd() & 3u) == 0 ? static_cast<int16_t>(rnd()) : gen::kDefaultParams.est_dt.raw};
    const uint8_t delay = static_cast<uint8_t>(rnd() % 3u);
    const int a = static_cast<int>(rnd() & 1u);
    TickOutput oa, oc;
    memset(&oa, 0x5a, sizeof oa);
    memset(&oc, 0x5a, sizeof oc);
    const Angle na = detail::est_outputs(e, oa, a, dt, delay);
    const Angle nc = detail::est_outputs_c(e, oc, a, dt, delay);
    mix(g_acc, na.raw);
    mix(g_acc_c, nc.raw);
    bool same = na.raw == nc.raw;
    for (int i = 0; i < kAxes; ++i) {
        mix(g_acc, oa.theta[i].raw);
        mix(g_acc, oa.omega[i].raw);
        mix(g_acc_c, oc.theta[i].raw);
        mix(g_acc_c, oc.omega[i].raw);
    }
    same = same && memcmp(&oa, &oc, sizeof oa) == 0;
    if (!same) ++g_bad;
}

// est_outputs2: both axes' outputs and look-aheads in one block, against est_outputs_c for each
void check_outputs2() {
    AxisEstimator e[kAxes];
    memset(e, 0, sizeof e);
    for (AxisEstimator& x : e) {
        x.theta = Angle{state_word(INT32_C(1) << 28)};
        x.omega = Rate{state_word(INT32_C(5) << 24)};
        x.bias = Force{static_cast<int32_t>(rnd())};  // (not read: any value)
    }
    const K<24> dt{(rnd() & 3u) == 0 ? static_cast<int16_t>(rnd()) : gen::kDefaultParams.est_dt.raw};
    const uint8_t delay = static_cast<uint8_t>(rnd() % 3u);
    TickOutput oa, oc;
    memset(&oa, 0x5a, sizeof oa);
    memset(&oc, 0x5a, sizeof oc);
    Angle na0, na1;
    detail::est_outputs2(e, oa, dt, delay, na0, na1);
    const Angle nc0 = detail::est_outputs_c(e[0], oc, 0, dt, delay);
    const Angle nc1 = detail::est_outputs_c(e[1], oc, 1, dt, delay);
    mix(g_acc, na0.raw);
    mix(g_acc, na1.raw);
    mix(g_acc_c, nc0.raw);
    mix(g_acc_c, nc1.raw);
    for (int i = 0; i < kAxes; ++i) {
        mix(g_acc, oa.theta[i].raw);
        mix(g_acc, oa.omega[i].raw);
        mix(g_acc_c, oc.theta[i].raw);
        mix(g_acc_c, oc.omega[i].raw);
    }
    if (na0.raw != nc0.raw || na1.raw != nc1.raw || memcmp(&oa, &oc, sizeof oa) != 0) ++g_bad;
}

void check_predict_from() {
    AxisEstimator ea, ec;
    memset(&ea, 0, sizeof ea);
    ea.theta = Angle{sym(INT32_C(1) << 28)};
    ea.omega = Rate{sym(INT32_C(5) << 24)};
    ea.bias = Force{sym(INT32_C(2) << 24)};
    ea.corr = static_cast<int32_t>(rnd());
    ea.head = static_cast<uint8_t>(rnd() & (kHistory - 1));
    for (int i = 0; i < kHistory; ++i) ea.hist[i] = static_cast<int32_t>(rnd());
    ec = ea;
    Controller::ForceHistory h;
    for (Force& f : h.mean) f = Force{(rnd() & 3u) == 0 ? static_cast<int32_t>(rnd()) : sym(INT32_C(10) << 24)};
    h.half = static_cast<int32_t>(rnd());
    h.newest = static_cast<uint8_t>(rnd() & (Controller::ForceHistory::kSize - 1));
    const uint8_t d = static_cast<uint8_t>(rnd() % (Controller::kMaxDelay + 1u));
    const gen::Params& p = gen::kDefaultParams;
    // the force in range for the prediction (|u + bias| within its bound): only the slot matters here
    for (Force& f : h.mean) f = Force{f.raw >> 3};
    const Force model{(rnd() & 3u) == 0 ? static_cast<int32_t>(rnd()) : sym(INT32_C(10) << 24)};
    detail::est_predict_from(ea, p, h, d, model);
    est_predict_c(ec, p, h.at(d), model);
    mix(g_acc, ea.theta.raw);
    mix(g_acc, ea.omega.raw);
    mix(g_acc, ea.hist[ea.head]);
    mix(g_acc_c, ec.theta.raw);
    mix(g_acc_c, ec.omega.raw);
    mix(g_acc_c, ec.hist[ec.head]);
    if (memcmp(&ea, &ec, sizeof ea) != 0) ++g_bad;
}

void check_push() {
    Controller::ForceHistory a;
    for (Force& f : a.mean) f = Force{static_cast<int32_t>(rnd())};
    a.half = static_cast<int32_t>(rnd()) >> 1;
    a.newest = static_cast<uint8_t>(rnd() & (Controller::ForceHistory::kSize - 1));
    Controller::ForceHistory c = a;
    const Force f{(rnd() & 3u) == 0 ? ext() : static_cast<int32_t>(rnd())};
    if (rnd() & 1u) {
        for (Force& m : a.mean) m = Force{(static_cast<int32_t>(rnd()) >> 1) + a.half};
        c = a;
        a.amend(f);
        c.amend_c(f);
    } else {
        a.push(f);
        c.push_c(f);
    }
    bool same = a.half == c.half && a.newest == c.newest;
    mix(g_acc, a.half);
    mix(g_acc, a.newest);
    mix(g_acc_c, c.half);
    mix(g_acc_c, c.newest);
    for (int i = 0; i < Controller::ForceHistory::kSize; ++i) {
        mix(g_acc, a.mean[i].raw);
        mix(g_acc_c, c.mean[i].raw);
        same = same && a.mean[i].raw == c.mean[i].raw;
    }
    if (!same) ++g_bad;
}

int32_t force(int kind) {
    switch (kind & 7) {
        case 0: return ext();
        case 1: return static_cast<int32_t>(rnd());
        case 2: return 0;
        default: return sym(INT32_C(20) << 24);  // +-20 N
    }
}

int64_t clamp64(int64_t v) { return v < kI32Min ? kI32Min : (v > kI32Max ? kI32Max : v); }

// act_tensions_c's plain int32 operations stay defined: pre -+ a0 and tmin - lowest
bool defined_tensions(const gen::Params& p, Force u0, Force u1) {
    const int64_t a0 = mulf_raw<16>(u0.raw, p.act_half_cos.raw);
    const int64_t a1 = u1.raw == 0 ? 0 : mulf_raw<16>(u1.raw, p.act_half_cos.raw);
    const int64_t rad = p.act_pre.raw - a0, uln = p.act_pre.raw + a0;
    if (rad != clamp64(rad) || uln != clamp64(uln)) return false;
    int64_t lo = clamp64(rad - a1);
    const int64_t t[3] = {clamp64(rad + a1), clamp64(uln - a1), clamp64(uln + a1)};
    for (int64_t v : t) lo = v < lo ? v : lo;
    const int64_t lift = p.act_tmin.raw - lo;
    return lo >= p.act_tmin.raw || lift == clamp64(lift);
}

void check_tensions(const gen::Params& p, Force u0, Force u1) {
    if (!defined_tensions(p, u0, u1)) return;
    Force a[kMotors], c[kMotors];
    const uint8_t fa = act_tensions(p, u0, u1, a);
    const uint8_t fc = act_tensions_c(p, u0, u1, c);
    bool same = fa == fc;
    mix(g_acc, fa);
    mix(g_acc_c, fc);
    for (int i = 0; i < kMotors; ++i) {
        mix(g_acc, a[i].raw);
        mix(g_acc_c, c[i].raw);
        same = same && a[i].raw == c[i].raw;
    }
    if (!same) ++g_bad;
}

void check_accel() {
    const int32_t edges[] = {0, 1, 255, 256, 257, 511, 0x7fff00, 0x7fffff, 0x800000, 0x800100, -1, -256, -257};
    const uint32_t r = rnd();
    int32_t x;
    switch (r & 3u) {
        case 0: x = edges[(r >> 2) % 13u]; break;
        case 1: x = ext(); break;
        case 2: x = static_cast<int32_t>(rnd() >> (rnd() % 32u)) * ((rnd() & 1u) ? 1 : -1); break;
        default: x = static_cast<int32_t>(rnd()); break;
    }
    const int16_t a = detail::accel_q88(x), c = detail::accel_q88_c(x);
    mix(g_acc, a);
    mix(g_acc_c, c);
    if (a != c) ++g_bad;
}

gen::Params tension_params(int set) {
    gen::Params p = gen::kDefaultParams;
    switch (set) {
        case 1:  // random coefficient and bounds around the defaults' scale
            p.act_half_cos.raw = static_cast<int16_t>(rnd());
            p.act_pre.raw = sym(INT32_C(40) << 24);
            p.act_tmin.raw = sym(INT32_C(40) << 24);
            p.act_tmax.raw = sym(INT32_C(80) << 24);
            break;
        case 2:  // raw bounds
            p.act_half_cos.raw = static_cast<int16_t>(rnd());
            p.act_pre.raw = static_cast<int32_t>(rnd()) >> (rnd() & 3u);
            p.act_tmin.raw = static_cast<int32_t>(rnd());
            p.act_tmax.raw = (rnd() & 1u) ? ext() : static_cast<int32_t>(rnd());
            break;
        case 3:  // extreme coefficient
            p.act_half_cos.raw = (rnd() & 1u) ? int16_t{-32768} : int16_t{32767};
            break;
        default:
            break;
    }
    return p;
}

// detail::deliver2: forces in range, beyond it and raw extremes, each the last push of its ring
// (deliver2's contract: the tick pushes them first), rings of any slots and newest; shortfall sums
// of every size within +-4094, 0 among them; any coefficient; force_max the default, any positive,
// negative or an extreme; one axis or both. (On the AVR its constants come from the act_steps
// call before it: act_derive_limits here.)
void check_deliver2() {
    gen::Params p = gen::kDefaultParams;
    const uint32_t r = rnd();
    if ((r & 7u) == 0) p.act_cos_per_step.raw = static_cast<int16_t>(rnd());
    const uint32_t k = (r >> 3) & 7u;
    if (k == 0) p.force_max.raw = ext();
    if (k == 1) p.force_max.raw = static_cast<int32_t>(rnd());
#if defined(__AVR__)
    detail::act_derive_limits(p, false);
#endif
    Force force[2];
    Controller::ForceHistory a[2];
    for (int i = 0; i < 2; ++i) {
        const uint32_t q = rnd();
        force[i] = Force{(q & 3u) == 0 ? ext() : ((q & 3u) == 1 ? static_cast<int32_t>(rnd()) : sym(INT32_C(20) << 24))};
        for (Force& f : a[i].mean) f = Force{static_cast<int32_t>(rnd())};
        a[i].half = static_cast<int32_t>(rnd()) >> 1;
        a[i].newest = static_cast<uint8_t>(rnd() & (Controller::ForceHistory::kSize - 1));
        a[i].push_c(force[i]);
    }
    Controller::ForceHistory c[2] = {a[0], a[1]};
    const int16_t su = (r & 0x300u) == 0 ? int16_t{0} : static_cast<int16_t>(sym(4094));
    const int16_t sf = (r & 0xc00u) == 0 ? int16_t{0} : static_cast<int16_t>(sym(4094));
    const bool both = (r & 0x3000u) != 0;
    detail::deliver2(p, su, sf, force, a, both);
    detail::deliver2_c(p, su, sf, force, c, both);
    bool same = true;
    for (int i = 0; i < 2; ++i) {
        mix(g_acc, a[i].half);
        mix(g_acc_c, c[i].half);
        same = same && a[i].half == c[i].half && a[i].newest == c[i].newest;
        for (int j = 0; j < Controller::ForceHistory::kSize; ++j) {
            mix(g_acc, a[i].mean[j].raw);
            mix(g_acc_c, c[i].mean[j].raw);
            same = same && a[i].mean[j].raw == c[i].mean[j].raw;
        }
    }
    if (!same) ++g_bad;
}

}  // namespace

int main() {
    check_begin();
    for (int i = 0; i < 6000; ++i) check_outputs();
    for (int i = 0; i < 4000; ++i) check_outputs2();
    for (int i = 0; i < 3000; ++i) check_predict_from();
    for (int i = 0; i < 3000; ++i) check_push();
    for (int i = 0; i < 4000; ++i) check_accel();
    for (int i = 0; i < 6000; ++i) check_deliver2();
    for (int set = 0; set < 4; ++set) {
        for (int i = 0; i < 1500; ++i) {
            const gen::Params p = tension_params(set);
            const Force u0{force(static_cast<int>(rnd() & 7u))};
            const Force u1{(rnd() & 3u) == 0 ? 0 : force(static_cast<int>(rnd() & 7u))};
            check_tensions(p, u0, u1);
        }
    }
    check_hex32_line(g_acc);
    check_hex32_line(g_acc_c);
    check_hex32_line(g_bad);
    check_end();
    return 0;
}
