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
#include <stddef.h>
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

namespace detail {

// The estimate's outputs of axis a (out.theta[a], out.omega[a]) and its look-ahead: the angle at
// the end of this tick, or `delay` (<= 2, Controller::kMaxDelay) ticks later (|omega dt| << 2^28:
// times 3 cannot overflow). omega's rounded high word (Q7_8) is enough: the angle is off by
// 2e-6 rad a tick ahead at most, a 5e-8 m change of the tendon path (0.004 microsteps).
// (est_outputs_c: the portable C++, the host's est_outputs and on the AVR the reference of its
// assembly, tests/test_avr_glue.py.)
__attribute__((always_inline)) inline Angle est_outputs_c(const AxisEstimator& e, TickOutput& out, int a, K<24> dt,
                                                          uint8_t delay) {
    out.theta[a] = e.theta;
    out.omega[a] = e.omega;
    const int32_t step = rshr32<8 + 24 - 28>(mul_ss16(hi16_round(e.omega.raw), dt.raw));
    int32_t ahead = step;  // (additions: avr-gcc calls a 32 x 16 multiply routine for step * (1 + delay))
    if (delay >= 1) ahead += step;
    if (delay >= 2) ahead += step;
    return Angle{sat_add32(e.theta.raw, ahead)};
}
#if defined(__AVR__)
// est_outputs's steps for one axis: the estimate by X+ into N (theta) and w (omega), stored at
// out.theta[a] = Z + OT and out.omega[a] = Z + OT + 8, the look-ahead left in N (labels 1, 4..7).
#define WRIST_EST_OUTPUTS(N, OT) \
        "ld   %A[" N "], X+\n\t"  /* n = theta, w = omega: into out */                                     \
        "ld   %B[" N "], X+\n\t"                                                                           \
        "ld   %C[" N "], X+\n\t"                                                                           \
        "ld   %D[" N "], X+\n\t"                                                                           \
        "ld   %A[w], X+\n\t"                                                                               \
        "ld   %B[w], X+\n\t"                                                                               \
        "ld   %C[w], X+\n\t"                                                                               \
        "ld   %D[w], X+\n\t"                                                                               \
        "std  Z+" OT ", %A[" N "]\n\t"                                                                     \
        "std  Z+" OT "+1, %B[" N "]\n\t"                                                                   \
        "std  Z+" OT "+2, %C[" N "]\n\t"                                                                   \
        "std  Z+" OT "+3, %D[" N "]\n\t"                                                                   \
        "std  Z+" OT "+8, %A[w]\n\t"                                                                       \
        "std  Z+" OT "+9, %B[w]\n\t"                                                                       \
        "std  Z+" OT "+10, %C[w]\n\t"                                                                      \
        "std  Z+" OT "+11, %D[w]\n\t"                                                                      \
        /* h = hi16_round(omega) in %D[w]:%C[w]: up by bit 15 unless 32767 (the overflow undone) */        \
        "sbrs %B[w], 7\n\t"                                                                                \
        "rjmp 1f\n\t"                                                                                      \
        "sec\n\t"                                                                                          \
        "adc  %C[w], __zero_reg__\n\t"                                                                     \
        "adc  %D[w], __zero_reg__\n\t"                                                                     \
        "brvc 1f\n\t"                                                                                      \
        "sec\n\t"                                                                                          \
        "sbc  %C[w], __zero_reg__\n\t"                                                                     \
        "sbc  %D[w], __zero_reg__\n"                                                                       \
        "1:\n\t"  /* q = h dt, signed 16 x 16 (the high x low products by mulsu, sign-extended by sbc) */  \
        "clr  %[z]\n\t"                                                                                    \
        "muls %D[w], %B[k]\n\t"                                                                            \
        "movw %C[q], r0\n\t"                                                                               \
        "mul  %C[w], %A[k]\n\t"                                                                            \
        "movw %A[q], r0\n\t"                                                                               \
        "mulsu %D[w], %A[k]\n\t"                                                                           \
        "sbc  %D[q], %[z]\n\t"                                                                             \
        "add  %B[q], r0\n\t"                                                                               \
        "adc  %C[q], r1\n\t"                                                                               \
        "adc  %D[q], %[z]\n\t"                                                                             \
        "mulsu %B[k], %C[w]\n\t"                                                                           \
        "sbc  %D[q], %[z]\n\t"                                                                             \
        "add  %B[q], r0\n\t"                                                                               \
        "adc  %C[q], r1\n\t"                                                                               \
        "adc  %D[q], %[z]\n\t"                                                                             \
        "clr  r1\n\t"  /* step = rshr32<4>(q): the last bit out rounds */                                  \
        ".rept 4\n\t"                                                                                      \
        "asr  %D[q]\n\t"                                                                                   \
        "ror  %C[q]\n\t"                                                                                   \
        "ror  %B[q]\n\t"                                                                                   \
        "ror  %A[q]\n\t"                                                                                   \
        ".endr\n\t"                                                                                        \
        "adc  %A[q], __zero_reg__\n\t"                                                                     \
        "adc  %B[q], __zero_reg__\n\t"                                                                     \
        "adc  %C[q], __zero_reg__\n\t"                                                                     \
        "adc  %D[q], __zero_reg__\n\t"                                                                     \
        /* ahead = (1 + delay) step: 2 step, then 3 step for delay 2 (delay <= 2: bit 1 is delay 2) */     \
        "tst  %[d]\n\t"                                                                                    \
        "breq 5f\n\t"                                                                                      \
        "movw %A[w], %A[q]\n\t"                                                                            \
        "movw %C[w], %C[q]\n\t"                                                                            \
        "lsl  %A[w]\n\t"                                                                                   \
        "rol  %B[w]\n\t"                                                                                   \
        "rol  %C[w]\n\t"                                                                                   \
        "rol  %D[w]\n\t"                                                                                   \
        "sbrs %[d], 1\n\t"                                                                                 \
        "rjmp 4f\n\t"                                                                                      \
        "add  %A[w], %A[q]\n\t"                                                                            \
        "adc  %B[w], %B[q]\n\t"                                                                            \
        "adc  %C[w], %C[q]\n\t"                                                                            \
        "adc  %D[w], %D[q]\n"                                                                              \
        "4:\n\t"                                                                                           \
        "movw %A[q], %A[w]\n\t"                                                                            \
        "movw %C[q], %C[w]\n"                                                                              \
        "5:\n\t"  /* next = sat_add32(theta, ahead) */                                                     \
        "add  %A[" N "], %A[q]\n\t"                                                                        \
        "adc  %B[" N "], %B[q]\n\t"                                                                        \
        "adc  %C[" N "], %C[q]\n\t"                                                                        \
        "adc  %D[" N "], %D[q]\n\t"                                                                        \
        "brvc 7f\n\t"                                                                                      \
        "bst  %D[" N "], 7\n\t"                                                                            \
        "clr  %A[" N "]\n\t"                                                                               \
        "clr  %B[" N "]\n\t"                                                                               \
        "clr  %C[" N "]\n\t"                                                                               \
        "clr  %D[" N "]\n\t"                                                                               \
        "brtc 6f\n\t"                                                                                      \
        "com  %A[" N "]\n\t"                                                                               \
        "com  %B[" N "]\n\t"                                                                               \
        "com  %C[" N "]\n\t"                                                                               \
        "com  %D[" N "]\n\t"                                                                               \
        "lsr  %D[" N "]\n\t"                                                                               \
        "rjmp 7f\n"                                                                                        \
        "6:\n\t"                                                                                           \
        "sec\n\t"                                                                                          \
        "ror  %D[" N "]\n"                                                                                 \
        "7:\n\t"

// The same in one asm block: the estimate read once (X+), both outputs stored from those
// registers, few registers held (avr-gcc's code reloads the estimate and its pointers).
__attribute__((always_inline)) inline Angle est_outputs(const AxisEstimator& e, TickOutput& out, int a, K<24> dt,
                                                        uint8_t delay) {
    static_assert(offsetof(AxisEstimator, theta) == 0 && offsetof(AxisEstimator, omega) == 4,
                  "the estimate's words in order (ld X+)");
    static_assert(offsetof(TickOutput, omega) == offsetof(TickOutput, theta) + 4 * kAxes && kAxes == 2,
                  "out.omega[a] at out.theta[a] + 8");
    const AxisEstimator* x = &e;
    int32_t n, w, q;
    uint8_t z;
    __asm__ volatile(  // (volatile: its stores into out are a side effect, not only the angle)
        WRIST_EST_OUTPUTS("n", "0")
        : [n] "=&r"(n), [w] "=&a"(w), [q] "=&r"(q), [z] "=&r"(z), [x] "+x"(x)
        : "z"(&out.theta[a]), [k] "a"(dt.raw), [d] "r"(delay)
        : "r0", "memory");
    return Angle{n};
}
// Both axes' in one block (both running: e[0], e[1] in turn by X), the first look-ahead held in
// its registers while the second is made (avr-gcc's code for two est_outputs spills it).
__attribute__((always_inline)) inline void est_outputs2(const AxisEstimator* e, TickOutput& out, K<24> dt,
                                                        uint8_t delay, Angle& next0, Angle& next1) {
    const AxisEstimator* x = e;
    int32_t n0, n1, w, q;
    uint8_t z;
    __asm__ volatile(
        WRIST_EST_OUTPUTS("n0", "0")
        "subi r26, lo8(-(%[s]))\n\t"  // X = e + 1 (from e's omega: the 8 bytes read)
        "sbci r27, hi8(-(%[s]))\n\t"
        WRIST_EST_OUTPUTS("n1", "4")
        : [n0] "=&r"(n0), [n1] "=&r"(n1), [w] "=&a"(w), [q] "=&r"(q), [z] "=&r"(z), [x] "+x"(x)
        : "z"(&out.theta[0]), [k] "a"(dt.raw), [d] "r"(delay), [s] "n"(sizeof(AxisEstimator) - 8)
        : "r0", "memory");
    next0 = Angle{n0};
    next1 = Angle{n1};
}
#else
__attribute__((always_inline)) inline Angle est_outputs(const AxisEstimator& e, TickOutput& out, int a, K<24> dt,
                                                        uint8_t delay) {
    return est_outputs_c(e, out, a, dt, delay);
}
#endif
#if !defined(__AVR__)
inline void est_outputs2(const AxisEstimator* e, TickOutput& out, K<24> dt, uint8_t delay, Angle& next0,
                         Angle& next1) {
    next0 = est_outputs_c(e[0], out, 0, dt, delay);
    next1 = est_outputs_c(e[1], out, 1, dt, delay);
}
#endif

}  // namespace detail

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
    const AxisControl& control(int axis) const { return ctl_[axis]; }

    // The tick's step (1): both axes' predictions (after the first tick) with the force delivered
    // during the last tick, then the camera sample's corrections if it brings one; returns the
    // tick's sample flags (kTickSampleUsed, kTickSampleRejected or 0). estimate_c: the portable
    // C++, the host's estimate and on the AVR the reference of est_tick's assembly
    // (tests/native/glue_check.cpp).
    uint8_t estimate(const TickInput& in);
    uint8_t estimate_c(const TickInput& in);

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
        // (push_c: the portable C++, the host's push and on the AVR the reference of its assembly)
        void push_c(Force f) {
            const int32_t h = sar32<1>(f.raw);
            const uint8_t n = static_cast<uint8_t>(static_cast<uint8_t>(newest - 1) & (kSize - 1));
            newest = n;
            mean[n] = Force{h + half};
            half = h;
        }
