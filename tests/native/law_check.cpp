// The control laws on their own, as one checksum per parameter set of every output of many calls:
// built for the host (g++) and for the ATmega2560 (avr-g++, run in simavr) by
// tests/test_avr_laws.py, which wants the same checksums from both. The AVR's smc and paper laws
// are assembly for the default parameters and jump to the C++ otherwise: the sets cover both
// (P2 != 1, 1/phi != 1, a negative force_max or s_w_max), and the inputs small tracking errors,
// large ones, holding at 0 and raw extremes, so that every branch of the assembly runs; the same
// for smc_law2, both axes' default law in one call.
#include <stdint.h>

#include "check_io.h"
#include "control.h"
#include "estimator.h"

using namespace wrist;

namespace {

CheckLcg g_rng{987654321u};
uint32_t rnd() { return g_rng.next(); }
int32_t sym(int32_t range) {
    return static_cast<int32_t>(rnd() % (2u * static_cast<uint32_t>(range) + 1u)) - range;
}
int32_t raw32() { return static_cast<int32_t>(rnd()); }
// +-127 2^16, within 2^9: where the smc law's 16-bit errors change scale
int32_t edge() { return ((rnd() & 1u) ? 1 : -1) * (int32_t{127} << 16) + sym(int32_t{1} << 9); }
uint32_t g_acc = 0;
void mix(int32_t v) { g_acc = ((g_acc << 5) | (g_acc >> 27)) ^ static_cast<uint32_t>(v); }

struct In {
    AxisRef ref;  // (its ff from acc and the set's parameters, at the call)
    Accel acc;
    Angle theta;
    Rate omega;
    Sigma w;  // the smc's integral term ki z
};

In inputs(int kind) {
    constexpr int32_t kRad = 268435456;  // 1 rad in Q3_28
    constexpr int32_t kRate = 16777216;  // 1 rad/s in Q7_24
    constexpr int32_t kS = 1048576;      // 1 rad/s in Q11_20
    In in;
    in.ref.pos = Angle{sym(kRad / 2)};
    in.ref.vel = Rate{sym(2 * kRate)};
    in.acc = Accel{sym(30 * 1048576)};
    switch (kind) {
        case 0:  // tracking: small errors
            in.theta = Angle{in.ref.pos.raw + sym(kRad / 200)};
            in.omega = Rate{in.ref.vel.raw + sym(kRate / 10)};
            in.w = Sigma{sym(kS / 2)};
            if ((rnd() & 3u) == 0u) in.theta = Angle{in.ref.pos.raw + edge()};
            if ((rnd() & 3u) == 0u) in.omega = Rate{in.ref.vel.raw + edge()};
            break;
        case 1:  // large errors
            in.theta = Angle{in.ref.pos.raw + sym(kRad / 3)};
            in.omega = Rate{sym(8 * kRate)};
            in.w = Sigma{sym(60 * kS)};
            break;
        case 2:  // holding 0, sigma often exactly 0
            in.ref = AxisRef{Angle{0}, Rate{0}, Fx<19>{0}};
            in.acc = Accel{0};
            in.theta = Angle{(rnd() & 1u) ? 0 : sym(kRad / 3000)};
            in.omega = Rate{(rnd() & 1u) ? 0 : sym(kRate / 50)};
            in.w = Sigma{sym(kS / 20)};
            break;
        default: {  // raw extremes
            const int32_t ext[] = {kI32Min, kI32Max, 0, -1, 1};
            in.ref = AxisRef{Angle{raw32()}, Rate{raw32()}, Fx<19>{0}};
            in.acc = Accel{raw32()};
            in.theta = Angle{raw32()};
            in.omega = Rate{raw32()};
            in.w = Sigma{raw32() >> (rnd() & 7u)};
            if ((rnd() & 3u) == 0u) in.theta.raw = ext[rnd() % 5u];
            if ((rnd() & 3u) == 0u) in.ref.pos.raw = ext[rnd() % 5u];
            if ((rnd() & 3u) == 0u) in.omega.raw = ext[rnd() % 5u];
            if ((rnd() & 3u) == 0u) in.ref.vel.raw = ext[rnd() % 5u];
            break;
        }
    }
    return in;
}

}  // namespace

int main() {
    check_begin();
    const Tables t = default_tables();
    for (int set = 0; set < 4; ++set) {
        gen::Params p = gen::kDefaultParams;
        if (set == 1) {
            p.sp_p2.raw = 1000;
            p.s_inv_phi.raw = 2000;
        } else if (set == 2) {
            p.force_max.raw = -p.force_max.raw;
        } else if (set == 3) {
            p.s_w_max.raw = -5;
        }
        g_acc = 0;
        for (int kind = 0; kind < 4; ++kind) {
            for (int n = 0; n < 250; ++n) {
                In in = inputs(kind);
                in.ref.ff = ref_ff(p, in.acc);
                for (int law = 0; law < 3; ++law) {
                    AxisControl c;
                    control_reset(c);
                    c.w = in.w;
                    Sigma sg{0};
                    LawOut r;
                    if (law == 0) {
                        r = smc_law(p, t, c, in.ref, in.theta, in.omega, sg);
                    } else {
                        r = smc_paper_law(law == 2, p, t, in.ref, in.theta, in.omega, sg);
                    }
                    mix(r.u.raw);
                    mix(r.sat);
                    mix(sg.raw);
                    mix(c.w.raw);
                    if (law == 0) mix(c.model.raw);
                }
                // both axes at once (smc_law2, on the AVR its own routine): these inputs on axis 0, the
                // next ones on axis 1
                In in1 = inputs(kind);
                in1.ref.ff = ref_ff(p, in1.acc);
                AxisControl c2[2];
                control_reset(c2[0]);
                control_reset(c2[1]);
                c2[0].w = in.w;
                c2[1].w = in1.w;
                const AxisRef ref2[2] = {in.ref, in1.ref};
                AxisEstimator e2[2] = {};  // (the law reads only theta and omega)
                e2[0].theta = in.theta;
                e2[1].theta = in1.theta;
                e2[0].omega = in.omega;
                e2[1].omega = in1.omega;
                Force f2[2] = {Force{0}, Force{0}};
                Sigma s2[2] = {Sigma{0}, Sigma{0}};
                mix(smc_law2(p, t, c2, ref2, e2, f2, s2));
                for (int a = 0; a < 2; ++a) {
                    mix(f2[a].raw);
                    mix(s2[a].raw);
                    mix(c2[a].w.raw);
                    mix(c2[a].model.raw);
                }
            }
        }
        check_hex32_line(g_acc);
    }
    check_end();
    return 0;
}
