#include "plant.h"

#include <math.h>

namespace {

const double kPi = 3.14159265358979323846;
const double kJacH = 1e-6;

// sin(x)/x - 1, accurate to ~1e-17 absolute for |x| <= 0.5, libm beyond.
double sinc_m1(double x) {
    const double x2 = x * x;
    if (x2 > 0.25) return sin(x) / x - 1.0;
    // -x^2/3! + x^4/5! - x^6/7! + ... (Horner)
    double s = -1.0 / 1307674368000.0;      // -1/15!
    s = s * x2 + 1.0 / 6227020800.0;        //  1/13!
    s = s * x2 - 1.0 / 39916800.0;          // -1/11!
    s = s * x2 + 1.0 / 362880.0;            //  1/9!
    s = s * x2 - 1.0 / 5040.0;              // -1/7!
    s = s * x2 + 1.0 / 120.0;               //  1/5!
    s = s * x2 - 1.0 / 6.0;                 // -1/3!
    return s * x2;
}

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

extern "C" {

void wr_plant_init_tendons(wr_plant* p) {
    const double deg[4] = {225.0, 135.0, 315.0, 45.0};
    for (int i = 0; i < 4; ++i) {
        p->cos_a[i] = cos(deg[i] * kPi / 180.0);
        p->sin_a[i] = sin(deg[i] * kPi / 180.0);
    }
}

// dl = S (L - r (cos a tu + sin a tf)) - L with S = sin(theta/2n) / (theta/2n): the oracle's
// 2n sin(theta/2n) (L/theta - delta) - L rewritten without the division (theta delta is linear).
void wr_plant_dl(const wr_plant* p, double tu, double tf, double dl[4]) {
    const double theta = sqrt(tu * tu + tf * tf);
    const double sm1 = sinc_m1(theta / (2.0 * p->n));
    for (int i = 0; i < 4; ++i) {
        const double dtheta = p->r * (p->cos_a[i] * tu + p->sin_a[i] * tf);
        dl[i] = sm1 * (p->L - dtheta) - dtheta;
    }
}

void wr_plant_tensions(const wr_plant* p, const double x[4], const double spools[4], double t[4]) {
    double dl[4];
    wr_plant_dl(p, x[0], x[1], dl);
    for (int i = 0; i < 4; ++i) {
        const double stretch = p->pre / p->kt + spools[i] + dl[i];
        t[i] = p->kt * (stretch > 0.0 ? stretch : 0.0);
    }
}

void wr_plant_force_from_tensions(const wr_plant* p, const double t[4], double u[2]) {
    u[0] = p->cos_a[0] * t[0] + p->cos_a[1] * t[1] + p->cos_a[2] * t[2] + p->cos_a[3] * t[3];
    u[1] = p->sin_a[0] * t[0] + p->sin_a[1] * t[1] + p->sin_a[2] * t[2] + p->sin_a[3] * t[3];
}

void wr_plant_derivative(const wr_plant* p, const double x[4], const double u[2], double dx[4]) {
    double m[2] = {p->m, p->m};
    double g[2] = {0.0, 0.0};
    if (p->payload != 0.0) {
        const double h = kJacH;
        double a[3], b[3], jac[2][3];
        tip_position(x[0] + h, x[1], p->L, a);
        tip_position(x[0] - h, x[1], p->L, b);
        for (int j = 0; j < 3; ++j) jac[0][j] = (a[j] - b[j]) / (2 * h);
        tip_position(x[0], x[1] + h, p->L, a);
        tip_position(x[0], x[1] - h, p->L, b);
        for (int j = 0; j < 3; ++j) jac[1][j] = (a[j] - b[j]) / (2 * h);
        for (int ax = 0; ax < 2; ++ax) {
            const double sq = jac[ax][0] * jac[ax][0] + jac[ax][1] * jac[ax][1] + jac[ax][2] * jac[ax][2];
            const double dot = jac[ax][0] * p->grav[0] + jac[ax][1] * p->grav[1] + jac[ax][2] * p->grav[2];
            m[ax] += p->payload * sq / p->r;
            g[ax] = p->payload * dot / p->r;
        }
    }
    dx[0] = x[2];
    dx[1] = x[3];
    for (int ax = 0; ax < 2; ++ax) {
        const double w = x[2 + ax];
        const double fric = p->fc != 0.0 ? p->fc * tanh(w / p->ws) : 0.0;
        dx[2 + ax] = (u[ax] + g[ax] - p->c * w - p->k * x[ax] - fric) / m[ax];
    }
}

void wr_plant_derivative_tendon(const wr_plant* p, const double x[4], const double spools[4], double dx[4]) {
    double t[4], u[2];
    wr_plant_tensions(p, x, spools, t);
    wr_plant_force_from_tensions(p, t, u);
    wr_plant_derivative(p, x, u, dx);
}

void wr_plant_rk4(const wr_plant* p, double x[4], const double* input, double dt, int tendon) {
    double k1[4], k2[4], k3[4], k4[4], y[4];
    void (*f)(const wr_plant*, const double*, const double*, double*) =
        tendon ? wr_plant_derivative_tendon : wr_plant_derivative;
    f(p, x, input, k1);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * dt * k1[i];
    f(p, y, input, k2);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + 0.5 * dt * k2[i];
    f(p, y, input, k3);
    for (int i = 0; i < 4; ++i) y[i] = x[i] + dt * k3[i];
    f(p, y, input, k4);
    for (int i = 0; i < 4; ++i) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

}  // extern "C"