#if defined(__AVR__)
        // The same by hand: this ring by Z with displacements, f left in its registers (avr-gcc's
        // code reloads the ring's pointer for each field and multiplies the index).
        __attribute__((always_inline)) void push(Force f) {
            static_assert(kSize == 4 && sizeof(Force) == 4, "the slot's offset: 4 (index & 3)");
            ForceHistory* z = this;
            int32_t h, m;
            uint8_t n;
            __asm__ volatile(
                "movw %A[h], %A[f]\n\t"  // h = f >> 1
                "movw %C[h], %C[f]\n\t"
                "asr  %D[h]\n\t"
                "ror  %C[h]\n\t"
                "ror  %B[h]\n\t"
                "ror  %A[h]\n\t"
                "ldd  %[n], Z+%[on]\n\t"  // newest = n = (newest - 1) & 3
                "subi %[n], 1\n\t"
                "andi %[n], 3\n\t"
                "std  Z+%[on], %[n]\n\t"
                "ldd  %A[m], Z+%[oh]\n\t"  // m = h + half; half = h
                "ldd  %B[m], Z+%[oh]+1\n\t"
                "ldd  %C[m], Z+%[oh]+2\n\t"
                "ldd  %D[m], Z+%[oh]+3\n\t"
                "add  %A[m], %A[h]\n\t"
                "adc  %B[m], %B[h]\n\t"
                "adc  %C[m], %C[h]\n\t"
                "adc  %D[m], %D[h]\n\t"
                "std  Z+%[oh], %A[h]\n\t"
                "std  Z+%[oh]+1, %B[h]\n\t"
                "std  Z+%[oh]+2, %C[h]\n\t"
                "std  Z+%[oh]+3, %D[h]\n\t"
                "lsl  %[n]\n\t"  // mean[n] = m
                "lsl  %[n]\n\t"
                "add  r30, %[n]\n\t"
                "adc  r31, __zero_reg__\n\t"
                "st   Z, %A[m]\n\t"
                "std  Z+1, %B[m]\n\t"
                "std  Z+2, %C[m]\n\t"
                "std  Z+3, %D[m]"
                : "+z"(z), [h] "=&r"(h), [m] "=&r"(m), [n] "=&d"(n)
                : [f] "r"(f.raw), [on] "n"(offsetof(ForceHistory, newest)), [oh] "n"(offsetof(ForceHistory, half))
                : "memory");
        }
