// Step targets on their way to the motors, for the twins of a board that plans its step windows
// ahead: the Mega (firmware/avr/main.cpp, wrist::kStepPlanAhead) moves its motors to a tick's
// targets `delay` ticks after the tick that computed them. Used by the lockstep SIL (sim/sil.cpp)
// and the virtual device (firmware/native/native_device.cpp).
#pragma once
#include <stdint.h>
#include <string.h>

namespace wrsim {

template <int MaxDelay>
class TargetDelay {
public:
    // delay in [0, MaxDelay]; until `delay` ticks have passed the motors hold `held`.
    void reset(int delay, const int32_t held[4]) {
        delay_ = delay < 0 ? 0 : (delay > MaxDelay ? MaxDelay : delay);
        head_ = 0;
        for (int k = 0; k < MaxDelay; ++k) memcpy(q_[k], held, sizeof q_[k]);
    }
    // This tick's targets in; the targets the motors move to during this tick out (valid until
    // the next call).
    const int32_t* push(const int32_t targets[4]) {
        if (delay_ == 0) return targets;
        memcpy(out_, q_[head_], sizeof out_);
        memcpy(q_[head_], targets, sizeof out_);
        head_ = (head_ + 1) % delay_;
        return out_;
    }

private:
    int32_t q_[MaxDelay > 0 ? MaxDelay : 1][4];  // a ring of `delay_` entries, the oldest at head_
    int32_t out_[4];
    int delay_ = 0;
    int head_ = 0;
};

}  // namespace wrsim
