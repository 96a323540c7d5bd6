// The estimator's prediction and correction on their own, over random and extreme states and
// inputs: built for the host (g++) and for the ATmega2560 (avr-g++, run in simavr) by
// tests/test_avr_estimator.py. Each case runs est_predict / est_correct (on the AVR the assembly of
// estimator_avr.cpp) and est_predict_c / est_correct_c (the portable C++) from the same state and
// compares every state word (and est_age with est_age_c over every age). Output: the checksum of est_*'s results, the checksum of est_*_c's,
// the number of cases whose states differ (8 hex digits each), then, on the AVR, the cycles of
// one prediction and one correction (decimal). The test wants the first two equal to the host's
// and no difference.
//
// Cases: parameter sets (the defaults, negative and extreme coefficients, zero gains, a
// negative force_max), states from tracking to raw extremes,
// the history filled with small or raw values, its head near the wrap, ages from 0 to past the
// history (frac = 0 on whole milliseconds, ticks up to 61), innovations fine and coarse and
// saturating, the bias at and beyond its clamp; and a closed loop of predictions and corrections.
#include <stdint.h>
#include <string.h>

#include "check_io.h"
#include "estimator.h"

using namespace wrist;

namespace {

CheckXorshift g_rng{2463534242u};
uint32_t rnd() { return g_rng.next(); }
int32_t raw32() { return static_cast<int32_t>(rnd()); }
int32_t sym(int32_t range) {
    const uint32_t r = static_cast<uint32_t>(range);
    return static_cast<int32_t>(rnd() % (2u * r + 1u) - r);
}

uint32_t g_acc = 0, g_acc_c = 0, g_bad = 0;
void mix(uint32_t& acc, int32_t v) { acc = ((acc << 5) | (acc >> 27)) ^ static_cast<uint32_t>(v); }
void mix_state(uint32_t& acc, const AxisEstimator& e) {
    mix(acc, e.theta.raw);
    mix(acc, e.omega.raw);
    mix(acc, e.bias.raw);
    mix(acc, e.corr);
    mix(acc, e.head);
    for (int i = 0; i < kHistory; ++i) mix(acc, e.hist[i]);
}
bool same(const AxisEstimator& a, const AxisEstimator& b) {
    if (a.theta.raw != b.theta.raw || a.omega.raw != b.omega.raw || a.bias.raw != b.bias.raw || a.corr != b.corr ||
        a.head != b.head)
        return false;
    for (int i = 0; i < kHistory; ++i)
        if (a.hist[i] != b.hist[i]) return false;
    return true;
}

constexpr int32_t kRad = 268435456;  // 1 rad in Q3_28
constexpr int32_t kRate = 16777216;  // 1 rad/s, 1 N in Q7_24
constexpr int32_t kB30 = 1073741824;  // 2^30
const int32_t kExt[] = {kI32Min, kI32Max, 0, -1, 1, kI32Min + 1, kI32Max - 1};
int32_t ext() { return kExt[rnd() % 7u]; }

int32_t bound(const gen::Params& p) {
    const int32_t f = p.force_max.raw;
    return f >= kB30 || f <= -kB30 ? kB30 - 1 : f < 0 ? -f : f;
}

gen::Params params(int set) {
    gen::Params p = gen::kDefaultParams;
    switch (set) {
        case 1:  // negative coefficients
            p.est_dt_m.raw = static_cast<int16_t>(-p.est_dt_m.raw);
            p.s_c.raw = static_cast<int16_t>(-p.s_c.raw);
            p.s_k.raw = static_cast<int16_t>(-p.s_k.raw);
            p.est_dt.raw = static_cast<int16_t>(-p.est_dt.raw);
            p.est_l1.raw = static_cast<int16_t>(-p.est_l1.raw);
            p.est_l2.raw = static_cast<int16_t>(-p.est_l2.raw);
            p.est_l3.raw = static_cast<int16_t>(-p.est_l3.raw);
            break;
        case 2:  // extremes
            p.est_dt_m.raw = 32767;
            p.s_c.raw = -32768;
            p.s_k.raw = 32767;
            p.est_dt.raw = -32768;
            p.est_l1.raw = -32768;
            p.est_l2.raw = 32767;
            p.est_l3.raw = -32768;
            p.force_max.raw = kI32Max;
            break;
        case 3:  // zero gains and model (s_k, s_c), no bias allowed
            p.s_c.raw = 0;
            p.s_k.raw = 0;
            p.est_l2.raw = 0;
            p.est_l3.raw = 0;
            p.force_max.raw = 0;
            break;
        case 4:  // a negative force_max (a clamp with lo > hi)
            p.force_max.raw = -p.force_max.raw;
            break;
        case 6:  // the most negative one (-force_max saturates)
            p.force_max.raw = kI32Min;
            break;
        case 5:  // random coefficients
            p.est_dt_m.raw = static_cast<int16_t>(rnd());
            p.s_c.raw = static_cast<int16_t>(rnd());
            p.s_k.raw = static_cast<int16_t>(rnd());
            p.est_dt.raw = static_cast<int16_t>(rnd());
            p.est_l1.raw = static_cast<int16_t>(rnd());
            p.est_l2.raw = static_cast<int16_t>(rnd());
            p.est_l3.raw = static_cast<int16_t>(rnd());
            p.force_max.raw = static_cast<int32_t>(rnd() >> 2);
            break;
        default:
            break;
    }
    return p;
}

void random_state(AxisEstimator& e, int kind, const gen::Params& p) {
    const int32_t fmax = bound(p);  // (|u|, |bias| <= 2^30: u + bias cannot overflow)
    switch (kind) {
        case 0:  // tracking
            e.theta = Angle{sym(kRad)};
            e.omega = Rate{sym(3 * kRate)};
            e.bias = Force{fmax ? sym(fmax / 4) : 0};
            e.corr = sym(kRad / 10);
            for (int i = 0; i < kHistory; ++i) e.hist[i] = e.theta.raw - e.corr + sym(kRad / 100);
            break;
        case 1:  // large
            e.theta = Angle{sym(7 * kRad)};
            e.omega = Rate{sym(100 * kRate)};
            e.bias = Force{fmax ? sym(fmax) : 0};
            e.corr = raw32();
            for (int i = 0; i < kHistory; ++i) {
                const int32_t v = raw32();
                e.hist[i] = v >> (rnd() & 7u);
            }
            break;
        default:  // raw extremes (the bias within +-2^30: u + bias must not overflow)
            e.theta = Angle{(rnd() & 1u) ? ext() : raw32()};
            e.omega = Rate{(rnd() & 1u) ? ext() : raw32()};
            e.bias = Force{(rnd() & 1u) ? ((rnd() & 1u) ? -kB30 : kB30) : (raw32() >> 1)};
            e.corr = (rnd() & 1u) ? ext() : raw32();
            for (int i = 0; i < kHistory; ++i) e.hist[i] = (rnd() & 3u) ? raw32() : ext();
            break;
    }
    e.head = static_cast<uint8_t>((rnd() & 3u) ? (rnd() & 63u) : (rnd() & 1u) ? 0u : 63u);
}

uint32_t random_age_us() {
    switch (rnd() & 7u) {
        case 0:
            return 1000u * (rnd() % 64u);  // whole ticks: frac 0 (up to past the history)
        case 1:
            return 60000u + rnd() % 4000u;  // near and past the history's end
        case 2:
            return rnd() % 2000u;
        case 3:
            return rnd();  // (est_age: unusable)
        default:
            return rnd() % 62000u;
    }
}

int32_t wrap(int32_t a, int32_t b) { return static_cast<int32_t>(static_cast<uint32_t>(a) + static_cast<uint32_t>(b)); }

int32_t random_y(const AxisEstimator& e, const HistoryAge& age) {
    const int32_t h = age.usable ? detail::est_history_at(e, age).raw : e.theta.raw;
    switch (rnd() & 7u) {
        case 0:
            return h;  // no innovation
        case 1:
            return wrap(h, sym(31 * 65536));  // the fine range
        case 2: {  // its edges
            const int32_t edge = (rnd() & 1u) ? 31 * 65536 : -31 * 65536;
            return wrap(h, edge + sym(2));
        }
        case 3:
            return (rnd() & 1u) ? ext() : raw32();  // coarse, saturating
        case 4:
            return wrap(h, sym(kRad / 4));  // coarse
        default:
            return wrap(h, sym(kRad / 2000));  // camera noise
    }
}

uint16_t g_cyc_predict = 0xFFFF, g_cyc_correct = 0xFFFF;

// The model force: the state's own (est_model, as the tick's law gives it) or any, to the
// extremes (u + bias - model saturating)
Force random_model(const AxisEstimator& e, const gen::Params& p) {
    switch (rnd() & 3u) {
        case 0: return Force{ext()};
        case 1: return Force{raw32()};
        default: return est_model(p, e.theta, e.omega);
    }
}

void check_predict(const AxisEstimator& e0, const gen::Params& p, Force u, Force model) {
    AxisEstimator a, c;
    memcpy(&a, &e0, sizeof a);
    memcpy(&c, &e0, sizeof c);
    const uint16_t t0 = check_now();
    est_predict(a, p, u, model);
    const uint16_t t1 = check_now();
    if (static_cast<uint16_t>(t1 - t0) < g_cyc_predict) g_cyc_predict = static_cast<uint16_t>(t1 - t0);
    est_predict_c(c, p, u, model);
    mix_state(g_acc, a);
    mix_state(g_acc_c, c);
    if (!same(a, c)) ++g_bad;
}

void check_correct(const AxisEstimator& e0, const gen::Params& p, Angle y, const HistoryAge& age) {
    AxisEstimator a, c;
    memcpy(&a, &e0, sizeof a);
    memcpy(&c, &e0, sizeof c);
    const uint16_t t0 = check_now();
    const bool ra = est_correct(a, p, y, age);
    const uint16_t t1 = check_now();
    if (ra && age.frac != 0 && static_cast<uint16_t>(t1 - t0) < g_cyc_correct) g_cyc_correct = static_cast<uint16_t>(t1 - t0);
    const bool rc = est_correct_c(c, p, y, age);
    mix_state(g_acc, a);
    mix(g_acc, ra);
    mix_state(g_acc_c, c);
    mix(g_acc_c, rc);
    if (!same(a, c) || ra != rc) ++g_bad;
}

void put_dec(uint16_t v) {
    char b[6];
    int n = 0;
    do {
        b[n++] = static_cast<char>('0' + v % 10u);
        v = static_cast<uint16_t>(v / 10u);
    } while (v);
    while (n) check_put(static_cast<uint8_t>(b[--n]));
}

}  // namespace

