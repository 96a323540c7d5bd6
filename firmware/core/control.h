// The control laws, one axis each, fixed point. All clip the force to +-force_max; the ones
// with memory (smc's integral, PID's integrator) do not wind up.
//
// smc-paper / smc-sgn (Sulaiman et al.): e = theta - theta_b, sigma = P1 e + P2 theta',
//     U = -(m/P2) (P1 theta' + P3 s(sigma)), s = tanh (table) or sgn.
// smc (this project's default): e = theta - theta_r, e' = theta' - theta_r', z = int e dt,
//     sigma = e' + lam e + w with w = ki z (the state: w += ki dt e, one product a tick),
//     U = k theta + c theta' + m theta_r'' - m lam e' - m ki e - m eta tanh(sigma / phi)
//     (m theta_r'' comes with the reference: AxisRef::ff)
//     (U_eq with the known stiffness and damping and the reference feedforward, U_sw with a
//     boundary layer phi; the integral in the surface removes the steady-state offset that
//     model error leaves; w only integrates when the output is not saturated in the direction
//     its step (ki dt e) pushes it, and is clamped so that m |w| <= force_max).
// pid: e = theta_r - theta, u = kp e + ki I + kd d, d = first-order filtered -theta',
//     differentiated from the angle (no kick), clamping anti-windup (as wristctl.control.Pid).
#pragma once
#include <stdint.h>
#include "fixed.h"
#include "lookup.h"
#include "tables_gen.h"

namespace wrist {

struct AxisEstimator;  // estimator.h

enum class ControllerKind : uint8_t { SmcPaper = 0, SmcSgn = 1, Smc = 2, Pid = 3 };

struct AxisControl {
    Sigma w;  // smc: ki times the integral of the error (rad/s, Q20), |w| <= s_w_max
    // est_model of the estimate this tick's law saw, which the next prediction starts from: the
    // smc law's model term, set by every law step of the controller (Controller::tick), read by
    // the next tick's est_predict. Not the law's memory: control_reset leaves it (a change of law
    // between two ticks keeps the estimate, and so its model force).
    Force model;
    Angle pid_i;  // pid: integral of the error (rad s)
    Angle pid_prev;
    Rate pid_d;
    uint8_t pid_init;
};

struct AxisRef {
    Angle pos;
    Rate vel;
    // m theta_r'': the smc law's feedforward force (N, Q19), ref_ff of the reference's acceleration,
    // computed where the reference is made (a segment's acceleration is constant: the device
    // computes it once a segment, not in every law call)
    Fx<19> ff;
};

// m acc as the smc law sums it (Q19): mulh24's product rounded right by 3 bits
inline Fx<19> ref_ff(const gen::Params& p, Accel acc) {
    return Fx<19>{rshr32<20 + 18 - 16 - 19>(mulh24(acc.raw, p.s_m.raw))};
}

void control_reset(AxisControl& c);

// The laws themselves (control_step dispatches to them).
// (they return the force and the clip flag together: 5 bytes come back in registers on the
// AVR, where a ninth argument, the flag's address, would go on the stack)
struct LawOut {
    Force u;
    uint8_t sat;  // 1: the force was clipped
};
LawOut smc_paper_law(bool sgn, const gen::Params& p, const Tables& t, const AxisRef& ref, Angle theta, Rate omega,
                     Sigma& sigma);
LawOut smc_law(const gen::Params& p, const Tables& t, AxisControl& c, const AxisRef& ref, Angle theta, Rate omega,
               Sigma& sigma);
// smc_law for two axes at once (the controller's tick with both running): for a = 0, 1
// force[a] = smc_law(p, t, c[a], ref[a], e[a].theta, e[a].omega, sigma[a]).u; returns 1 when either
// force was clipped, else 0. (On the AVR one routine: the entry check once, no register saves.)
#if defined(__AVR__)
// smc_law2 by hand (control_avr.cpp), called with its own conventions: the ABI's argument
// registers, the flag back in r24; it keeps r2, r3, r28, r29 (and r1 = 0) and clobbers every
// other register, which its caller saves once for all it calls (the tick does).
void smc_law2_asm();
__attribute__((always_inline)) inline uint8_t smc_law2(const gen::Params& p, const Tables& t, AxisControl* c,
                                                       const AxisRef* ref, const AxisEstimator* e, Force* force,
                                                       Sigma* sigma) {
    register const gen::Params* a0 asm("r24") = &p;
    register const Tables* a1 asm("r22") = &t;
    register AxisControl* a2 asm("r20") = c;
    register const AxisRef* a3 asm("r18") = ref;
    register const AxisEstimator* a4 asm("r16") = e;
    register Force* a5 asm("r14") = force;
    register Sigma* a6 asm("r12") = sigma;
    __asm__ volatile("call %x[f]"
                     : "+r"(a0), "+r"(a1), "+r"(a2), "+r"(a3), "+r"(a4), "+r"(a5), "+r"(a6)
                     : [f] "i"(&smc_law2_asm)
                     : "r0", "r4", "r5", "r6", "r7", "r8", "r9", "r10", "r11", "r26", "r27", "r30", "r31", "memory");
    return static_cast<uint8_t>(reinterpret_cast<uintptr_t>(a0));
}
#else
uint8_t smc_law2(const gen::Params& p, const Tables& t, AxisControl* c, const AxisRef* ref, const AxisEstimator* e,
                 Force* force, Sigma* sigma);
#endif

Force pid_law(const gen::Params& p, AxisControl& c, const AxisRef& ref, Angle theta, Sigma& sigma, bool& sat);

// One control step. Returns the clipped force; sigma_out gets the sliding variable (the
// error e for the PID); *saturated is set when the force was clipped.
inline Force control_step(ControllerKind kind, const gen::Params& p, const Tables& t, AxisControl& c,
                          const AxisRef& ref, Angle theta, Rate omega, Sigma& sigma_out, bool& saturated) {
    switch (kind) {
        case ControllerKind::SmcPaper:
        case ControllerKind::SmcSgn: {
            const LawOut r = smc_paper_law(kind == ControllerKind::SmcSgn, p, t, ref, theta, omega, sigma_out);
            saturated = r.sat != 0;
            return r.u;
        }
        case ControllerKind::Smc: {
            const LawOut r = smc_law(p, t, c, ref, theta, omega, sigma_out);
            saturated = r.sat != 0;
            return r.u;
        }
        case ControllerKind::Pid:
        default:
            return pid_law(p, c, ref, theta, sigma_out, saturated);
    }
}

}  // namespace wrist
