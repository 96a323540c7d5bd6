#include "plant.h"

#include <math.h>

#include "plant_impl.h"

namespace {

const double kPi = 3.14159265358979323846;
const double kJacH = 1e-6;

// planar tip (along, lateral) for a bend theta >= 0, as wristctl.model.kinematics.planar_tip
void planar_tip(double theta, double L, double* xp, double* yp) {
    if (fabs(theta) < 1e-9) {
        *xp = L * (1.0 - theta * theta / 6.0);
        *yp = L * theta / 2.0;
        return;
    }
    const double r = L / theta;
    *xp = r * sin(theta);
    *yp = r * (1.0 - cos(theta));
}

void tip_position(double tu, double tf, double L, double out[3]) {
    const double theta = hypot(tu, tf);
    const double beta = atan2(tf, tu);
    double along, lateral;
    planar_tip(theta, L, &along, &lateral);
    out[0] = lateral * cos(beta);
    out[1] = lateral * sin(beta);
    out[2] = along;
}

}  // namespace

namespace wrsim {

void payload_terms(const wr_plant* p, double tu, double tf, double m[2], double g[2]) {
    const double h = kJacH;
    double a[3], b[3], jac[2][3];
    tip_position(tu + h, tf, p->L, a);
    tip_position(tu - h, tf, p->L, b);
    for (int j = 0; j < 3; ++j) jac[0][j] = (a[j] - b[j]) / (2 * h);
    tip_position(tu, tf + h, p->L, a);
    tip_position(tu, tf - h, p->L, b);
    for (int j = 0; j < 3; ++j) jac[1][j] = (a[j] - b[j]) / (2 * h);
    for (int ax = 0; ax < 2; ++ax) {
        const double sq = jac[ax][0] * jac[ax][0] + jac[ax][1] * jac[ax][1] + jac[ax][2] * jac[ax][2];
        const double dot = jac[ax][0] * p->grav[0] + jac[ax][1] * p->grav[1] + jac[ax][2] * p->grav[2];
        m[ax] = p->m + p->payload * sq / (p->L * p->L);
        g[ax] = p->payload * dot / p->L;
    }
}

}  // namespace wrsim

extern "C" {

void wr_plant_init_tendons(wr_plant* p) {
    const double deg[4] = {225.0, 135.0, 315.0, 45.0};
    for (int i = 0; i < 4; ++i) {
        p->cos_a[i] = cos(deg[i] * kPi / 180.0);
        p->sin_a[i] = sin(deg[i] * kPi / 180.0);
    }
}

void wr_plant_dl(const wr_plant* p, double tu, double tf, double dl[4]) { wrsim::dl(wrsim::derive(p), tu, tf, dl); }

void wr_plant_tensions(const wr_plant* p, const double x[4], const double spools[4], double t[4]) {
    wrsim::tensions(wrsim::derive(p), x, spools, t);
}

void wr_plant_force_from_tensions(const wr_plant* p, const double t[4], double u[2]) {
    wrsim::force(wrsim::derive(p), t, u);
}

void wr_plant_derivative(const wr_plant* p, const double x[4], const double u[2], double dx[4]) {
    wrsim::deriv(wrsim::derive(p), x, u, dx);
}

void wr_plant_derivative_tendon(const wr_plant* p, const double x[4], const double spools[4], double dx[4]) {
    wrsim::deriv_tendon(wrsim::derive(p), x, spools, dx);
}

void wr_plant_rk4(const wr_plant* p, double x[4], const double* input, double dt, int tendon) {
    const wrsim::PlantK d = wrsim::derive(p);
    if (tendon) wrsim::rk4<true>(d, x, input, dt); else wrsim::rk4<false>(d, x, input, dt);
}

void wr_plant_rk4_axis0(const wr_plant* p, double x[4], const double spools[4], double dt) {
    const wrsim::PlantK d = wrsim::derive(p);
    wrsim::Axis0 a = wrsim::axis0(d);
    wrsim::rk4_axis0(d, a, x, spools, dt);
}

}  // extern "C"
