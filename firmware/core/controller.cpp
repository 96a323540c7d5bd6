// The per-tick path: speed over size (avr-gcc -Os keeps the fixed-point helpers out of line).
#pragma GCC optimize("O2")
#include "controller.h"

#include <stddef.h>

namespace wrist {

void Controller::init(const gen::Params* p, const Tables* t, ControllerKind kind) {
    p_ = p;
    t_ = t;
    kind_ = kind;
    axes_ = kAxes;
    reset();
}

void Controller::reset() {
    started_ = 0;
    for (int a = 0; a < kAxes; ++a) {
        est_reset(est_[a], Angle{0});
        control_reset(ctl_[a]);
        ctl_[a].model = Force{0};  // (unused: the first tick predicts nothing, its law sets it)
        for (Force& f : u_[a].mean) f = Force{0};
        u_[a].half = 0;
        u_[a].newest = 0;
    }
    act_reset(motors_);
}

void Controller::set_actuation_delay(uint8_t ticks) {
    delay_ = ticks > kMaxDelay ? kMaxDelay : ticks;
    reset();
}

void Controller::set_kind(ControllerKind kind) {
    if (kind != kind_) {
        kind_ = kind;
        for (int a = 0; a < kAxes; ++a) control_reset(ctl_[a]);
    }
}

#if defined(__AVR__)
// smc_law as it is on the AVR (control_avr.cpp), its LawOut read in the registers it comes back in:
// avr-gcc 5.4 stores a returned 5-byte struct to the frame and loads it back (18 cycles a call).
// A complex long comes back in the same registers (real part r18..r21: u; imaginary r22..r25: sat
// in r22) and stays in them (a uint64_t would, but its high bytes cost a library shift).
static_assert(sizeof(LawOut) == 5 && offsetof(LawOut, u) == 0 && offsetof(LawOut, sat) == 4, "LawOut's registers");
__complex__ long smc_law_regs(const gen::Params& p, const Tables& t, AxisControl& c, const AxisRef& ref, Angle theta,
                              Rate omega, Sigma& sigma)
    __asm__("_ZN5wrist7smc_lawERKNS_3gen6ParamsERKNS_6TablesERNS_11AxisControlERKNS_7AxisRefENS_2FxILi28EEENSC_ILi24EEE"
            "RNSC_ILi20EEE");
#endif

namespace {

// The next prediction's model force for the laws that compute none (out of line: off the default
// path, which has it from the smc law).
__attribute__((noinline)) void model_for_prediction(AxisControl& c, const gen::Params& p, const AxisEstimator& e) {
    c.model = est_model(p, e.theta, e.omega);
}

// One axis's control step and what the tick reports of it; returns the force.
// (Always inlined per axis: the tick's state stays in registers, no loop over the axes.)
__attribute__((always_inline)) inline Force axis_control(ControllerKind kind, const gen::Params& p, const Tables& t,
                                                         AxisControl& c, const AxisRef& ref, const AxisEstimator& e,
                                                         TickOutput& out, int a, uint8_t& flags) {
    Force u;
    if (kind == ControllerKind::Smc) {  // (its flag comes back in a register: no flag in memory)
#if defined(__AVR__)
        const __complex__ long r = smc_law_regs(p, t, c, ref, e.theta, e.omega, out.sigma[a]);
        u = Force{__real__ r};
        if (static_cast<uint8_t>(__imag__ r)) flags |= kTickForceClipped;
#else
        const LawOut r = smc_law(p, t, c, ref, e.theta, e.omega, out.sigma[a]);
        u = r.u;
        if (r.sat) flags |= kTickForceClipped;
#endif
    } else {
        bool sat = false;
        u = control_step(kind, p, t, c, ref, e.theta, e.omega, out.sigma[a], sat);
        if (sat) flags |= kTickForceClipped;
        model_for_prediction(c, p, e);
    }
    out.force[a] = u;
    return u;
}

}  // namespace

uint8_t Controller::estimate_c(const TickInput& in) {
    const gen::Params& p = *p_;
    const bool both = axes_ == 2;
    uint8_t flags = 0;
    if (started_) {
        const uint8_t d = delay_;
        detail::est_predict_from(est_[0], p, u_[0], d, ctl_[0].model);
        if (both) detail::est_predict_from(est_[1], p, u_[1], d, ctl_[1].model);
    }
    if (in.camera.valid) {
        // (a sample newer than this tick's time, see Device::on_feedback: as of the tick)
        const uint32_t since = in.now_us - in.camera.capture_us;
        const HistoryAge age = est_age(static_cast<int32_t>(since) < 0 ? 0u : since);
        bool ok = est_correct(est_[0], p, in.camera.angle[0], age);
        if (both) ok = est_correct(est_[1], p, in.camera.angle[1], age) && ok;
        flags = ok ? kTickSampleUsed : kTickSampleRejected;
    }
    started_ = 1;
    return flags;
}

void Controller::tick(const TickInput& in, TickOutput& out) {
    // (1) estimate
    uint8_t flags = estimate(in);
    const gen::Params& p = *p_;
    const bool both = axes_ == 2;
    // (2) control
    Force u0, u1{0};
    if (kind_ == ControllerKind::Smc && both) {  // the default: both axes' law in one call
        static_assert(kTickForceClipped == 1, "smc_law2's flag");
        flags = static_cast<uint8_t>(flags | smc_law2(p, *t_, ctl_, in.ref, est_, out.force, out.sigma));
        u0 = out.force[0];
        u1 = out.force[1];
        u_[0].push(u0);
        u_[1].push(u1);
    } else {
        u0 = axis_control(kind_, p, *t_, ctl_[0], in.ref[0], est_[0], out, 0, flags);
        u_[0].push(u0);
        if (both) {
            u1 = axis_control(kind_, p, *t_, ctl_[1], in.ref[1], est_[1], out, 1, flags);
            u_[1].push(u1);
        } else {  // the flexion axis is held: no force
            out.force[1] = Force{0};
            out.sigma[1] = Sigma{0};
        }
    }
    // (3) actuate
    const uint8_t ft = act_tensions(p, u0, u1, out.tension);
    // The estimate's outputs and the look-ahead here, next to act_steps which takes it: computed
    // before the laws' calls they lived in the frame across them. (The laws leave est_ as it is.)
    static_assert(Controller::kMaxDelay == 2, "est_outputs: a look-ahead of up to two ticks more");
    Angle next0, next1;
    if (both) {
        detail::est_outputs2(est_, out, p.est_dt, delay_, next0, next1);
    } else {  // the flexion axis's estimate as it is
        next0 = detail::est_outputs(est_[0], out, 0, p.est_dt, delay_);
        out.theta[1] = est_[1].theta;
        out.omega[1] = est_[1].omega;
        next1 = est_[1].theta;
    }
    int16_t shortfall[kMotors];
    const uint8_t fs = act_steps_kept(p, *t_, out.tension, next0, next1, motors_, out.steps, shortfall);
    // (4) the force the estimator predicts with: what the planned spool positions deliver. It is
    // the commanded one unless a motor was held back by its limits (a fast move's start), when
    // the plant gets less; without this the estimate runs ahead until the camera corrects it.
    if (fs & (kActSpeed | kActAccel)) {
        int16_t su, sf;
        act_shortfalls(shortfall, su, sf);
        detail::deliver2(p, su, sf, out.force, u_, both);
    }
    // the actuation's four flags are the tick's, three bits up
    static_assert(kActLifted << 3 == kTickLifted && kActTensionMax << 3 == kTickTensionMax &&
                      kActSpeed << 3 == kTickSpeedLimit && kActAccel << 3 == kTickAccelLimit,
                  "actuation and tick flags line up");
    const uint8_t fa = static_cast<uint8_t>((ft | fs) & (kActLifted | kActTensionMax | kActSpeed | kActAccel));
    out.flags = static_cast<uint8_t>(flags | (fa << 3));
}

}  // namespace wrist
