// act_tensions + act_steps + act_delivered on random and extreme inputs (tensions, angles, motor states and limits
// beyond any run's, paired motors in one state and not), as one checksum of every output: built for
// the host and for the ATmega2560 by tests/test_avr_actuation.py, which wants the same checksum from
// both and the pinned one. (The AVR's limiter, spool targets and grid are assembly.)
#include <stdint.h>
#include "actuation.h"
#include "check_io.h"
using namespace wrist;
static CheckLcg g_rng{987654321u};
static uint32_t rnd() { return g_rng.next(); }
static uint32_t g_acc = 0;
static void mix(int32_t v) { g_acc = ((g_acc << 5) | (g_acc >> 27)) ^ static_cast<uint32_t>(v); }
static int32_t pick(int32_t scale) {  // mostly in range, sometimes extreme
    const uint32_t r = rnd();
    switch ((r >> 28) & 15u) {
        case 0: return kI32Max;
        case 1: return kI32Min;
        case 2: return static_cast<int32_t>(rnd());
        case 3: return 0;
        default: return static_cast<int32_t>(rnd() % static_cast<uint32_t>(2 * scale + 1)) - scale;
    }
}
int main() {
    check_begin();
    gen::Params p = gen::kDefaultParams;
    Tables t = default_tables();
    MotorState m[kMotors];
    act_reset(m);
    for (long it = 0; it < 6000; ++it) {
        const bool one = (rnd() & 3u) == 0;
        Force u0{pick(INT32_C(20) << 24) / 4}, u1{one ? 0 : pick(INT32_C(20) << 24) / 4};
        Force ten[kMotors];
        uint8_t f = act_tensions(p, u0, u1, ten);
        if ((rnd() & 15u) == 0) for (int i = 0; i < 4; ++i) ten[i] = Force{pick(INT32_C(40) << 24)};
        Angle tu{pick(INT32_C(1) << 28)}, tf{one ? 0 : pick(INT32_C(1) << 28)};
        if ((rnd() & 31u) == 0) for (int i = 0; i < 4; ++i) { m[i].pos = Steps{pick(INT32_C(3000) << 16)}; m[i].vel = Steps{pick(INT32_C(20) << 16)}; }
        if ((rnd() & 63u) == 0) { m[1] = m[0]; m[3] = m[2]; }
        if ((rnd() & 127u) == 0) { p.act_amax.raw = pick(INT32_C(1) << 18) & 0x7fffffff; p.act_vmax.raw = pick(INT32_C(1) << 22) & 0x7fffffff; }
        if ((rnd() & 255u) == 0) { p.act_amax.raw = gen::kDefaultParams.act_amax.raw; p.act_vmax.raw = gen::kDefaultParams.act_vmax.raw; }
        int32_t st[kMotors];
        int16_t sh[kMotors];  // the shortfalls
        f = static_cast<uint8_t>(f | (act_steps(p, t, ten, tu, tf, m, st, sh) << 4));
        mix(f);
        for (int i = 0; i < 4; ++i) { mix(ten[i].raw); mix(st[i]); mix(m[i].pos.raw); mix(m[i].vel.raw); }
        Force ud[2] = {u0, u1};
        act_delivered(p, sh, ud);
        mix(ud[0].raw);
        mix(ud[1].raw);
    }
    check_hex32_line(g_acc);
    check_end();
    return 0;
}
