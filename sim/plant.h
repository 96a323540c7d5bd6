/* The simulated wrist (double precision), the same equations as wristctl.sim.plant (the oracle):
 *
 *   m_a theta_a'' = u_a + g_a - c theta_a' - s k theta_a - F_c tanh(theta_a' / w_s)
 *
 * force mode: u given; tendon mode: four spool positions (m wound in, 0 = pretensioned rest)
 * give T_i = k_t max(0, T_pre / k_t + s_i + dl_i(theta)), u_0 = sum cos(a_i) T_i,
 * u_1 = sum sin(a_i) T_i. Payload p at the tip: m_add = p |d tip/d theta_a|^2 / L^2,
 * g_a = p (g . d tip/d theta_a) / L (tip Jacobian by central differences, h = 1e-6; the
 * oracle's is analytic, they agree to ~1e-9).
 * Plain C API so that the SIL library, the PIL harness and any C program can link it.
 */
#ifndef WRIST_SIM_PLANT_H
#define WRIST_SIM_PLANT_H
#ifdef __cplusplus
extern "C" {
#endif
#if defined(__GNUC__)
#pragma GCC visibility push(default)
#endif

typedef struct wr_plant {
    double m, c, k;        /* inertia (kg), damping (N s/rad), stiffness incl. scale (N/rad) */
    double fc, ws;         /* Coulomb friction (N), its smoothing rate (rad/s) */
    double r, L;           /* tendon radius, section length (m) */
    int n;                 /* disc count */
    double kt, pre;        /* tendon stiffness (N/m), pretension (N) */
    double payload;        /* kg at the tip */
    double grav[3];        /* m/s^2 in the base frame */
    double cos_a[4], sin_a[4]; /* tendon azimuths, tendons 1, 2, 4, 5 */
} wr_plant;

/* Fill with the default tendon azimuths (225, 135, 315, 45 deg); the caller sets the rest. */
void wr_plant_init_tendons(wr_plant* p);
/* Path-length change of the four tendons at (theta_u, theta_f), m. */
void wr_plant_dl(const wr_plant* p, double tu, double tf, double dl[4]);
void wr_plant_tensions(const wr_plant* p, const double x[4], const double spools[4], double t[4]);
void wr_plant_force_from_tensions(const wr_plant* p, const double t[4], double u[2]);
/* x = (theta_u, theta_f, omega_u, omega_f) */
void wr_plant_derivative(const wr_plant* p, const double x[4], const double u[2], double dx[4]);
void wr_plant_derivative_tendon(const wr_plant* p, const double x[4], const double spools[4], double dx[4]);
/* One RK4 step in place; input = u[2] (tendon == 0) or spools[4] (tendon != 0). */
void wr_plant_rk4(const wr_plant* p, double x[4], const double* input, double dt, int tendon);
/* The SIL's one-axis step (tendon mode, flexion held at 0): the same equations restricted to the
 * ulnar axis, integrated the way the lockstep runner does it. */
void wr_plant_rk4_axis0(const wr_plant* p, double x[4], const double spools[4], double dt);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
#ifdef __cplusplus
}
#endif
#endif
