// wrist::Controller: the one per-tick entry point of the firmware core (1 kHz).
//
// Each tick: (1) the estimator advances both axes over the last tick with the mean force the
// actuation delivered during it, and applies the latest camera sample if there is a new one;
// (2) the selected control law computes the force per axis from the estimate and the
// reference; (3) the actuation turns the two forces into tensions and spool step targets at
// the angle predicted for the end of this tick (when the motors reach their targets).
// A board that moves the motors `delay` ticks later than that (the AVR plans its step windows
// ahead: board::kPlanAhead) says so with set_actuation_delay(): the estimator then advances
// with the force the motors deliver now (the one computed `delay` ticks ago), and the targets
// are for the angle predicted at the end of the tick in which they are reached.
// No heap, no floating point, no hardware: the command layer and the SIL call it alike.
#pragma once
#include <stdint.h>
#include "actuation.h"
#include "control.h"
#include "estimator.h"
#include "fixed.h"
#include "lookup.h"
#include "tables_gen.h"

namespace wrist {

constexpr int kAxes = 2;  // 0 = ulnar_radial, 1 = flexion_extension

struct CameraSample {
    uint8_t valid;        // 1 when this tick brings a new sample
    uint32_t capture_us;  // capture time on the controller's clock
    Angle angle[kAxes];
};

struct TickInput {
    uint32_t now_us;  // this tick's time
    AxisRef ref[kAxes];
    CameraSample camera;
};

enum TickFlags : uint8_t {
    kTickForceClipped = 1,
    kTickSampleUsed = 2,
    kTickSampleRejected = 4,
    kTickLifted = 8,
    kTickTensionMax = 16,
    kTickSpeedLimit = 32,
    kTickAccelLimit = 64,
};

struct TickOutput {
    Force force[kAxes];
    Sigma sigma[kAxes];
    Angle theta[kAxes];  // the estimate at this tick
    Rate omega[kAxes];
    Force tension[kMotors];  // tendons 1, 2, 4, 5
    int32_t steps[kMotors];  // step target per motor, reached at the end of this tick
    uint8_t flags;
};

class Controller {
public:
    // p and t must outlive the controller (they are not copied: flash/static on the AVR).
    void init(const gen::Params* p, const Tables* t, ControllerKind kind);
    void reset();
    void set_kind(ControllerKind kind);
    // 2: both axes (default); 1: the ulnar axis only (flexion force 0, its estimate held).
    void set_axes(uint8_t n) { axes_ = n == 1 ? 1 : 2; }
    ControllerKind kind() const { return kind_; }
    // 0 (the default: the native board, the SIL) .. kMaxDelay ticks between a tick's step targets
    // and the tick in which the motors move to them. Resets the controller.
    static constexpr uint8_t kMaxDelay = 2;
    void set_actuation_delay(uint8_t ticks);
    void tick(const TickInput& in, TickOutput& out);

    const AxisEstimator& estimator(int axis) const { return est_[axis]; }

private:
    const gen::Params* p_;
    const Tables* t_;
    ControllerKind kind_;
    uint8_t started_;
    uint8_t axes_;
    // (delay_ and the force rings ahead of the estimators: within reach of the AVR's 6-bit
    // load/store displacements)
    uint8_t delay_ = 0;
    // Per axis, a ring of the mean force the motors deliver during a tick: the motors move to a
    // tick's targets during the tick after it, plus delay_ ticks, so the force delivered during the
    // last tick is the mean of the forces of delay_ + 1 and delay_ + 2 ticks ago. Each push stores
    // its force's mean with the one before it: the estimator reads one entry, at(delay_).
    struct ForceHistory {
        static constexpr uint8_t kSize = kMaxDelay + 2;  // kMaxDelay + 1 used
        static_assert((kSize & (kSize - 1)) == 0, "a power of two: the ring's index is masked");
        Force mean[kSize];
        int32_t half;    // the last force pushed, halved
        uint8_t newest;  // slot of at(0), the mean of the last force pushed and the one before
        // (byte-wide index arithmetic: avr-gcc otherwise widens it to 16 bits)
        Force at(uint8_t k) const { return mean[static_cast<uint8_t>(static_cast<uint8_t>(newest + k) & (kSize - 1))]; }
        void push(Force f) {
            const int32_t h = sar32<1>(f.raw);
            const uint8_t n = static_cast<uint8_t>(static_cast<uint8_t>(newest - 1) & (kSize - 1));
            newest = n;
            mean[n] = Force{h + half};
            half = h;
        }
        // the last force pushed was f instead (the same as if f had been pushed)
        void amend(Force f) {
            const int32_t h = sar32<1>(f.raw);
            mean[newest] = Force{mean[newest].raw - half + h};
            half = h;
        }
    };
    ForceHistory u_[kAxes];
    AxisEstimator est_[kAxes];
    AxisControl ctl_[kAxes];
    MotorState motors_[kMotors];
};

}  // namespace wrist
