// Device::output_ok's motors part (device_util.h motors_ok: assembly on the AVR, motors_ok_c
// elsewhere) on random and extreme inputs, each of its twelve tests failing alone and none: one
// checksum of the results, and on the AVR the count of results that differ from motors_ok_c.
// Built for the host and the ATmega2560 by tests/test_avr_motors_ok.py (the same checksum from
// both, no difference).
#include <stdint.h>

#include "check_io.h"
#include "device_util.h"

using namespace wrist;

namespace {

CheckLcg g_rng{24681357u};
uint32_t rnd() { return g_rng.next(); }
uint32_t g_acc = 0;
void mix(int32_t v) { g_acc = ((g_acc << 5) | (g_acc >> 27)) ^ static_cast<uint32_t>(v); }
int32_t sym(int32_t range) {
    return static_cast<int32_t>(rnd() % (2u * static_cast<uint32_t>(range) + 1u)) - range;
}
int32_t extreme() {
    switch (rnd() & 3u) {
        case 0: return kI32Max;
        case 1: return kI32Min;
        case 2: return static_cast<int32_t>(rnd());
        default: return 0;
    }
}

}  // namespace

int main() {
    check_begin();
    uint32_t differ = 0;
    for (uint16_t it = 0; it < 12000; ++it) {
        const int32_t tmax = (rnd() & 15u) == 0 ? extreme() : sym(INT32_C(40) << 24);
        int32_t vmax = static_cast<int32_t>(rnd() % 40000u);
        if ((rnd() & 15u) == 0) vmax = sym(1000);
        if ((rnd() & 31u) == 0) vmax = (rnd() & 1u) ? kI32Max : 0;
        Force ten[4];
        int32_t steps[4], prev[4];
        for (int m = 0; m < 4; ++m) {
            // mostly within the limits, so that the later tests run
            ten[m] = Force{tmax - static_cast<int32_t>(rnd() % 100000u)};
            if (ten[m].raw > tmax) ten[m] = Force{tmax};
            prev[m] = sym(INT32_C(1) << 30);
            const int32_t dv = vmax > 0 ? sym(vmax) : 0;
            steps[m] = static_cast<int32_t>(static_cast<uint32_t>(prev[m]) + static_cast<uint32_t>(dv));
        }
        // one test failing (or none, or many): tension, dv above, dv below, at the limit, raw
        const uint32_t r = rnd();
        const int m = static_cast<int>((r >> 4) & 3u);
        switch (r & 15u) {
            case 0: ten[m] = Force{tmax + 1 > tmax ? tmax + 1 : tmax}; break;
            case 1: steps[m] = static_cast<int32_t>(static_cast<uint32_t>(prev[m]) + static_cast<uint32_t>(vmax) + 1u); break;
            case 2: steps[m] = static_cast<int32_t>(static_cast<uint32_t>(prev[m]) - static_cast<uint32_t>(vmax) - 1u); break;
            case 3: steps[m] = static_cast<int32_t>(static_cast<uint32_t>(prev[m]) + static_cast<uint32_t>(vmax)); break;
            case 4: steps[m] = static_cast<int32_t>(static_cast<uint32_t>(prev[m]) - static_cast<uint32_t>(vmax)); break;
            case 5: steps[m] = extreme(); break;
            case 6: prev[m] = extreme(); break;
            case 7: ten[m] = Force{extreme()}; break;
            case 8:
                for (int k = 0; k < 4; ++k) {
                    ten[k] = Force{static_cast<int32_t>(rnd())};
                    steps[k] = static_cast<int32_t>(rnd());
                }
                break;
            default: break;
        }
        const bool ok = device_util::motors_ok(ten, steps, prev, tmax, vmax);
        if (ok != device_util::motors_ok_c(ten, steps, prev, tmax, vmax)) ++differ;
        mix(ok ? static_cast<int32_t>(it) : -1);
    }
    check_hex32_line(g_acc);
    check_hex32_line(differ);
    check_end();
    return 0;
}
