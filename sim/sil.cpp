#include "sil.h"

#include <math.h>
#include <string.h>

#include "../firmware/core/controller.h"
#include "plant_impl.h"
#include "target_delay.h"

namespace {

const double kDt = 1e-3;

struct Rng {  // splitmix64 + Box-Muller: deterministic noise per seed
    uint64_t s;
    bool has;
    double spare;
    uint64_t next() {
        uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
        return z ^ (z >> 31);
    }
    double uniform() { return (static_cast<double>(next() >> 11) + 0.5) * (1.0 / 9007199254740992.0); }
    double gauss() {
        if (has) {
            has = false;
            return spare;
        }
        const double u1 = uniform(), u2 = uniform();
        const double r = sqrt(-2.0 * log(u1));
        spare = r * sin(6.283185307179586 * u2);
        has = true;
        return r * cos(6.283185307179586 * u2);
    }
};

// double -> fixed point, round to nearest (ties up), saturated; scale = 2^frac
inline int32_t to_fx(double v, double scale) {
    const double s = v * scale + 0.5;
    if (!(s < 2147483647.0)) return s != s ? 0 : 2147483647;
    if (s <= -2147483648.0) return -2147483647 - 1;
    int64_t r = static_cast<int64_t>(s);  // truncation; make it floor
    if (static_cast<double>(r) > s) --r;
    return static_cast<int32_t>(r);
}
const double kQ28 = 268435456.0, kQ24 = 16777216.0, kQ20 = 1048576.0;
inline double from_fx(int32_t raw, double inv_scale) { return static_cast<double>(raw) * inv_scale; }

// Mean over substep j of S of the steps a motor has emitted when it spreads d steps evenly over
// the tick (step m of |d| at (m - 1/2)/|d|): with M(tau) = floor(|d| tau + 1/2) steps by tau, the
// integral of M is H(tau) = M tau - M^2 / (2 |d|), so the mean is S (H(b) - H(a)).
inline double staircase_mean(int32_t d, int j, int S) {
    if (d == 0) return 0.0;
    const int64_t D = d < 0 ? -static_cast<int64_t>(d) : d;
    const int64_t ma = (2 * D * j + S) / (2 * S), mb = (2 * D * (j + 1) + S) / (2 * S);
    const double a = static_cast<double>(j) / S, b = static_cast<double>(j + 1) / S;
    const double h = (static_cast<double>(mb) * b - static_cast<double>(ma) * a) -
                     static_cast<double>(mb * mb - ma * ma) / (2.0 * static_cast<double>(D));
    return d < 0 ? -h * S : h * S;
}

struct Pending {
    double t_capture;
    double t_deliver;
    double angle[2];
};

const int kQueue = 64;

}  // namespace