#else
        void push(Force f) { push_c(f); }
#endif
        // the last force pushed was f instead (the same as if f had been pushed; amend_c: the
        // portable C++, on the AVR the reference of its assembly)
        void amend_c(Force f) {
            const int32_t h = sar32<1>(f.raw);
            mean[newest] = Force{mean[newest].raw - half + h};
            half = h;
        }
#if defined(__AVR__)
        __attribute__((always_inline)) void amend(Force f) {
            ForceHistory* z = this;
            int32_t h, t, m;
            uint8_t n;
            __asm__ volatile(
                "movw %A[h], %A[f]\n\t"  // h = f >> 1
                "movw %C[h], %C[f]\n\t"
                "asr  %D[h]\n\t"
                "ror  %C[h]\n\t"
                "ror  %B[h]\n\t"
                "ror  %A[h]\n\t"
                "ldd  %A[t], Z+%[oh]\n\t"  // t = half; half = h
                "ldd  %B[t], Z+%[oh]+1\n\t"
                "ldd  %C[t], Z+%[oh]+2\n\t"
                "ldd  %D[t], Z+%[oh]+3\n\t"
                "std  Z+%[oh], %A[h]\n\t"
                "std  Z+%[oh]+1, %B[h]\n\t"
                "std  Z+%[oh]+2, %C[h]\n\t"
                "std  Z+%[oh]+3, %D[h]\n\t"
                "ldd  %[n], Z+%[on]\n\t"  // mean[newest] += h - t (wrapping as the C's)
                "lsl  %[n]\n\t"
                "lsl  %[n]\n\t"
                "add  r30, %[n]\n\t"
                "adc  r31, __zero_reg__\n\t"
                "ld   %A[m], Z\n\t"
                "ldd  %B[m], Z+1\n\t"
                "ldd  %C[m], Z+2\n\t"
                "ldd  %D[m], Z+3\n\t"
                "sub  %A[m], %A[t]\n\t"
                "sbc  %B[m], %B[t]\n\t"
                "sbc  %C[m], %C[t]\n\t"
                "sbc  %D[m], %D[t]\n\t"
                "add  %A[m], %A[h]\n\t"
                "adc  %B[m], %B[h]\n\t"
                "adc  %C[m], %C[h]\n\t"
                "adc  %D[m], %D[h]\n\t"
                "st   Z, %A[m]\n\t"
                "std  Z+1, %B[m]\n\t"
                "std  Z+2, %C[m]\n\t"
                "std  Z+3, %D[m]"
                : "+z"(z), [h] "=&r"(h), [t] "=&r"(t), [m] "=&r"(m), [n] "=&r"(n)
                : [f] "r"(f.raw), [on] "n"(offsetof(ForceHistory, newest)), [oh] "n"(offsetof(ForceHistory, half))
                : "memory");
        }
