// Controller::estimate (on the AVR est_tick's assembly) against estimate_c (the portable C++, the
// host's only code) from the same controller and input, over a closed loop of random inputs:
// built for the host (g++) and for the ATmega2560 (avr-g++, run in simavr) by
// tests/test_avr_glue.py. Each case copies the running controller twice, runs estimate on one
// and estimate_c on the other and compares the flags and the whole controllers (the estimates in
// the checksums: the pointers and padding differ between the compilers); the loop then
// goes on with the tick. The inputs: every delay (0..2), one and two axes, the first tick after a
// reset (no prediction), no sample, samples newer than the tick (since < 0), ages at the
// history's bound (61,999 and 62,000 us) and beyond, whole ticks (frac 0), raw extreme angles.
// After each tick, the model force every prediction takes (AxisControl::model) is est_model of the
// estimate it starts from, with the law changed between ticks now and then (set_kind).
// Output: the checksum of estimate's results, that of estimate_c's, the number of cases that
// differ (8 hex digits each).
#include <stdint.h>
#include <string.h>

#include "check_io.h"
#include "controller.h"

using namespace wrist;

namespace {

CheckXorshift g_rng{2463534242u};
uint32_t rnd() { return g_rng.next(); }
uint32_t g_acc = 0, g_acc_c = 0, g_bad = 0;
void mix(uint32_t& acc, uint32_t v) { acc = ((acc << 5) | (acc >> 27)) ^ v; }
// the estimates (the pointers and the padding differ between the compilers: memcmp for the rest)
void mix_estimates(uint32_t& acc, const Controller& c) {
    for (int a = 0; a < kAxes; ++a) {
        const AxisEstimator& e = c.estimator(a);
        mix(acc, static_cast<uint32_t>(e.theta.raw));
        mix(acc, static_cast<uint32_t>(e.omega.raw));
        mix(acc, static_cast<uint32_t>(e.bias.raw));
        mix(acc, static_cast<uint32_t>(e.corr));
        mix(acc, e.head);
        for (int32_t h : e.hist) mix(acc, static_cast<uint32_t>(h));
    }
}

gen::Params g_params = gen::kDefaultParams;
Tables g_tables;
Controller g_ctl, g_a, g_c;

uint32_t since_us() {
    const uint32_t r = rnd();
    switch (r & 7u) {
        case 0: return 0u - (rnd() % 5000u);  // newer than the tick
        case 1: return (r & 8u) ? 61999u : 62000u;
        case 2: return (rnd() % 62u) * 1000u;  // whole ticks
        case 3: return rnd();  // any
        case 4: return 62000u + rnd() % 100000u;
        default: return rnd() % 62000u;
    }
}

}  // namespace

int main() {
    check_begin();
    g_tables = default_tables();
    g_ctl.init(&g_params, &g_tables, ControllerKind::Smc);
    TickInput in{};
    TickOutput out{};
    uint32_t now = 12345u;
    for (uint16_t phase = 0; phase < 6; ++phase) {
        g_ctl.set_actuation_delay(static_cast<uint8_t>(phase % 3u));  // (and the reset: started_ 0)
        g_ctl.set_axes(phase == 4 ? 1 : 2);
        for (uint16_t n = 0; n < 300; ++n) {
            in.now_us = now;
            for (int a = 0; a < kAxes; ++a) {
                in.ref[a].pos.raw = static_cast<int32_t>(rnd()) >> 4;
                in.ref[a].vel.raw = static_cast<int32_t>(rnd()) >> 8;
                in.ref[a].ff.raw = static_cast<int32_t>(rnd()) >> 10;
            }
            const uint32_t r = rnd();
            in.camera.valid = static_cast<uint8_t>((r & 3u) != 0u);
            in.camera.capture_us = now - since_us();
            for (int a = 0; a < kAxes; ++a) {
                in.camera.angle[a].raw = in.ref[a].pos.raw + (static_cast<int32_t>(rnd()) >> 12);
            }
            if ((r >> 4) % 37u == 0u) in.camera.angle[(r >> 9) & 1u].raw = (r & 0x100u) ? kI32Max : kI32Min;
            memcpy(&g_a, &g_ctl, sizeof g_ctl);
            memcpy(&g_c, &g_ctl, sizeof g_ctl);
            const uint8_t fa = g_a.estimate(in);
            const uint8_t fc = g_c.estimate_c(in);
            mix(g_acc, fa);
            mix(g_acc_c, fc);
            mix_estimates(g_acc, g_a);
            mix_estimates(g_acc_c, g_c);
            if (fa != fc || memcmp(&g_a, &g_c, sizeof g_a) != 0) ++g_bad;
            g_ctl.tick(in, out);
            if ((r >> 12) % 23u == 0u) g_ctl.set_kind(static_cast<ControllerKind>((r >> 17) & 3u));
            for (int a = 0; a < kAxes; ++a) {  // (what the next tick's predictions take)
                const AxisEstimator& e = g_ctl.estimator(a);
                if (g_ctl.control(a).model.raw != est_model(g_params, e.theta, e.omega).raw) ++g_bad;
            }
            now += 1000u;
        }
    }
    check_hex32_line(g_acc);
    check_hex32_line(g_acc_c);
    check_hex32_line(g_bad);
    check_end();
    return 0;
}
