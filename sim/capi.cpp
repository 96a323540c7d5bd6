// The native library's C ABI (loaded by wristctl.sil with ctypes): the SIL runner (sil.h), the
// plant (plant.h), and thin entries into the firmware core for the tests (fixed point, tables,
// control laws, estimator, the per-tick controller). Only this file allocates (the core never).
#include <stdint.h>
#include <string.h>

#include "../firmware/core/controller.h"
#include "../firmware/core/stepper.h"
#include "plant.h"
#include "sil.h"

using namespace wrist;

#define WR_API extern "C" __attribute__((visibility("default")))

namespace {
template <int S>
int32_t mulk_s(int32_t x, int16_t k) { return mulk_raw<S>(x, k); }

typedef int32_t (*MulkFn)(int32_t, int16_t);
template <int... S>
struct MulkTable {
    static constexpr MulkFn fns[sizeof...(S)] = {&mulk_s<S>...};
};
template <int... S>
constexpr MulkFn MulkTable<S...>::fns[sizeof...(S)];
using Mulks = MulkTable<0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23,
                        24, 25, 26, 27, 28, 29, 30, 31>;

template <int S>
int32_t mulf_s(int32_t x, int16_t k) { return mulf_raw<S>(x, k); }
template <int... S>
struct MulfTable {
    static constexpr MulkFn fns[sizeof...(S)] = {&mulf_s<S>...};
};
template <int... S>
constexpr MulkFn MulfTable<S...>::fns[sizeof...(S)];
using Mulfs = MulfTable<8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31>;

template <int S>
int32_t rshr_s(int32_t x) { return rshr32<S>(x); }
template <int S>
int32_t shl_s(int32_t x) { return sat_shl32<S>(x); }
typedef int32_t (*ShFn)(int32_t);
template <int... S>
struct ShTable {
    static constexpr ShFn r[sizeof...(S)] = {&rshr_s<S>...};
    static constexpr ShFn l[sizeof...(S)] = {&shl_s<S>...};
};
template <int... S>
constexpr ShFn ShTable<S...>::r[sizeof...(S)];
template <int... S>
constexpr ShFn ShTable<S...>::l[sizeof...(S)];
using Shs = ShTable<0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24,
                    25, 26, 27, 28, 29, 30, 31>;

struct Bundle {  // parameters and tables owned by one handle
    gen::Params params;
    Tables tables;
};

void load(Bundle& b, const int32_t* params, const uint16_t* tanh, const int16_t* dl, const int32_t* tmb) {
    b.params = gen::kDefaultParams;
    if (params) gen::params_from_array(b.params, params);
    b.tables = default_tables();
    if (tanh) b.tables.tanh = tanh;
    if (dl) b.tables.dl = dl;
    if (tmb) b.tables.tmb = tmb;
    b.tables.dl_half = static_cast<int16_t>(b.params.dl_half);
    b.tables.tmb_half = static_cast<int16_t>(b.params.tmb_half);
}

struct CtlHandle {
    Bundle b;
    Controller ctl;
};
struct LawHandle {
    Bundle b;
    AxisControl c;
    ControllerKind kind;
};
struct EstHandle {
    Bundle b;
    AxisEstimator e;
};
}  // namespace

// ---- identity ---------------------------------------------------------------------------
WR_API const char* wr_config_hash() { return gen::kConfigHash; }
WR_API const char* wr_config_name() { return gen::kConfigName; }
WR_API int wr_param_count() { return gen::kParamCount; }
WR_API int wr_step_plan_ahead() { return kStepPlanAhead; }
WR_API int wr_sizeof_sil() { return static_cast<int>(sizeof(wr_sil)); }
WR_API int wr_sizeof_plant() { return static_cast<int>(sizeof(wr_plant)); }
WR_API int wr_sizeof_camera() { return static_cast<int>(sizeof(wr_camera)); }

// The compiled-in default parameter block, raw, in PARAMS order (checked against the generator).
WR_API void wr_default_params(int32_t* out) { gen::params_to_array(gen::kDefaultParams, out); }

// ---- fixed point --------------------------------------------------------------------------
WR_API int32_t wr_fx_add(int32_t a, int32_t b) { return sat_add32(a, b); }
WR_API int32_t wr_fx_sub(int32_t a, int32_t b) { return sat_sub32(a, b); }
WR_API int32_t wr_fx_neg(int32_t a) { return sat_neg32(a); }
WR_API int32_t wr_fx_mulk(int32_t x, int16_t k, int s) { return (s >= 0 && s < 32) ? Mulks::fns[s](x, k) : 0; }
WR_API int32_t wr_fx_mulf(int32_t x, int16_t k, int s) { return (s >= 8 && s < 32) ? Mulfs::fns[s - 8](x, k) : 0; }
WR_API int32_t wr_fx_rshr(int32_t x, int s) { return (s >= 0 && s < 32) ? Shs::r[s](x) : 0; }
WR_API int32_t wr_fx_shl(int32_t x, int s) { return (s >= 0 && s < 32) ? Shs::l[s](x) : 0; }
WR_API int32_t wr_fx_mul_wide_28_24_24(int32_t a, int32_t b) { return mul_wide<24>(Fx<28>{a}, Fx<24>{b}).raw; }

