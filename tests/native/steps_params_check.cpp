// act_steps (on the AVR: its spool-target and limiter assembly) with parameters beyond the
// defaults the other checks keep: spool coefficients (steps per N, per m) of any sign and size,
// pretensions, limits; and limits_kept calls (the controller's) between others' calls, with runs
// of the same inputs (motors at rest on their targets). A checksum
// of every output: built for the host and for the ATmega2560 by tests/test_avr_glue.py, which
// wants the same checksum from both.
#include <stdint.h>
#include "actuation.h"
#include "check_io.h"
using namespace wrist;
static CheckXorshift g_rng{1234567891u};
static uint32_t rnd() { return g_rng.next(); }
static uint32_t g_acc = 0;
static void mix(int32_t v) { g_acc = ((g_acc << 5) | (g_acc >> 27)) ^ static_cast<uint32_t>(v); }
static int32_t sym(int32_t range) {
    const uint32_t r = static_cast<uint32_t>(range);
    return static_cast<int32_t>(rnd() % (2u * r + 1u) - r);
}
int main() {
    check_begin();
    const Tables t = default_tables();
    MotorState m[kMotors];
    act_reset(m);
    for (long it = 0; it < 3000; ++it) {
        gen::Params p = gen::kDefaultParams;
        if (rnd() & 1u) p.act_steps_per_n.raw = static_cast<int16_t>(rnd());
        if (rnd() & 1u) p.act_steps_per_m.raw = static_cast<int16_t>(rnd());
        if ((rnd() & 3u) == 0) {
            const int16_t ext[] = {-32768, 32767, 0, -1, 1};
            p.act_steps_per_n.raw = ext[rnd() % 5u];
            p.act_steps_per_m.raw = ext[rnd() % 5u];
        }
        if (rnd() & 1u) p.act_pre.raw = sym(INT32_C(60) << 24);
        Force ten[kMotors];
        for (Force& f : ten) f = Force{(rnd() & 7u) == 0 ? static_cast<int32_t>(rnd()) : sym(INT32_C(60) << 24)};
        const Angle tu{sym(INT32_C(1) << 28)}, tf{(rnd() & 3u) == 0 ? 0 : sym(INT32_C(1) << 28)};
        if ((rnd() & 15u) == 0) act_reset(m);
        int32_t st[kMotors];
        int16_t sh[kMotors];  // the shortfalls
        mix(act_steps(p, t, ten, tu, tf, m, st, sh));
        for (int i = 0; i < kMotors; ++i) { mix(st[i]); mix(sh[i]); mix(m[i].pos.raw); mix(m[i].vel.raw); }
    }
    // limits_kept (the controller's calls): its params' limits changed now and then, each time with
    // act_params_changed(), between calls of another caller with other limits and no limits_kept
    gen::Params pk = gen::kDefaultParams, po = gen::kDefaultParams;
    MotorState mo[kMotors];
    act_reset(mo);
    act_reset(m);
    for (long it = 0; it < 1500; ++it) {
        if ((rnd() & 15u) == 0) {
            pk.act_amax.raw = static_cast<int32_t>(rnd() % (UINT32_C(1) << 18));
            pk.act_vmax.raw = static_cast<int32_t>(rnd() % (UINT32_C(1) << 22));
            act_params_changed();
        }
        // the same inputs for runs of ticks: the motors come to rest on their targets (d = 0, vel = 0)
        static Force ten[kMotors];
        static Angle tu, tf;
        if ((rnd() & 7u) < 3u) {
            for (Force& f : ten) f = Force{sym(INT32_C(60) << 24)};
            tu = Angle{sym(INT32_C(1) << 27)};
            tf = Angle{(rnd() & 3u) == 0 ? 0 : sym(INT32_C(1) << 27)};
        }
        int32_t st[kMotors];
        int16_t sh[kMotors];  // the shortfalls
        if ((rnd() & 7u) == 0) {
            po.act_amax.raw = static_cast<int32_t>(rnd() % (UINT32_C(1) << 18));
            po.act_vmax.raw = static_cast<int32_t>(rnd() % (UINT32_C(1) << 22));
            mix(act_steps(po, t, ten, tu, tf, mo, st, sh));
            for (int i = 0; i < kMotors; ++i) { mix(st[i]); mix(mo[i].pos.raw); mix(mo[i].vel.raw); }
        }
        mix(act_steps(pk, t, ten, tu, tf, m, st, sh, true));
        for (int i = 0; i < kMotors; ++i) { mix(st[i]); mix(sh[i]); mix(m[i].pos.raw); mix(m[i].vel.raw); }
    }
    check_hex32_line(g_acc);
    check_end();
    return 0;
}