int main() {
    check_begin();
#ifdef __AVR__
    TCCR1B = _BV(CS10);  // Timer1 at clk/1 (check_now)
#endif
    // est_age (assembly on the AVR) against est_age_c: every age to past the history, random ones
    for (uint32_t n = 0; n < 70000u + 2000u; ++n) {
        uint32_t us = n;
        if (n >= 70000u) {
            us = rnd();
            us >>= rnd() & 15u;
        }
        const HistoryAge a = est_age(us), c = est_age_c(us);
        mix(g_acc, a.ticks);
        mix(g_acc, a.frac);
        mix(g_acc, a.usable);
        mix(g_acc_c, c.ticks);
        mix(g_acc_c, c.frac);
        mix(g_acc_c, c.usable);
        if (a.ticks != c.ticks || a.frac != c.frac || a.usable != c.usable) ++g_bad;
    }
    static AxisEstimator e;
    for (int set = 0; set < 7; ++set) {
        const gen::Params p = params(set);
        const int32_t fmax = bound(p);  // (|u|, |bias| <= 2^30: u + bias cannot overflow)
        for (int kind = 0; kind < 3; ++kind) {
            for (int n = 0; n < 120; ++n) {
                random_state(e, kind, p);
                const int32_t u = kind == 2 ? ((rnd() & 1u) ? ((rnd() & 1u) ? -kB30 : kB30 - 1) : (raw32() >> 2))
                                            : (fmax ? sym(fmax) : 0);
                check_predict(e, p, Force{u}, random_model(e, p));
                const HistoryAge age = est_age(random_age_us());
                check_correct(e, p, Angle{random_y(e, age)}, age);
            }
        }
        // a closed loop: predictions with a force that pushes, a correction every other tick with
        // a latency of 20-40 ms and noise (the state's own evolution, the history wrapping)
        if (bound(p) >= (int32_t{1} << 28)) continue;  // (the bias may reach force_max: u + bias must not overflow)
        est_reset(e, Angle{sym(kRad / 4)});
        int32_t truth = 0;
        for (int n = 0; n < 400; ++n) {
            const int32_t u = fmax ? sym(fmax) : 0;
            AxisEstimator c;
            memcpy(&c, &e, sizeof c);
            const Force model = est_model(p, e.theta, e.omega);
            est_predict(e, p, Force{u}, model);
            est_predict_c(c, p, Force{u}, model);
            if (!same(e, c)) ++g_bad;
            truth += sym(kRad / 1000);
            if (n & 1) {
                const HistoryAge age = est_age(20000u + rnd() % 20000u);
                const Angle y{truth + sym(kRad / 5000)};
                const bool ra = est_correct(e, p, y, age);
                const bool rc = est_correct_c(c, p, y, age);
                if (!same(e, c) || ra != rc) ++g_bad;
            }
            mix_state(g_acc, e);
            mix_state(g_acc_c, c);
        }
    }
    check_hex32_line(g_acc);
    check_hex32_line(g_acc_c);
    check_hex32_line(g_bad);
    put_dec(g_cyc_predict);
    check_put(' ');
    put_dec(g_cyc_correct);
    check_put('\n');
    check_end();
    return 0;
}