// ---- tables -------------------------------------------------------------------------------
WR_API int32_t wr_tanh_q16(int32_t x_q20, const uint16_t* table) {
    Tables t = default_tables();
    if (table) t.tanh = table;
    return tanh_q16(Q11_20{x_q20}, t);
}
WR_API int32_t wr_tmb_angle(int32_t f_q24, const int32_t* table, int half) {
    Tables t = default_tables();
    if (table) {
        t.tmb = table;
        t.tmb_half = static_cast<int16_t>(half);
    }
    return tmb_angle(Force{f_q24}, t).raw;
}
WR_API void wr_tendon_dl(int32_t tu, int32_t tf, const int16_t* table, int half, int32_t out[4]) {
    Tables t = default_tables();
    if (table) {
        t.dl = table;
        t.dl_half = static_cast<int16_t>(half);
    }
    Length dl[4];
    tendon_dl(Angle{tu}, Angle{tf}, t, dl);
    for (int i = 0; i < 4; ++i) out[i] = dl[i].raw;
}

// ---- control laws (one axis, no estimator) -----------------------------------------------------
WR_API void* wr_law_new(int kind, const int32_t* params) {
    LawHandle* h = new LawHandle;
    load(h->b, params, nullptr, nullptr, nullptr);
    control_reset(h->c);
    h->kind = static_cast<ControllerKind>(kind);
    return h;
}
WR_API void wr_law_free(void* h) { delete static_cast<LawHandle*>(h); }
// in: ref pos Q28, vel Q24, acc Q20, theta Q28, omega Q24; out: force Q24, sigma Q20, saturated
WR_API void wr_law_step(void* hp, const int32_t in[5], int32_t out[3]) {
    LawHandle* h = static_cast<LawHandle*>(hp);
    AxisRef r;
    r.pos.raw = in[0];
    r.vel.raw = in[1];
    r.ff = ref_ff(h->b.params, Accel{in[2]});
    Sigma s{0};
    bool sat = false;
    const Force u = control_step(h->kind, h->b.params, h->b.tables, h->c, r, Angle{in[3]}, Rate{in[4]}, s, sat);
    out[0] = u.raw;
    out[1] = s.raw;
    out[2] = sat ? 1 : 0;
}

// ---- estimator (one axis) --------------------------------------------------------------------
WR_API void* wr_est_new(const int32_t* params) {
    EstHandle* h = new EstHandle;
    load(h->b, params, nullptr, nullptr, nullptr);
    est_reset(h->e, Angle{0});
    return h;
}
WR_API void wr_est_free(void* h) { delete static_cast<EstHandle*>(h); }
WR_API void wr_est_predict(void* hp, int32_t u_q24) {
    EstHandle* h = static_cast<EstHandle*>(hp);
    est_predict(h->e, h->b.params, Force{u_q24});
}
WR_API int wr_est_correct(void* hp, int32_t y_q28, uint32_t age_us) {
    EstHandle* h = static_cast<EstHandle*>(hp);
    return est_correct(h->e, h->b.params, Angle{y_q28}, age_us) ? 1 : 0;
}
WR_API void wr_est_state(void* hp, int32_t out[2]) {
    EstHandle* h = static_cast<EstHandle*>(hp);
    out[0] = h->e.theta.raw;
    out[1] = h->e.omega.raw;
}

// ---- the per-tick controller ---------------------------------------------------------------------
WR_API void* wr_ctl_new(int kind, const int32_t* params, const uint16_t* tanh, const int16_t* dl, const int32_t* tmb) {
    CtlHandle* h = new CtlHandle;
    load(h->b, params, tanh, dl, tmb);
    h->ctl.init(&h->b.params, &h->b.tables, static_cast<ControllerKind>(kind));
    return h;
}
WR_API void wr_ctl_free(void* h) { delete static_cast<CtlHandle*>(h); }
// in: now_us, ref (pos, vel, acc) x 2 raw, cam_valid, capture_us, cam angle x 2 raw  (11 values)
// out: force 2, sigma 2, theta 2, omega 2, tension 4, steps 4, flags  (17 values)
WR_API void wr_ctl_tick(void* hp, const int64_t in[11], int32_t out[17]) {
    CtlHandle* h = static_cast<CtlHandle*>(hp);
    TickInput ti;
    ti.now_us = static_cast<uint32_t>(in[0]);
    for (int a = 0; a < 2; ++a) {
        ti.ref[a].pos.raw = static_cast<int32_t>(in[1 + 3 * a]);
        ti.ref[a].vel.raw = static_cast<int32_t>(in[2 + 3 * a]);
        ti.ref[a].ff = ref_ff(h->b.params, Accel{static_cast<int32_t>(in[3 + 3 * a])});
    }
    ti.camera.valid = in[7] ? 1 : 0;
    ti.camera.capture_us = static_cast<uint32_t>(in[8]);
    ti.camera.angle[0].raw = static_cast<int32_t>(in[9]);
    ti.camera.angle[1].raw = static_cast<int32_t>(in[10]);
    TickOutput o;
    h->ctl.tick(ti, o);
    for (int a = 0; a < 2; ++a) {
        out[a] = o.force[a].raw;
        out[2 + a] = o.sigma[a].raw;
        out[4 + a] = o.theta[a].raw;
        out[6 + a] = o.omega[a].raw;
    }
    for (int i = 0; i < 4; ++i) {
        out[8 + i] = o.tension[i].raw;
        out[12 + i] = o.steps[i];
    }
    out[16] = o.flags;
}

// A stub so that the file can also be imported as a CPython extension module (it is loaded
// with ctypes; importing it as a module is not supported).
extern "C" __attribute__((visibility("default"))) void* PyInit__wristsim(void) { return nullptr; }
