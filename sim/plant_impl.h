// The plant's equations as inline code, shared by the C API (plant.cpp) and the SIL loop
// (sil.cpp), so that the tests of the C API check the very code the SIL integrates with.
// Constants that do not change during a run (reciprocals, r cos a, ...) are derived once.
#pragma once
#include <math.h>

#include "plant.h"

namespace wrsim {

struct PlantK {
    const wr_plant* p;
    double inv_m, c, k, fc, inv_ws, L, inv4n2, kt, pre_kt;
    double rc[4], rs[4], cos_a[4], sin_a[4];
    bool payload;
};

inline PlantK derive(const wr_plant* p) {
    PlantK d;
    d.p = p;
    d.inv_m = 1.0 / p->m;
    d.c = p->c;
    d.k = p->k;
    d.fc = p->fc;
    d.inv_ws = 1.0 / p->ws;
    d.L = p->L;
    d.inv4n2 = 1.0 / (4.0 * p->n * p->n);
    d.kt = p->kt;
    d.pre_kt = p->pre / p->kt;
    for (int i = 0; i < 4; ++i) {
        d.rc[i] = p->r * p->cos_a[i];
        d.rs[i] = p->r * p->sin_a[i];
        d.cos_a[i] = p->cos_a[i];
        d.sin_a[i] = p->sin_a[i];
    }
    d.payload = p->payload != 0.0;
    return d;
}

// sin(x)/x - 1 from x^2: a series accurate to ~1e-17 for x^2 <= 0.25, libm beyond. For
// x^2 <= 0.01 (|theta| <= 2n/10 rad: every bend of a wrist with 5 discs) four terms do: the
// first one dropped, x^10/11!, is below 2.6e-18 there.
inline double sinc_m1_x2(double x2) {
    if (x2 <= 0.01) {  // Estrin: two short chains instead of one long one
        const double x4 = x2 * x2;
        const double lo = -1.0 / 6.0 + x2 * (1.0 / 120.0);
        const double hi = -1.0 / 5040.0 + x2 * (1.0 / 362880.0);
        return x2 * (lo + x4 * hi);
    }
    if (x2 > 0.25) {
        const double x = sqrt(x2);
        return sin(x) / x - 1.0;
    }
    double s = -1.0 / 1307674368000.0;  // -1/15!
    s = s * x2 + 1.0 / 6227020800.0;    //  1/13!
    s = s * x2 - 1.0 / 39916800.0;      // -1/11!
    s = s * x2 + 1.0 / 362880.0;        //  1/9!
    s = s * x2 - 1.0 / 5040.0;          // -1/7!
    s = s * x2 + 1.0 / 120.0;           //  1/5!
    s = s * x2 - 1.0 / 6.0;             // -1/3!
    return s * x2;
}

// The oracle's dl = 2n sin(theta/2n) (L/theta - delta) - L, delta = r cos(a - beta), rewritten
// as S (L - theta delta) - L with S = sin(x)/x, x = theta/2n, theta delta = r (cos a tu + sin a tf):
// the same function without a division or atan2, and exact at theta = 0 (dl = -theta delta).
__attribute__((always_inline)) inline void dl(const PlantK& d, double tu, double tf, double out[4]) {
    const double sm1 = sinc_m1_x2((tu * tu + tf * tf) * d.inv4n2);
    for (int i = 0; i < 4; ++i) {
        const double td = d.rc[i] * tu + d.rs[i] * tf;
        out[i] = sm1 * (d.L - td) - td;
    }
}

__attribute__((always_inline)) inline void tensions(const PlantK& d, const double x[4], const double sp[4], double t[4]) {
    double l[4];
    dl(d, x[0], x[1], l);
    for (int i = 0; i < 4; ++i) {
        const double stretch = d.pre_kt + sp[i] + l[i];
        t[i] = d.kt * (stretch > 0.0 ? stretch : 0.0);
    }
}

inline void force(const PlantK& d, const double t[4], double u[2]) {
    u[0] = d.cos_a[0] * t[0] + d.cos_a[1] * t[1] + d.cos_a[2] * t[2] + d.cos_a[3] * t[3];
    u[1] = d.sin_a[0] * t[0] + d.sin_a[1] * t[1] + d.sin_a[2] * t[2] + d.sin_a[3] * t[3];
}

// payload: inertia and gravity per axis (out of line, plant.cpp)
void payload_terms(const wr_plant* p, double tu, double tf, double m[2], double g[2]);

__attribute__((always_inline)) inline void deriv(const PlantK& d, const double x[4], const double u[2], double dx[4]) {
    dx[0] = x[2];
    dx[1] = x[3];
    if (d.payload) {
        double m[2], g[2];
        payload_terms(d.p, x[0], x[1], m, g);
        for (int a = 0; a < 2; ++a) {
            const double w = x[2 + a];
            const double fric = d.fc != 0.0 ? d.fc * tanh(w * d.inv_ws) : 0.0;
            dx[2 + a] = (u[a] + g[a] - d.c * w - d.k * x[a] - fric) / m[a];
        }
        return;
    }
    for (int a = 0; a < 2; ++a) {
        const double w = x[2 + a];
        const double fric = d.fc != 0.0 ? d.fc * tanh(w * d.inv_ws) : 0.0;
        dx[2 + a] = (u[a] - d.c * w - d.k * x[a] - fric) * d.inv_m;
    }
}

__attribute__((always_inline)) inline void deriv_tendon(const PlantK& d, const double x[4], const double sp[4], double dx[4]) {
    double t[4], u[2];
    tensions(d, x, sp, t);
    force(d, t, u);
    deriv(d, x, u, dx);
}

template <bool Tendon>
inline void rk4(const PlantK& d, double x[4], const double* in, double h) {
    double k1[4], k2[4], k3[4], k4[4], y[4];
    if (Tendon) deriv_tendon(d, x, in, k1); else deriv(d, x, in, k1);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * h * k1[i];
    if (Tendon) deriv_tendon(d, y, in, k2); else deriv(d, y, in, k2);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * h * k2[i];
    if (Tendon) deriv_tendon(d, y, in, k3); else deriv(d, y, in, k3);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + h * k3[i];
    if (Tendon) deriv_tendon(d, y, in, k4); else deriv(d, y, in, k4);
    for (int i = 0; i < 4; ++i) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

// One axis (ulnar) only: theta_f = omega_f = 0 held, the same equations restricted to axis 0
// (the flexion force of the tendons is not integrated). For one-axis runs and the bench.
// The acceleration is split as a(theta, omega) = F(theta) - (c/m) omega (+ friction), F of the
// angle only, so that within an RK4 step F at the next stage's angle can start before the
// current stage's acceleration is known. Per step the spools are fixed: b_i = T_pre/k_t + s_i.
struct Axis0 {
    double b[4];          // T_pre/k_t + spool, per tendon
    double rc[4];         // r cos a_i
    double ck[4];         // cos a_i k_t / m
    double kdm, cdm;      // k/m, c/m
    double fcm, inv_ws;   // F_c/m, 1/w_s
    double L, inv4n2;
    // All four tendons taut: F = P + Q A - R B - (k/m) theta with P = sum ck_i b_i (per step),
    // Q = sum ck_i, R = sum ck_i rc_i; as P + G(theta), G = sm1 (Q L - R theta) - (R + k/m) theta,
    // G does not depend on the spools, so it need not wait for the controller's output.
    double P, R, QL, RK;
    double Pc;            // Q T_pre/k_t: P = Pc + sum ck_i s_i
    // sm1 = u (d1 + d2 u + d3 u^2 + d4 u^3), u = theta^2, d_k = c_k / (4n^2)^k: the four-term series
    // of sinc_m1_x2 for theta^2 <= umax (x^2 <= 0.01), without the scaling on the chain
    double d1, d2, d3, d4, umax;
    // |d stretch_i / d theta| <= K where x^2 <= 0.01 (|s| < 1.7e-3, |theta s'| < 3.4e-3,
    // |s'| < 0.034 / sqrt(4n^2)): a tendon taut by smin at t0 stays taut within smin / K of it
    double K;
};

// The run's constants (b_i = T_pre/k_t until axis0_spools sets the spools).
inline Axis0 axis0(const PlantK& d) {
    Axis0 a;
    for (int i = 0; i < 4; ++i) {
        a.b[i] = d.pre_kt;
        a.rc[i] = d.rc[i];
        a.ck[i] = d.cos_a[i] * d.kt * d.inv_m;
    }
    a.kdm = d.k * d.inv_m;
    a.cdm = d.c * d.inv_m;
    a.fcm = d.fc * d.inv_m;
    a.inv_ws = d.inv_ws;
    a.L = d.L;
    a.inv4n2 = d.inv4n2;
    const double Q = (a.ck[0] + a.ck[1]) + (a.ck[2] + a.ck[3]);
    a.R = (a.ck[0] * a.rc[0] + a.ck[1] * a.rc[1]) + (a.ck[2] * a.rc[2] + a.ck[3] * a.rc[3]);
    a.QL = Q * a.L;
    a.RK = a.R + a.kdm;
    a.Pc = Q * d.pre_kt;
    a.P = a.Pc;
    const double k = d.inv4n2;
    a.d1 = -1.0 / 6.0 * k;
    a.d2 = 1.0 / 120.0 * k * k;
    a.d3 = -1.0 / 5040.0 * k * k * k;
    a.d4 = 1.0 / 362880.0 * k * k * k * k;
    a.umax = 0.01 / k;
    double rcmax = 0.0;
    for (int i = 0; i < 4; ++i) rcmax = fabs(a.rc[i]) > rcmax ? fabs(a.rc[i]) : rcmax;
    a.K = 1.01 * rcmax + 0.034 * sqrt(k) * a.L;
    return a;
}

inline void axis0_spools(const PlantK& d, Axis0& a, const double sp[4]) {
    for (int i = 0; i < 4; ++i) a.b[i] = d.pre_kt + sp[i];
    a.P = a.Pc + ((a.ck[0] * sp[0] + a.ck[1] * sp[1]) + (a.ck[2] * sp[2] + a.ck[3] * sp[3]));
}

// G(theta) = F(theta) - P: the tendons' pull minus the spring, per unit inertia (no payload),
// less its spool-dependent constant P, so that it can be evaluated before the spools are known.
// smin (optional): the smallest stretch at tu when the fast form applies there, else 0.
__attribute__((always_inline)) inline double pull_axis0(const Axis0& a, double tu, double* smin = nullptr) {
    const double u = tu * tu;
    double sm1, G = 0.0;
    const bool small = u <= a.umax;
    if (small) {  // Estrin in u; G = (lin u) p - RK theta keeps the chain from theta short
        const double p = (a.d1 + a.d2 * u) + (u * u) * (a.d3 + a.d4 * u);
        sm1 = u * p;
        G = ((a.QL - a.R * tu) * u) * p - a.RK * tu;
    } else {
        sm1 = sinc_m1_x2(u * a.inv4n2);
    }
    // stretch_i = b_i + dl_i, dl_i = S (L - rc_i tu) - L = sm1 L - (1 + sm1) rc_i tu
    const double A = sm1 * a.L, B = tu + sm1 * tu;
    double st[4];
    for (int i = 0; i < 4; ++i) st[i] = (a.b[i] + A) - a.rc[i] * B;
    // No tendon slack (the pretension keeps them taut in normal use): sum ck_i st_i regrouped
    // into per-step sums, the same function to rounding.
    const double m01 = st[0] < st[1] ? st[0] : st[1], m23 = st[2] < st[3] ? st[2] : st[3];
    const double mn = m01 < m23 ? m01 : m23;
    if (smin) *smin = small && mn > 0.0 ? mn : 0.0;
    if (mn > 0.0) return small ? G : sm1 * (a.QL - a.R * tu) - a.RK * tu;
    double f[4];
    for (int i = 0; i < 4; ++i) f[i] = a.ck[i] * (st[i] > 0.0 ? st[i] : 0.0);
    return (((f[0] + f[1]) + (f[2] + f[3])) - a.kdm * tu) - a.P;
}

__attribute__((always_inline)) inline double accel_axis0(const PlantK& d, double tu, double wu, const double sp[4]) {
    const double sm1 = sinc_m1_x2(tu * tu * d.inv4n2);
    double u = 0.0;
    for (int i = 0; i < 4; ++i) {
        const double td = d.rc[i] * tu;
        const double stretch = d.pre_kt + sp[i] + (sm1 * (d.L - td) - td);
        u += d.cos_a[i] * d.kt * (stretch > 0.0 ? stretch : 0.0);
    }
    double mm[2], gg[2];
    payload_terms(d.p, tu, 0.0, mm, gg);
    const double fric = d.fc != 0.0 ? d.fc * tanh(wu * d.inv_ws) : 0.0;
    return (u + gg[0] - d.c * wu - d.k * tu - fric) / mm[0];
}

// G near t0 where every tendon had a stretch of at least smin0 > 0 (pull_axis0's smin): taut
// for sure while K |tu - t0| < smin0, so the stretches need not be computed again.
__attribute__((always_inline)) inline double pull_near(const Axis0& a, double tu, double t0, double smin0) {
    const double u = tu * tu;
    if (u <= a.umax && a.K * fabs(tu - t0) < smin0) {
        const double p = (a.d1 + a.d2 * u) + (u * u) * (a.d3 + a.d4 * u);
        return ((a.QL - a.R * tu) * u) * p - a.RK * tu;
    }
    return pull_axis0(a, tu);
}

// RK4 without friction, a = P + G(theta) - (c/m) omega. The stages are the textbook ones;
// the sums are grouped so that what does not depend on the previous stage is done first
// (t3 = t2 + h^2/4 a1 and so on): the chain from the spools (P) to the new state is short.
inline void rk4_axis0_nofric(const Axis0& a, double x[4], double h) {
    const double hh = 0.5 * h, c = a.cdm;
    const double t0 = x[0], w0 = x[2];
    const double t2 = t0 + hh * w0, t4b = t0 + h * w0;
    double smin0;
    const double G1 = pull_axis0(a, t0, &smin0), G2 = pull_near(a, t2, t0, smin0);
    const double cw = c * w0;
    const double a1 = a.P + (G1 - cw);
    const double a2 = (a.P + (G2 - cw)) - (c * hh) * a1;         // w2 = w0 + hh a1
    const double t3 = t2 + (hh * hh) * a1;                       // t0 + hh w2
    const double t4 = t4b + (h * hh) * a2;                       // t0 + h w3, w3 = w0 + hh a2
    const double a3 = ((a.P - cw) - (c * hh) * a2) + pull_near(a, t3, t0, smin0);
    const double a4 = ((a.P - cw) - (c * h) * a3) + pull_near(a, t4, t0, smin0);  // w4 = w0 + h a3
    const double w2 = w0 + hh * a1, w3 = w0 + hh * a2, w4 = w0 + h * a3;
    x[0] = t0 + h / 6.0 * ((w0 + w4) + 2.0 * (w2 + w3));
    x[2] = w0 + h / 6.0 * ((a1 + a4) + 2.0 * (a2 + a3));
    x[1] = 0.0;
    x[3] = 0.0;
}

// The same with Coulomb friction, a = P + G(theta) - (c/m) omega - (F_c/m) tanh(omega / w_s).
inline void rk4_axis0_fric(const Axis0& a, double x[4], double h) {
    const double hh = 0.5 * h;
    const double t0 = x[0], w0 = x[2];
    auto acc = [&a](double t, double w) { return (a.P + pull_axis0(a, t)) - a.cdm * w - a.fcm * tanh(w * a.inv_ws); };
    const double a1 = acc(t0, w0);
    const double t2 = t0 + hh * w0, w2 = w0 + hh * a1;
    const double a2 = acc(t2, w2);
    const double t3 = t0 + hh * w2, w3 = w0 + hh * a2;
    const double a3 = acc(t3, w3);
    const double t4 = t0 + h * w3, w4 = w0 + h * a3;
    const double a4 = acc(t4, w4);
    x[0] = t0 + h / 6.0 * ((w0 + w4) + 2.0 * (w2 + w3));
    x[2] = w0 + h / 6.0 * ((a1 + a4) + 2.0 * (a2 + a3));
    x[1] = 0.0;
    x[3] = 0.0;
}

// a: axis0(d), its spools set to sp (axis0_spools); used without payload.
__attribute__((always_inline)) inline void rk4_axis0(const PlantK& d, Axis0& a, double x[4], const double sp[4], double h) {
    if (!d.payload) {
        axis0_spools(d, a, sp);
        if (d.fc != 0.0) rk4_axis0_fric(a, x, h); else rk4_axis0_nofric(a, x, h);
        return;
    }
    const double t0 = x[0], w0 = x[2];
    const double a1 = accel_axis0(d, t0, w0, sp);
    const double t2 = t0 + 0.5 * h * w0, w2 = w0 + 0.5 * h * a1;
    const double a2 = accel_axis0(d, t2, w2, sp);
    const double t3 = t0 + 0.5 * h * w2, w3 = w0 + 0.5 * h * a2;
    const double a3 = accel_axis0(d, t3, w3, sp);
    const double t4 = t0 + h * w3, w4 = w0 + h * a3;
    const double a4 = accel_axis0(d, t4, w4, sp);
    x[0] = t0 + h / 6.0 * (w0 + 2.0 * w2 + 2.0 * w3 + w4);
    x[2] = w0 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    x[1] = 0.0;
    x[3] = 0.0;
}

}  // namespace wrsim
