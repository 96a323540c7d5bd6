// A minimal ATmega2560 image holding the firmware core: the per-tick controller with the
// generated default parameters and tables (in flash), ticked in a loop on volatile inputs so
// that nothing is optimised away. Built by `make -C firmware core-avr`, which prints avr-size.
// No board layer here (that is firmware/avr/): this only proves the core fits and compiles
// for the AVR with zero warnings.
#include <stdint.h>

#include "controller.h"

namespace {
wrist::gen::Params g_params = wrist::gen::kDefaultParams;
wrist::Tables g_tables;
wrist::Controller g_ctl;
volatile int32_t g_in[8];
volatile int32_t g_out[4];
}  // namespace

int main() {
    g_tables = wrist::default_tables();
    g_ctl.init(&g_params, &g_tables, wrist::ControllerKind::Smc);
    wrist::TickInput in;
    wrist::TickOutput out;
    uint32_t now = 0;
    for (;;) {
        in.now_us = now;
        for (int a = 0; a < wrist::kAxes; ++a) {
            in.ref[a].pos.raw = g_in[3 * a];
            in.ref[a].vel.raw = g_in[3 * a + 1];
            in.ref[a].ff = wrist::ref_ff(g_params, wrist::Accel{g_in[3 * a + 2]});
        }
        in.camera.valid = static_cast<uint8_t>(g_in[6] & 1);
        in.camera.capture_us = now - static_cast<uint32_t>(g_in[7] & 0xFFFF);
        in.camera.angle[0].raw = g_in[0];
        in.camera.angle[1].raw = g_in[3];
        g_ctl.set_kind(static_cast<wrist::ControllerKind>(g_in[6] >> 1 & 3));
        g_ctl.tick(in, out);
        for (int i = 0; i < 4; ++i) g_out[i] = out.steps[i];
        now += 1000u;
    }
}