#else
        void amend(Force f) { amend_c(f); }
#endif
    };

private:
    const gen::Params* p_;
    const Tables* t_;
    ControllerKind kind_;
    uint8_t started_;
    uint8_t axes_;
    // (delay_ and the force rings ahead of the estimators: within reach of the AVR's 6-bit
    // load/store displacements)
    uint8_t delay_ = 0;
    ForceHistory u_[kAxes];
    AxisEstimator est_[kAxes];
    AxisControl ctl_[kAxes];
    MotorState motors_[kMotors];
#if defined(__AVR__)
    // estimate() by hand (estimator_avr.cpp), called with its own register conventions.
    WRIST_TIMED __attribute__((naked, used)) static void est_tick(EstAsm*);
#endif
};

#if defined(__AVR__)
// est_tick: this in r25:r24, &in in r23:r22 (both kept), the flags back in r18; it clobbers r0,
// r4..r21, r26, r27, r30, r31 (r1 back at 0).
inline uint8_t Controller::estimate(const TickInput& in) {
    register Controller* c asm("r24") = this;
    register const TickInput* i asm("r22") = &in;
    register uint8_t f asm("r18");
    __asm__ volatile("call %x[e]"
                     : "=r"(f)
                     : "r"(c), "r"(i), [e] "i"(&est_tick)
                     : "r0", "r4", "r5", "r6", "r7", "r8", "r9", "r10", "r11", "r12", "r13", "r14", "r15", "r16",
                       "r17", "r19", "r20", "r21", "r26", "r27", "r30", "r31", "memory");
    return f;
}
#else
inline uint8_t Controller::estimate(const TickInput& in) { return estimate_c(in); }
#endif

