// The per-tick path: speed over size (avr-gcc -Os keeps the fixed-point helpers out of line).
#pragma GCC optimize("O2")
#include "controller.h"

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
        u_last_[a] = Force{0};
        u_last2_[a] = Force{0};
    }
    act_reset(motors_);
}

void Controller::set_kind(ControllerKind kind) {
    if (kind != kind_) {
        kind_ = kind;
        for (int a = 0; a < kAxes; ++a) control_reset(ctl_[a]);
    }
}

void Controller::tick(const TickInput& in, TickOutput& out) {
    const gen::Params& p = *p_;
    uint8_t flags = 0;
    // (1) estimate
    for (int a = 0; a < axes_; ++a) {
        if (started_) {
            const Force mean{rshr32<1>(u_last_[a].raw) + rshr32<1>(u_last2_[a].raw)};
            est_predict(est_[a], p, mean);
        }
    }
    if (in.camera.valid) {
        const HistoryAge age = est_age(in.now_us - in.camera.capture_us);
        bool ok = true;
        for (int a = 0; a < axes_; ++a) ok = est_correct(est_[a], p, in.camera.angle[a], age) && ok;
        flags = static_cast<uint8_t>(flags | (ok ? kTickSampleUsed : kTickSampleRejected));
    }
    started_ = 1;
    // (2) control
    Angle next[kAxes];
    for (int a = 0; a < kAxes; ++a) {
        if (a >= axes_) {
            out.force[a] = Force{0};
            out.sigma[a] = Sigma{0};
            out.theta[a] = est_[a].theta;
            out.omega[a] = est_[a].omega;
            next[a] = est_[a].theta;
            continue;
        }
        bool sat = false;
        const Force u = control_step(kind_, p, *t_, ctl_[a], in.ref[a], est_[a].theta, est_[a].omega, out.sigma[a], sat);
        if (sat) flags |= kTickForceClipped;
        out.force[a] = u;
        out.theta[a] = est_[a].theta;
        out.omega[a] = est_[a].omega;
        u_last2_[a] = u_last_[a];
        u_last_[a] = u;
        next[a] = est_[a].theta + mulf<28>(est_[a].omega, p.est_dt);  // at the end of this tick
    }
    // (3) actuate
    const uint8_t ft = act_tensions(p, out.force[0], out.force[1], out.tension);
    const uint8_t fs = act_steps(p, *t_, out.tension, next[0], next[1], motors_, out.steps);
    // the actuation's four flags are the tick's, three bits up
    static_assert(kActLifted << 3 == kTickLifted && kActTensionMax << 3 == kTickTensionMax &&
                      kActSpeed << 3 == kTickSpeedLimit && kActAccel << 3 == kTickAccelLimit,
                  "actuation and tick flags line up");
    const uint8_t fa = static_cast<uint8_t>((ft | fs) & (kActLifted | kActTensionMax | kActSpeed | kActAccel));
    out.flags = static_cast<uint8_t>(flags | (fa << 3));
}

}  // namespace wrist
