// Table lookups: tanh, the TMB map and the tendon path-length changes. Tables are read through
// the progmem shim; a Tables struct points at them (flash on the AVR, any memory natively).
#pragma once
#include <stdint.h>
#include "fixed.h"
#include "progmem.h"
#include "tables_gen.h"

namespace wrist {

struct Tables {
    const uint16_t* tanh;  // gen::kTanhN entries, tanh(|x|) Q0.16 at |x| = i 2^-kTanhShift
    const int16_t* dl;     // (2 dl_half + 1)^2 entries, tendon 5's dl, m * 2^21
    const int32_t* tmb;    // 2 tmb_half + 1 entries, theta_b Q3_28
    int16_t dl_half;
    int16_t tmb_half;
};

// The generated tables of the default config.
Tables default_tables();

// tanh of a Q11_20 argument as Q16 in [-65535, 65535] (65536 would be 1). Linear interpolation
// on a 2^-5 grid over [0, 8], odd symmetry, saturated beyond 8: |error| < 1.2e-4.
int32_t tanh_q16(Q11_20 x, const Tables& t);

// TMB: desired force -> desired bending angle theta_b (linear interpolation, clipped to the table).
Angle tmb_angle(Force f, const Tables& t);

// Path-length change (m) of the tendons 1, 2, 4, 5 at the bend (theta_u, theta_f), bilinear in
// the generated grid (clipped at its edge, +-dl_half 2^-4 rad).
void tendon_dl(Angle theta_u, Angle theta_f, const Tables& t, Length out[4]);

}  // namespace wrist
