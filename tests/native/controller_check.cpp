// Controller::tick over a scripted closed loop, as one checksum of every output of every tick:
// built for the host (g++) and for the ATmega2560 (avr-g++, run in simavr) by
// tests/test_avr_controller.py, which wants the same checksum from both and the pinned one.
//
// The loop: a crude integer plant (the force accelerates a damped spring; plain int32, the same
// on both compilers) seen by a camera with LCG noise and a varying latency, a reference that
// ramps and reverses on both axes, every law in turn, a one-axis section and a few samples with
// extreme raw values, so that the saturating and clipping paths run too.
#include <stdint.h>

#include "check_io.h"
#include "controller.h"

using namespace wrist;

namespace {

CheckLcg g_rng{12345u};
uint32_t rnd() { return g_rng.next(); }
uint32_t g_acc = 0;
void mix(int32_t v) { g_acc = ((g_acc << 5) | (g_acc >> 27)) ^ static_cast<uint32_t>(v); }

gen::Params g_params = gen::kDefaultParams;
Tables g_tables;
Controller g_ctl;

struct Plant {
    int32_t theta;  // Q3_28
    int32_t omega;  // Q7_24
};

// m theta'' = u - c omega - k theta with m ~ 0.044, c ~ 0.1, k ~ 0.6 (the default wrist's order),
// explicit Euler at 1 ms in plain integers (an approximation is fine: it only has to move).
void plant_step(Plant& p, int32_t u_q24) {
    const int32_t acc = (u_q24 >> 4) * 22 / 16 - (p.omega >> 6) * 9 / 16 - (p.theta >> 8) * 7;  // ~ Q7_20 / m
    p.omega += acc / 61;          // ~ dt in Q7_24
    p.theta += (p.omega >> 6) * 4 / 61;  // ~ dt, Q3_28
}

}  // namespace

int main() {
    check_begin();
    g_tables = default_tables();
    g_ctl.init(&g_params, &g_tables, ControllerKind::Smc);
    Plant plant[kAxes] = {{0, 0}, {0, 0}};
    TickInput in{};
    TickOutput out{};
    uint32_t now = 0;
    const ControllerKind kinds[] = {ControllerKind::Smc, ControllerKind::SmcPaper, ControllerKind::Pid,
                                    ControllerKind::SmcSgn, ControllerKind::Smc, ControllerKind::Smc};
    int32_t ref_vel[kAxes] = {0, 0};
    for (uint16_t phase = 0; phase < 6; ++phase) {
        if (phase == 5) g_ctl.set_actuation_delay(2);  // the AVR's (board::kPlanAhead)
        g_ctl.set_kind(kinds[phase]);
        g_ctl.set_axes(phase == 3 ? 1 : 2);
        for (uint16_t n = 0; n < 1200; ++n) {
            in.now_us = now;
            for (int a = 0; a < kAxes; ++a) {
                // ramps of +-0.5 rad/s that reverse every 400 ticks (the flexion axis at half speed)
                const int32_t v = ((n / 400) & 1 ? -1 : 1) * (a == 0 ? 8388608 : 4194304);
                in.ref[a].ff = ref_ff(g_params, Accel{(v - ref_vel[a]) << 6});  // Q11_20 per ms
                ref_vel[a] = v;
                in.ref[a].vel.raw = v;
                in.ref[a].pos.raw += (v >> 6) * 4 / 61;
            }
            const uint32_t r = rnd();
            in.camera.valid = static_cast<uint8_t>((r & 3u) != 0u);
            in.camera.capture_us = now - (r >> 8) % 70000u;  // up to 70 ms: some beyond the history
            for (int a = 0; a < kAxes; ++a) {
                in.camera.angle[a].raw = plant[a].theta + static_cast<int32_t>(rnd() >> 14) - 131072;
            }
            if ((r >> 4) % 97u == 0u) {  // now and then raw extremes
                in.camera.angle[0].raw = (r & 0x100u) ? kI32Max : kI32Min;
                in.ref[1].vel.raw = (r & 0x200u) ? kI32Max : kI32Min;
            }
            g_ctl.tick(in, out);
            for (int a = 0; a < kAxes; ++a) {
                mix(out.force[a].raw);
                mix(out.sigma[a].raw);
                mix(out.theta[a].raw);
                mix(out.omega[a].raw);
                plant_step(plant[a], out.force[a].raw);
            }
            for (int m = 0; m < kMotors; ++m) {
                mix(out.tension[m].raw);
                mix(out.steps[m]);
            }
            mix(out.flags);
            now += 1000u;
        }
    }
    // the table lookups on their own, over the whole grid and beyond it (their AVR paths are assembly)
    for (uint16_t n = 0; n < 3000; ++n) {
        const uint32_t r = rnd();
        const int32_t u = static_cast<int32_t>(rnd()) >> (r & 7u);
        const int32_t f = (r & 0x100u) ? 0 : static_cast<int32_t>(rnd()) >> ((r >> 3) & 7u);
        int16_t dl[4];
        tendon_dl21(Angle{u}, Angle{f}, g_tables, dl);
        for (int i = 0; i < 4; ++i) mix(dl[i]);
        mix(tanh_q16(Sigma{u >> 4}, g_tables));
        mix(tmb_angle(Force{u >> 2}, g_tables).raw);
    }
    check_hex32_line(g_acc);
    check_end();
    return 0;
}
