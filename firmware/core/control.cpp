// The per-tick path: speed over size (avr-gcc -Os keeps the fixed-point helpers out of line).
#pragma GCC optimize("O2", "no-tree-pre")  // (no-tree-pre: fewer values kept live across the products)
#include "control.h"
#include "estimator.h"

namespace wrist {

void control_reset(AxisControl& c) {  // (c.model as it is: see AxisControl)
    c.w = Sigma{0};
    c.pid_i = Angle{0};
    c.pid_prev = Angle{0};
    c.pid_d = Rate{0};
    c.pid_init = 0;
}

namespace {

// The laws sum their force terms in Q19 (range +-4096 N, LSB 1.9e-6 N): each term is at most
// (largest coefficient of its format) x (largest input) and the six of the smc add up to less
// than 3,920 N, so they sum without saturation; the clip to +-force_max then makes the Q7_24
// output exact. The differences of inputs saturate, so any raw input is safe.
constexpr int kSumFrac = 19;

inline Force clip19(int32_t u, const gen::Params& p, bool& saturated) {
    const int32_t hi = sar32<24 - kSumFrac>(p.force_max.raw);
    saturated = u > hi || u < -hi;
    return Force{static_cast<int32_t>(shl32<24 - kSumFrac>(static_cast<uint32_t>(clamp32(u, -hi, hi))))};
}

// clip19's values without the shift of force_max: for f = force_max >= 0 and an integer u,
// u > floor(f / 2^5) iff u 2^5 > f, and floor(f / 2^5) 2^5 is f with its low 5 bits cleared;
// |u| >= 2^26 is beyond the clip (f < 2^31), below it u 2^5 fits. Returns 0, or +-1: clipped
// (the sign of u).
inline int8_t clip19_fast(int32_t u, int32_t f, int32_t& out) {
    static_assert(24 - kSumFrac == 5, "the shift");
    const int32_t top = static_cast<int32_t>(static_cast<uint32_t>(f) & ~uint32_t{31});
    if (u >= -(int32_t{1} << 26) && u < (int32_t{1} << 26)) {
        const int32_t v = static_cast<int32_t>(shl32<5>(static_cast<uint32_t>(u)));
        if (v > f) {
            out = top;
            return 1;
        }
        if (v < -f) {
            out = -top;
            return -1;
        }
        out = v;
        return 0;
    }
    out = u < 0 ? -top : top;
    return u < 0 ? -1 : 1;
}

// clip19 as clip19_fast's result: out in Q7_24, 0 or the side it was clipped on (+1: u > 0).
inline int8_t clip19_side(int32_t u, const gen::Params& p, int32_t& out) {
    if (p.force_max.raw >= 0) return clip19_fast(u, p.force_max.raw, out);
    bool sat;  // (a negative limit: not a useful one, clip19's values all the same)
    out = clip19(u, p, sat).raw;
    return sat ? (u > 0 ? 1 : -1) : 0;
}

// x in 16 bits at one of two scales: x / 2^8 rounded (fine = true) while |x| < 127 2^16, else
// x / 2^16 rounded, saturating (hi16_round). The fine value is within +-32512: no overflow.
inline int16_t two_scale16(int32_t x, bool& fine) {
    const int16_t top = static_cast<int16_t>(x >> 16);
    fine = static_cast<uint16_t>(top + 127) < 254u;
    return fine ? static_cast<int16_t>(rshr32<8>(x)) : hi16_round(x);
}

}  // namespace

// The paper's law in C++: the host's, and the AVR's for parameters off its assembly's path.
#if defined(__AVR__)
extern "C" __attribute__((noinline, used)) LawOut wrist_smc_paper_law_c(bool sgn, const gen::Params& p, const Tables& t,
                                                                       const AxisRef& ref, Angle theta, Rate omega,
                                                                       Sigma& sigma);
extern "C" LawOut wrist_smc_paper_law_c(bool sgn, const gen::Params& p, const Tables& t, const AxisRef& ref,
                                        Angle theta, Rate omega, Sigma& sigma) {
#else
// (WRIST_TIMED, fixed.h: the PIL bench times the laws by their entry points)
WRIST_TIMED LawOut smc_paper_law(bool sgn, const gen::Params& p, const Tables& t, const AxisRef& ref, Angle theta,
                                 Rate omega, Sigma& sigma) {
#endif
    // sigma in Q18: both products with a 16-bit shift (no bit shifts); out in Q11_20
    const int32_t e = sat_sub32(theta.raw, ref.pos.raw);
    // P2 = 1 (1024 in K<10>) is the default: its product is floor(omega 2^10 / 2^16), a shift
    const int32_t p2w = p.sp_p2.raw == 1024 ? sar32<6>(omega.raw) : mulf_raw<24 + 10 - 18>(omega.raw, p.sp_p2.raw);
    const int32_t s18 = sat_add32(mulf_raw<28 + 6 - 18>(e, p.sp_p1.raw), p2w);
    sigma = Sigma{sat_shl32<2>(s18)};
    // u = -(a theta' + b s(sigma)); b |s| by its magnitude (gain_times_unit's values), its sign
    // by sigma's: s = sgn(sigma) or tanh(sigma)
    int32_t u = -mulf_raw<24 + 11 - kSumFrac>(omega.raw, p.sp_a.raw);
    if (s18 != 0) {
        int32_t m;
        if (sgn) {
            m = static_cast<int32_t>(p.sp_b.raw) * (int32_t{1} << 8);
        } else {
            m = mul_us16(tanh_mag_q16<18>(static_cast<uint32_t>(abs32(s18)), t), p.sp_b.raw) >> 8;
        }
        u = s18 < 0 ? u + m : u - m;
    }
    int32_t out;
    const uint8_t sat = clip19_side(u, p, out) != 0;
    return LawOut{Force{out}, sat};
}

// The default law in C++: the host's, and the AVR's for parameters off its assembly's path.
#if defined(__AVR__)
extern "C" __attribute__((noinline, used)) LawOut wrist_smc_law_c(const gen::Params& p, const Tables& t, AxisControl& c,
                                                                 const AxisRef& ref, Angle theta, Rate omega,
                                                                 Sigma& sigma);
extern "C" LawOut wrist_smc_law_c(const gen::Params& p, const Tables& t, AxisControl& c, const AxisRef& ref,
                                  Angle theta, Rate omega, Sigma& sigma) {
#else
WRIST_TIMED LawOut smc_law(const gen::Params& p, const Tables& t, AxisControl& c, const AxisRef& ref,
                                         Angle theta, Rate omega, Sigma& sigma) {
#endif
    // k theta + c theta' (est_model: from the estimate's rounded high words, at the default k, c
    // within 8e-5 N and 2e-4 N), kept for the next prediction, which starts from this estimate
    const Force model = est_model(p, theta, omega);
    c.model = model;
    int32_t u = rshr32<24 - kSumFrac>(model.raw);
    // The errors in 16 bits, so that their four products are 16 x 16 (two_scale16): e in units of
    // 2^-20 rad while |e| < 127 2^-12 rad (0.031: tracking), else of 2^-12 rad (Q3_12, the whole
    // range of Q28); e' in units of 2^-16 rad/s while below 0.49 rad/s, else of 2^-8 rad/s (Q7_8).
    // Rounded, so unbiased. Fine, the rounding is at most 2^-21 rad (lam e: 1.4e-5 rad/s, under
    // the 2.9e-5 of the 2^-20 floor of the mulh24 these replace) and 2^-17 rad/s (m lam e': 1e-5 N);
    // coarse, 1.2e-4 rad (lam e: 3.7e-3 rad/s, m ki e: 1.2e-3 N, 0.4 % of lam e, ki e at
    // |e| >= 0.031) and 2e-3 rad/s (m lam e': 2.6e-3 N, 0.4 % of it at |e'| >= 0.49).
    // Against the float law (tests/test_fixed_controllers.py's run, |e| <= 0.013, |e'| <= 0.11:
    // fine): sigma within 9.4e-5 (1.13e-4 with the mulh24's), u within 6.2e-4 N (6.5e-4); the
    // same run with |e| to 0.2 and |e'| to 2 (coarse): 5.7e-3 and 1.0e-2 N (1.4e-3, 1.6e-3 N),
    // the sigma error through m eta tanh. ref_ff's product keeps mulh24 (2^-12 rad/s^2).
    const int32_t e = sat_sub32(theta.raw, ref.pos.raw);
    const int32_t ed = sat_sub32(omega.raw, ref.vel.raw);
    bool efine, edfine;
    const int16_t e16 = two_scale16(e, efine);
    const int16_t ed16 = two_scale16(ed, edfine);
    // m lam e' (m lam in K<11>): Q27 fine, Q19 coarse
    const int32_t pd = mul_ss16(ed16, p.s_mlam.raw);
    u -= edfine ? rshr32<8>(pd) : pd;
    // lam e (K<8>): Q28 fine, Q20 coarse; |e'| <= 128, |lam e| <= 127 x 8, |w| <= force_max / m:
    // within Q11_20's +-2048
    const int32_t pl = mul_ss16(e16, p.s_lam.raw);
    const Sigma sg{sar32<4>(ed) + (efine ? rshr32<8>(pl) : pl) + c.w.raw};
    sigma = sg;
    static_assert(kSumFrac == 19, "ref.ff's format");
    u += ref.ff.raw;
    // m ki e (K<9>): Q29 fine, Q21 coarse
    const int32_t pk = mul_ss16(e16, p.s_mki.raw);
    u -= efine ? rshr32<10>(pk) : rshr32<2>(pk);
    // w's step ki dt e (K<14>, used unless held below): Q34 fine, Q26 coarse, to Q20
    const int32_t pw = mul_ss16(e16, p.s_kidt.raw);
    const int32_t dw = efine ? rshr32<14>(pw) : rshr32<6>(pw);
    // phi = 1 (1/phi = 2048 in K<11>) is the default: its product is the identity
    const Sigma arg = p.s_inv_phi.raw == 2048 ? sg : mulf<20>(sg, p.s_inv_phi);
    // u -= m eta tanh(arg): the magnitude from |arg| (tanh is odd), added or subtracted by arg's
    // sign (gain_times_unit's values without its sign round trip)
    const uint16_t mag = tanh_mag_q16<20>(static_cast<uint32_t>(abs32(arg.raw)), t);
    const int32_t sw = mul_us16(mag, p.s_meta.raw) >> 8;
    if (arg.raw < 0) {
        u += sw;
    } else {
        u -= sw;
    }
    // clip19's values; the no-windup hold when clipped: w is held while its step would drive the
    // output further into the clip (clipped high: w going down, so sigma down and u up). For
    // ki >= 0 and |w| <= w_max, as w always is, the new w moves from w by e's sign or not at all:
    // the same as holding while the error drives the output into the clip.
    int32_t out;
    const int8_t side = clip19_side(u, p, out);
    const Sigma wn = clamp(Sigma{c.w.raw + dw}, -p.s_w_max, p.s_w_max);
    const bool hold = side > 0 ? wn.raw < c.w.raw : (side < 0 ? wn.raw > c.w.raw : false);
    if (!hold) {
        c.w = wn;
    }
    return LawOut{Force{out}, static_cast<uint8_t>(side != 0)};
}

// Both axes' default law: two calls of the C++ law of one axis (the host's smc_law2, and the AVR's for
// parameters off its assembly's path).
#if defined(__AVR__)
extern "C" __attribute__((noinline, used)) uint8_t wrist_smc_law2_c(const gen::Params& p, const Tables& t,
                                                                   AxisControl* c, const AxisRef* ref,
                                                                   const AxisEstimator* e, Force* force, Sigma* sigma);
extern "C" uint8_t wrist_smc_law2_c(const gen::Params& p, const Tables& t, AxisControl* c, const AxisRef* ref,
                                    const AxisEstimator* e, Force* force, Sigma* sigma) {
#define WRIST_SMC_LAW_C wrist_smc_law_c
#else
uint8_t smc_law2(const gen::Params& p, const Tables& t, AxisControl* c, const AxisRef* ref, const AxisEstimator* e,
                 Force* force, Sigma* sigma) {
#define WRIST_SMC_LAW_C smc_law
#endif
    const LawOut r0 = WRIST_SMC_LAW_C(p, t, c[0], ref[0], e[0].theta, e[0].omega, sigma[0]);
    force[0] = r0.u;
    const LawOut r1 = WRIST_SMC_LAW_C(p, t, c[1], ref[1], e[1].theta, e[1].omega, sigma[1]);
    force[1] = r1.u;
    return static_cast<uint8_t>(r0.sat | r1.sat);
#undef WRIST_SMC_LAW_C
}

WRIST_TIMED Force pid_law(const gen::Params& p, AxisControl& c, const AxisRef& ref, Angle theta, Sigma& sigma, bool& sat) {
    const Angle e{sat_sub32(ref.pos.raw, theta.raw)};
    sigma = convert<20>(e);
    if (!c.pid_init) {
        c.pid_prev = theta;
        c.pid_init = 1;
    }
    // (theta - prev) / dt saturates in Q7_24 beyond 128 rad/s: the filter's input is clipped there
    const Rate raw_d{sat_neg32(mulf<24>(Angle{sat_sub32(theta.raw, c.pid_prev.raw)}, p.pid_inv_dt).raw)};
    c.pid_prev = theta;
    c.pid_d = Rate{c.pid_d.raw + mulf<24>(Rate{sat_sub32(raw_d.raw, c.pid_d.raw)}, p.pid_alpha).raw};
    // (the PID's gains span wider formats than the smc's: its sum saturates)
    const int32_t u = sat_add32(sat_add32(mulf<kSumFrac>(e, p.pid_kp).raw, mulf<kSumFrac>(c.pid_i, p.pid_ki).raw),
                                mulf<kSumFrac>(c.pid_d, p.pid_kd).raw);
    const Force out = clip19(u, p, sat);
    if (!sat || ((u > 0) != (e.raw > 0))) {
        c.pid_i = Angle{sat_add32(c.pid_i.raw, mulf<28>(e, p.est_dt).raw)};
    }
    return out;
}

}  // namespace wrist
