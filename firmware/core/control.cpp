// The per-tick path: speed over size (avr-gcc -Os keeps the fixed-point helpers out of line).
#pragma GCC optimize("O2")
#include "control.h"

namespace wrist {

void control_reset(AxisControl& c) {
    c.z = Angle{0};
    c.pid_i = Angle{0};
    c.pid_prev = Angle{0};
    c.pid_d = Rate{0};
    c.pid_init = 0;
}

namespace {

inline Force clip(Force u, const gen::Params& p, bool& saturated) {
    const Force lo = -p.force_max;
    saturated = (u > p.force_max) || (u < lo);
    return clamp(u, lo, p.force_max);
}

// k (K<11>) times s (Q16, |s| <= 65536) as a force (Q7_24): one 16x16 product.
inline Force gain_times_unit(K<11> k, int32_t s) {
    if (s >= 65536) return Force{static_cast<int32_t>(shl32<13>(static_cast<uint32_t>(static_cast<int32_t>(k.raw))))};
    if (s <= -65536) return Force{-static_cast<int32_t>(shl32<13>(static_cast<uint32_t>(static_cast<int32_t>(k.raw))))};
    const int32_t m = mul_u16k_raw<3>(static_cast<uint16_t>(s < 0 ? -s : s), k.raw);
    return Force{s < 0 ? -m : m};
}

Force smc_paper(bool sgn, const gen::Params& p, const Tables& t, const AxisRef& ref, Angle theta,
                Rate omega, Sigma& sigma, bool& sat) {
    const Angle e = theta - ref.pos;
    sigma = mulk<20>(e, p.sp_p1) + mulk<20>(omega, p.sp_p2);
    int32_t s;
    if (sgn) {
        s = sigma.raw > 0 ? 65536 : (sigma.raw < 0 ? -65536 : 0);
    } else {
        s = tanh_q16(sigma, t);
    }
    const Force u = -(mulk<24>(omega, p.sp_a) + gain_times_unit(p.sp_b, s));
    return clip(u, p, sat);
}

Force smc(const gen::Params& p, const Tables& t, AxisControl& c, const AxisRef& ref, Angle theta,
          Rate omega, Sigma& sigma, bool& sat) {
    const Angle e = theta - ref.pos;
    const Rate ed = omega - ref.vel;
    sigma = convert<20>(ed) + mulk<20>(e, p.s_lam) + mulk<20>(c.z, p.s_ki);
    const int32_t s = tanh_q16(mulk<20>(sigma, p.s_inv_phi), t);
    Force u = mulk<24>(theta, p.s_k) + mulk<24>(omega, p.s_c);
    u = u + mulk<24>(ref.acc, p.s_m);
    u = u - mulk<24>(ed, p.s_mlam);
    u = u - mulk<24>(e, p.s_mki);
    u = u - gain_times_unit(p.s_meta, s);
    const Force out = clip(u, p, sat);
    // no windup: hold the integral while saturated in the direction the error drives it
    const bool hold = (u > p.force_max && e.raw < 0) || (u < -p.force_max && e.raw > 0);
    if (!hold) {
        c.z = clamp(c.z + mulk<28>(e, p.est_dt), -p.s_z_max, p.s_z_max);
    }
    return out;
}

Force pid(const gen::Params& p, AxisControl& c, const AxisRef& ref, Angle theta, Sigma& sigma, bool& sat) {
    const Angle e = ref.pos - theta;
    sigma = convert<20>(e);
    if (!c.pid_init) {
        c.pid_prev = theta;
        c.pid_init = 1;
    }
    const Rate raw_d = -mulk<24>(theta - c.pid_prev, p.pid_inv_dt);
    c.pid_prev = theta;
    c.pid_d = c.pid_d + mulk<24>(raw_d - c.pid_d, p.pid_alpha);
    Force u = mulk<24>(e, p.pid_kp) + mulk<24>(c.pid_i, p.pid_ki);
    u = u + mulk<24>(c.pid_d, p.pid_kd);
    const Force out = clip(u, p, sat);
    if (out == u || ((u.raw > 0) != (e.raw > 0))) {
        c.pid_i = c.pid_i + mulk<28>(e, p.est_dt);
    }
    return out;
}

}  // namespace

Force control_step(ControllerKind kind, const gen::Params& p, const Tables& t, AxisControl& c,
                   const AxisRef& ref, Angle theta, Rate omega, Sigma& sigma_out, bool& saturated) {
    switch (kind) {
        case ControllerKind::SmcPaper:
            return smc_paper(false, p, t, ref, theta, omega, sigma_out, saturated);
        case ControllerKind::SmcSgn:
            return smc_paper(true, p, t, ref, theta, omega, sigma_out, saturated);
        case ControllerKind::Smc:
            return smc(p, t, c, ref, theta, omega, sigma_out, saturated);
        case ControllerKind::Pid:
        default:
            return pid(p, c, ref, theta, sigma_out, saturated);
    }
}

}  // namespace wrist