extern "C" int wr_sil_run(const wr_plant* plant, const wr_camera* cam, wr_sil* run) {
    if (!plant || !cam || !run || run->n <= 0 || run->substeps <= 0 || !run->ref_pos || !run->ref_vel || !run->ref_acc)
        return 1;
    if (run->axes != 1 && run->axes != 2) return 1;
    if (run->params && run->nparams != wrist::gen::kParamCount) return 1;
    if (!cam->ideal && (cam->rate_hz <= 0.0 || cam->latency_s < 0.0)) return 1;

    wrist::gen::Params params = wrist::gen::kDefaultParams;
    if (run->params) wrist::gen::params_from_array(params, run->params);
    wrist::Tables tables = wrist::default_tables();
    if (run->tanh) tables.tanh = run->tanh;
    if (run->dl) tables.dl = run->dl;
    if (run->tmb) tables.tmb = run->tmb;
    tables.dl_half = static_cast<int16_t>(params.dl_half);
    tables.tmb_half = static_cast<int16_t>(params.tmb_half);

    wrist::Controller ctl;
    ctl.init(&params, &tables, static_cast<wrist::ControllerKind>(run->controller));
    ctl.set_axes(static_cast<uint8_t>(run->axes));
    if (run->actuation_delay < 0 || run->actuation_delay > wrist::Controller::kMaxDelay) return 1;
    const int delay = run->actuation_delay;
    ctl.set_actuation_delay(static_cast<uint8_t>(delay));
    wrsim::TargetDelay<wrist::Controller::kMaxDelay> pending;
    const bool one_axis = run->axes == 1;

    Rng rng = {cam->seed, false, 0.0};
    Pending queue[kQueue];
    int q_head = 0, q_len = 0;
    long captures = 0;
    double next_capture = cam->phase_s;

    const wrsim::PlantK pk = wrsim::derive(plant);
    wrsim::Axis0 a0 = wrsim::axis0(pk);
    double x[4] = {0.0, 0.0, 0.0, 0.0};
    int32_t steps_prev[4] = {0, 0, 0, 0};
    pending.reset(delay, steps_prev);
    const int S = run->substeps;
    const double h = kDt / S;
    const double inv_spm = 1.0 / run->steps_per_m, half_inv_spm = 0.5 * inv_spm;
    const bool want_tensions = run->tensions || run->u_plant;
    const bool ideal = cam->ideal != 0;

    wrist::TickInput in;
    wrist::TickOutput out;
    memset(&in, 0, sizeof in);
    memset(&out, 0, sizeof out);

    const wr_sil rs = *run;  // a local copy: the output stores cannot alias its pointers
    const int nax = run->axes;
    for (int k = 0; k < rs.n; ++k) {
        const double t = k * kDt;
        in.now_us = static_cast<uint32_t>(static_cast<uint64_t>(k) * 1000u);
        for (int a = 0; a < nax; ++a) {  // the firmware reads no reference of an axis it does not run
            in.ref[a].pos.raw = to_fx(rs.ref_pos[2 * k + a], kQ28);
            in.ref[a].vel.raw = to_fx(rs.ref_vel[2 * k + a], kQ24);
            in.ref[a].ff = wrist::ref_ff(params, wrist::Accel{to_fx(rs.ref_acc[2 * k + a], kQ20)});
        }
        in.camera.valid = 0;
        double meas[2] = {NAN, NAN};
        if (ideal) {
            in.camera.valid = 1;
            in.camera.capture_us = in.now_us;
            for (int a = 0; a < 2; ++a) {
                if (a < nax) in.camera.angle[a].raw = to_fx(x[a], kQ28);
                meas[a] = x[a];
            }
        } else {
            // the newest sample delivered by now
            while (q_len > 0 && queue[q_head].t_deliver <= t + 1e-12) {
                const Pending& s = queue[q_head];
                in.camera.valid = 1;
                in.camera.capture_us = static_cast<uint32_t>(static_cast<int64_t>(floor(s.t_capture * 1e6 + 0.5)));
                for (int a = 0; a < 2; ++a) {
                    in.camera.angle[a].raw = to_fx(s.angle[a], kQ28);
                    meas[a] = s.angle[a];
                }
                q_head = (q_head + 1) % kQueue;
                --q_len;
            }
        }
        double prev_m[4];
        for (int i = 0; i < 4; ++i) prev_m[i] = static_cast<double>(steps_prev[i]) * inv_spm;
        ctl.tick(in, out);
        // the targets the motors move to during this tick: this tick's, or `delay` ticks older ones
        const int32_t* mv = pending.push(out.steps);

        double tp[4] = {0.0, 0.0, 0.0, 0.0}, up[2] = {0.0, 0.0};
        if (want_tensions) {  // only recorded, never fed back: skipped when nobody reads it
            double sp[4];
            for (int i = 0; i < 4; ++i) sp[i] = steps_prev[i] * inv_spm;
            wrsim::tensions(pk, x, sp, tp);
            wrsim::force(pk, tp, up);
        }
        // the records, one test per series
        if (rs.theta) for (int a = 0; a < 2; ++a) rs.theta[2 * k + a] = x[a];
        if (rs.omega) for (int a = 0; a < 2; ++a) rs.omega[2 * k + a] = x[2 + a];
        if (rs.u) for (int a = 0; a < 2; ++a) rs.u[2 * k + a] = from_fx(out.force[a].raw, 1.0 / kQ24);
        if (rs.u_plant) for (int a = 0; a < 2; ++a) rs.u_plant[2 * k + a] = up[a];
        if (rs.sigma) for (int a = 0; a < 2; ++a) rs.sigma[2 * k + a] = from_fx(out.sigma[a].raw, 1.0 / kQ20);
        if (rs.measured) for (int a = 0; a < 2; ++a) rs.measured[2 * k + a] = meas[a];
        if (rs.estimate) for (int a = 0; a < 2; ++a) rs.estimate[2 * k + a] = from_fx(out.theta[a].raw, 1.0 / kQ28);
        if (rs.est_omega) for (int a = 0; a < 2; ++a) rs.est_omega[2 * k + a] = from_fx(out.omega[a].raw, 1.0 / kQ24);
        if (rs.tensions) for (int i = 0; i < 4; ++i) rs.tensions[4 * k + i] = tp[i];
        if (rs.tensions_cmd)
            for (int i = 0; i < 4; ++i) rs.tensions_cmd[4 * k + i] = from_fx(out.tension[i].raw, 1.0 / kQ24);
        if (rs.steps) for (int i = 0; i < 4; ++i) rs.steps[4 * k + i] = out.steps[i];
        if (rs.flags) rs.flags[k] = out.flags;

        // the plant over this tick: each motor spreads its steps evenly over the tick (its m-th
        // of |d| steps at (m - 1/2)/|d| of the tick); each RK4 substep sees the mean position of
        // that staircase over the substep (exact for the tendons' mean pull; d/2 for one substep)
        auto substep = [&](int j, const double sp[4]) {
            double x0[4] = {0.0, 0.0, 0.0, 0.0};  // the state before the substep, for the camera
            if (!ideal) memcpy(x0, x, sizeof x);
            if (one_axis) wrsim::rk4_axis0(pk, a0, x, sp, h); else wrsim::rk4<true>(pk, x, sp, h);
            const double t0 = t + j * h, t1 = t0 + h;
            while (!ideal && next_capture < t1 && next_capture >= t0 - 1e-15) {
                const double w = (next_capture - t0) / h;
                if (q_len < kQueue) {
                    Pending& s = queue[(q_head + q_len) % kQueue];
                    s.t_capture = next_capture;
                    s.t_deliver = next_capture + cam->latency_s;
                    for (int a = 0; a < 2; ++a)
                        s.angle[a] = x0[a] + w * (x[a] - x0[a]) + cam->noise_rad * rng.gauss();
                    ++q_len;
                }
                ++captures;
                next_capture = cam->phase_s + static_cast<double>(captures) / cam->rate_hz;
            }
        };
        double sp[4];
        if (S == 1) {  // (prev + d/2) / steps_per_m, prev's part known before the tick
            for (int i = 0; i < 4; ++i)
                sp[i] = prev_m[i] + static_cast<double>(mv[i] - steps_prev[i]) * half_inv_spm;
            substep(0, sp);
        } else {
            for (int j = 0; j < S; ++j) {
                for (int i = 0; i < 4; ++i) {
                    const int32_t d = mv[i] - steps_prev[i];
                    sp[i] = (static_cast<double>(steps_prev[i]) + staircase_mean(d, j, S)) * inv_spm;
                }
                substep(j, sp);
            }
        }
        for (int i = 0; i < 4; ++i) steps_prev[i] = mv[i];
        if (!(isfinite(x[0]) && isfinite(x[1]) && isfinite(x[2]) && isfinite(x[3]))) return 2;
    }
    return 0;
}