namespace detail {

// est_predict with the force delivered during the last tick, h.at(d) (d <= Controller::kMaxDelay),
// and the model force `model`. On the AVR the history's slot is read in the call's assembly, into
// the registers est_predict takes it in (avr-gcc's code for at() reloads the ring's pointer and
// multiplies its index).
__attribute__((always_inline)) inline void est_predict_from(AxisEstimator& e, const gen::Params& p,
                                                            const Controller::ForceHistory& h, uint8_t d,
                                                            Force model) {
#if defined(__AVR__)
    static_assert(offsetof(Controller::ForceHistory, mean) == 0 && offsetof(Controller::ForceHistory, newest) == 20 &&
                      Controller::ForceHistory::kSize == 4 && sizeof(Force) == 4,
                  "the ring's offsets below");
    const Controller::ForceHistory* z = &h;
    const gen::Params* x = &p;
    register int32_t m asm("r10") = model.raw;
    __asm__ volatile(
        "ldd  r24, Z+20\n\t"  // Z += 4 ((newest + d) & 3): the slot's mean into r21..r18
        "add  r24, %[d]\n\t"
        "andi r24, 3\n\t"
        "lsl  r24\n\t"
        "lsl  r24\n\t"
        "add  r30, r24\n\t"
        "adc  r31, __zero_reg__\n\t"
        "ld   r18, Z\n\t"
        "ldd  r19, Z+1\n\t"
        "ldd  r20, Z+2\n\t"
        "ldd  r21, Z+3\n\t"
        "movw r30, %[e]\n\t"
        "call %x[f]"
        : "+z"(z), "+x"(x)
        : [e] "r"(&e), [d] "r"(d), [f] "i"(static_cast<void (*)(EstAsm*)>(&est_predict)), "r"(m)
        : "r0", "r14", "r15", "r16", "r17", "r18", "r19", "r20", "r21", "r22", "r23", "r24", "r25", "memory");
#else
    est_predict(e, p, h.at(d), model);
#endif
}


// The tick's step (4) on a tick with a limited motor: each axis's commanded force force[a] less
// its shortfalls' (su, sf: act_shortfalls; act_delivered's values), amended into its ring h[a] when
// it may have changed (axis 1 only if both). h[a]'s last push must be force[a]: an amend by an
// unchanged force then leaves the ring as it is. (deliver2_c: the portable C++, the host's deliver2
// and on the AVR the reference of its assembly, tests/test_avr_glue.py.)
__attribute__((always_inline)) inline void deliver2_c(const gen::Params& p, int16_t su, int16_t sf,
                                                      const Force force[2], Controller::ForceHistory h[2],
                                                      bool both) {
    Force u0 = force[0];
    if (less_steps_c(u0, su, p.act_cos_per_step.raw, p.force_max.raw)) h[0].amend_c(u0);
    if (both) {
        Force u1 = force[1];
        if (less_steps_c(u1, sf, p.act_cos_per_step.raw, p.force_max.raw)) h[1].amend_c(u1);
    }
}
#if defined(__AVR__)
// One axis of deliver2: u = the force by X+, less s's force (less_steps_c: s << 3 times cos_step,
// subtracted saturating), clipped to [sat_neg32(f), f] (f = fmax; for fmax >= 0 by u's sign, as
// the limiter's speed clip); the T flag set where u may have changed, then its amend into the ring
// at Z + O (as amend: half = u >> 1, mean[newest] += that less the former half). R: Z restored
// after (for the next axis). Labels 1..9.
#define WRIST_DELIVER_AXIS(S, O, R)                                                            \
    "ld   %A[u], X+\n\t"                                                                       \
    "ld   %B[u], X+\n\t"                                                                       \
    "ld   %C[u], X+\n\t"                                                                       \
    "ld   %D[u], X+\n\t"                                                                       \
    "clt\n\t"                                                                                  \
    "cp   %A[" S "], __zero_reg__\n\t"                                                         \
    "cpc  %B[" S "], __zero_reg__\n\t"                                                         \
    "breq 3f\n\t"  /* no shortfall: u - 0 is u, the clip only */                               \
    "lsl  %A[" S "]\n\t"  /* s <<= 3 (16 bits: |s| <= 4094) */                                 \
    "rol  %B[" S "]\n\t"                                                                       \
    "lsl  %A[" S "]\n\t"                                                                       \
    "rol  %B[" S "]\n\t"                                                                       \
    "lsl  %A[" S "]\n\t"                                                                       \
    "rol  %B[" S "]\n\t"                                                                       \
    "lds  %A[k], %[g]\n\t"  /* t = s cos_step (signed 16 x 16, n the carries' zero) */         \
    "lds  %B[k], %[g]+1\n\t"                                                                   \
    "clr  %[n]\n\t"                                                                            \
    "mul  %A[" S "], %A[k]\n\t"                                                                \
    "movw %A[t], r0\n\t"                                                                       \
    "mul  %B[" S "], %B[k]\n\t"                                                                \
    "movw %C[t], r0\n\t"                                                                       \
    "mul  %B[" S "], %A[k]\n\t"                                                                \
    "add  %B[t], r0\n\t"                                                                       \
    "adc  %C[t], r1\n\t"                                                                       \
    "adc  %D[t], %[n]\n\t"                                                                     \
    "mul  %A[" S "], %B[k]\n\t"                                                                \
    "add  %B[t], r0\n\t"                                                                       \
    "adc  %C[t], r1\n\t"                                                                       \
    "adc  %D[t], %[n]\n\t"                                                                     \
    "clr  r1\n\t"                                                                              \
    "sbrs %B[" S "], 7\n\t"                                                                    \
    "rjmp 1f\n\t"                                                                              \
    "sub  %C[t], %A[k]\n\t"                                                                    \
    "sbc  %D[t], %B[k]\n"                                                                      \
    "1:\n\t"                                                                                   \
    "sbrs %B[k], 7\n\t"                                                                        \
    "rjmp 2f\n\t"                                                                              \
    "sub  %C[t], %A[" S "]\n\t"                                                                \
    "sbc  %D[t], %B[" S "]\n"                                                                  \
    "2:\n\t"                                                                                   \
    "sub  %A[u], %A[t]\n\t"  /* u = sat(u - t) */                                              \
    "sbc  %B[u], %B[t]\n\t"                                                                    \
    "sbc  %C[u], %C[t]\n\t"                                                                    \
    "sbc  %D[u], %D[t]\n\t"                                                                    \
    "brvc 4f\n\t"                                                                              \
    "bst  %D[u], 7\n\t"                                                                        \
    "clr  %A[u]\n\t"                                                                           \
    "clr  %B[u]\n\t"                                                                           \
    "clr  %C[u]\n\t"                                                                           \
    "clr  %D[u]\n\t"                                                                           \
    "brtc 1f\n\t"                                                                              \
    "com  %A[u]\n\t"                                                                           \
    "com  %B[u]\n\t"                                                                           \
    "com  %C[u]\n\t"                                                                           \
    "com  %D[u]\n\t"                                                                           \
    "lsr  %D[u]\n\t"                                                                           \
    "rjmp 4f\n"                                                                                \
    "1:\n\t"                                                                                   \
    "sec\n\t"                                                                                  \
    "ror  %D[u]\n"                                                                             \
    "4:\n\t"                                                                                   \
    "set\n"                                                                                    \
    "3:\n\t"  /* the clip (f = fmax) */                                                         \
    "sbrc %D[f], 7\n\t"                                                                        \
    "rjmp 6f\n\t"                                                                              \
    "sbrc %D[u], 7\n\t"                                                                        \
    "rjmp 5f\n\t"                                                                              \
    "cp   %A[f], %A[u]\n\t"  /* u >= 0 (>= -fmax): u > fmax -> fmax */                         \
    "cpc  %B[f], %B[u]\n\t"                                                                    \
    "cpc  %C[f], %C[u]\n\t"                                                                    \
    "cpc  %D[f], %D[u]\n\t"                                                                    \
    "brge 8f\n\t"                                                                              \
    "movw %A[u], %A[f]\n\t"                                                                    \
    "movw %C[u], %C[f]\n\t"                                                                    \
    "rjmp 7f\n"                                                                                \
    "5:\n\t"  /* u < 0 (<= fmax): u + fmax < 0 -> u - (u + fmax) = -fmax (no overflow) */     \
    "movw %A[t], %A[f]\n\t"                                                                    \
    "movw %C[t], %C[f]\n\t"                                                                    \
    "add  %A[t], %A[u]\n\t"                                                                    \
    "adc  %B[t], %B[u]\n\t"                                                                    \
    "adc  %C[t], %C[u]\n\t"                                                                    \
    "adc  %D[t], %D[u]\n\t"                                                                    \
    "brpl 8f\n\t"                                                                              \
    "sub  %A[u], %A[t]\n\t"                                                                    \
    "sbc  %B[u], %B[t]\n\t"                                                                    \
    "sbc  %C[u], %C[t]\n\t"                                                                    \
    "sbc  %D[u], %D[t]\n\t"                                                                    \
    "rjmp 7f\n"                                                                                \
    "6:\n\t"  /* fmax < 0: lo = sat_neg32(fmax) > fmax, so u < lo ? lo : fmax */               \
    "movw %A[t], %A[f]\n\t"                                                                    \
    "movw %C[t], %C[f]\n\t"                                                                    \
    "com  %D[t]\n\t"                                                                           \
    "com  %C[t]\n\t"                                                                           \
    "com  %B[t]\n\t"                                                                           \
    "neg  %A[t]\n\t"                                                                           \
    "sbci %B[t], 0xFF\n\t"                                                                     \
    "sbci %C[t], 0xFF\n\t"                                                                     \
    "sbci %D[t], 0xFF\n\t"                                                                     \
    "brvc 1f\n\t"  /* (-INT32_MIN: INT32_MAX) */                                               \
    "com  %A[t]\n\t"                                                                           \
    "com  %B[t]\n\t"                                                                           \
    "com  %C[t]\n\t"                                                                           \
    "com  %D[t]\n"                                                                             \
    "1:\n\t"                                                                                   \
    "cp   %A[u], %A[t]\n\t"                                                                    \
    "cpc  %B[u], %B[t]\n\t"                                                                    \
    "cpc  %C[u], %C[t]\n\t"                                                                    \
    "cpc  %D[u], %D[t]\n\t"                                                                    \
    "movw %A[u], %A[f]\n\t"  /* (movw leaves the flags) */                                     \
    "movw %C[u], %C[f]\n\t"                                                                    \
    "brge 7f\n\t"                                                                              \
    "movw %A[u], %A[t]\n\t"                                                                    \
    "movw %C[u], %C[t]\n"                                                                      \
    "7:\n\t"                                                                                   \
    "set\n"                                                                                    \
    "8:\n\t"                                                                                   \
    "brtc 9f\n\t"                                                                              \
    "asr  %D[u]\n\t"  /* the amend: u = h = u >> 1; t = half; half = h */                      \
    "ror  %C[u]\n\t"                                                                           \
    "ror  %B[u]\n\t"                                                                           \
    "ror  %A[u]\n\t"                                                                           \
    "ldd  %A[t], Z+" O "+16\n\t"                                                               \
    "ldd  %B[t], Z+" O "+17\n\t"                                                               \
    "ldd  %C[t], Z+" O "+18\n\t"                                                               \
    "ldd  %D[t], Z+" O "+19\n\t"                                                               \
    "std  Z+" O "+16, %A[u]\n\t"                                                               \
    "std  Z+" O "+17, %B[u]\n\t"                                                               \
    "std  Z+" O "+18, %C[u]\n\t"                                                               \
    "std  Z+" O "+19, %D[u]\n\t"                                                               \
    "sub  %A[u], %A[t]\n\t"  /* u = h - half; mean[newest] += u (wrapping as the C's) */        \
    "sbc  %B[u], %B[t]\n\t"                                                                    \
    "sbc  %C[u], %C[t]\n\t"                                                                    \
    "sbc  %D[u], %D[t]\n\t"                                                                    \
    "ldd  %[n], Z+" O "+20\n\t"                                                                \
    "lsl  %[n]\n\t"                                                                            \
    "lsl  %[n]\n\t"                                                                            \
    "add  r30, %[n]\n\t"                                                                       \
    "adc  r31, __zero_reg__\n\t"                                                               \
    "ldd  %A[t], Z+" O "\n\t"                                                                  \
    "ldd  %B[t], Z+" O "+1\n\t"                                                                \
    "ldd  %C[t], Z+" O "+2\n\t"                                                                \
    "ldd  %D[t], Z+" O "+3\n\t"                                                                \
    "add  %A[t], %A[u]\n\t"                                                                    \
    "adc  %B[t], %B[u]\n\t"                                                                    \
    "adc  %C[t], %C[u]\n\t"                                                                    \
    "adc  %D[t], %D[u]\n\t"                                                                    \
    "std  Z+" O ", %A[t]\n\t"                                                                  \
    "std  Z+" O "+1, %B[t]\n\t"                                                                \
    "std  Z+" O "+2, %C[t]\n\t"                                                                \
    "std  Z+" O "+3, %D[t]\n\t"                                                                \
    ".if " R "\n\t"                                                                            \
    "sub  r30, %[n]\n\t"                                                                       \
    "sbc  r31, __zero_reg__\n\t"                                                               \
    ".endif\n"                                                                                 \
    "9:\n\t"

// Both axes in one block: the forces read by X+ (axis 1's after axis 0's), the rings by Z with
// displacements; its constants (cos_step, fmax) by address from detail::g_act_deliver, derived
// with the limiter's from the same params by the act_steps call before (act_steps_kept), so p is
// not read. (avr-gcc's code for act_delivered's two calls and amends reloaded the forces, the
// params' pointer and the rings' from the frame and negated fmax twice.)
__attribute__((always_inline)) inline void deliver2(const gen::Params& p, int16_t su, int16_t sf, const Force force[2],
                                                    Controller::ForceHistory h[2], bool both) {
    static_assert(sizeof(Controller::ForceHistory) == 21 && offsetof(Controller::ForceHistory, half) == 16 &&
                      offsetof(Controller::ForceHistory, newest) == 20 && Controller::ForceHistory::kSize == 4,
                  "the rings' offsets below (h[1] at Z + 21)");
    static_assert(offsetof(DeliverConsts, cos_step) == 0 && offsetof(DeliverConsts, fmax) == 2,
                  "the constants' offsets below");
    (void)p;
    const Force* x = force;
    Controller::ForceHistory* z = h;
    int32_t u, t, f;
    int16_t k;
    uint8_t n;
    __asm__ volatile(
        "lds  %A[f], %[g]+2\n\t"  // f = fmax, for both axes
        "lds  %B[f], %[g]+3\n\t"
        "lds  %C[f], %[g]+4\n\t"
        "lds  %D[f], %[g]+5\n\t"
        WRIST_DELIVER_AXIS("su", "0", "1")
        "tst  %[both]\n\t"
        "brne 0f\n\t"
        "rjmp 10f\n"
        "0:\n\t"
        WRIST_DELIVER_AXIS("sf", "21", "0")
        "10:"
        : [u] "=&r"(u), [t] "=&d"(t), [f] "=&r"(f), [k] "=&r"(k), [n] "=&r"(n), [su] "+r"(su), [sf] "+r"(sf),
          "+x"(x), "+z"(z)
        : [both] "r"(static_cast<uint8_t>(both)), [g] "i"(&g_act_deliver)
        : "r0", "memory");
}
#undef WRIST_DELIVER_AXIS
#else
inline void deliver2(const gen::Params& p, int16_t su, int16_t sf, const Force force[2], Controller::ForceHistory h[2],
                     bool both) {
    deliver2_c(p, su, sf, force, h, both);
}
#endif

}  // namespace detail

}  // namespace wrist
