// The estimator's prediction and correction by hand on the AVR: the same values as estimator.h's
// C++ (est_predict_c, est_correct_c; tests/test_avr_estimator.py checks them bit for bit), in
// about 60 % of the cycles of the compiler's code out of line (530 + 430 -> 332 + 273), with no
// register saves: the inline callers in estimator.h name what each clobbers, and the tick saves
// those registers once in its prologue anyway. The same steps and products: mulh16 and
// mulf_raw as byte products with the sign corrections after, the 16 x 16 ones with the hardware's
// signed multiplies, each rounding shift's last bit added back through the carry. The assembly
// reads states and parameters at fixed offsets: static_asserts stop the build when they move.
// The host build has only the C++.
#if defined(__AVR__)
#include <stddef.h>

#include "controller.h"
#include "estimator.h"

namespace wrist {

static_assert(offsetof(AxisEstimator, theta) == 0 && offsetof(AxisEstimator, omega) == 4 &&
                  offsetof(AxisEstimator, bias) == 8 && offsetof(AxisEstimator, corr) == 12 &&
                  offsetof(AxisEstimator, head) == 16 && offsetof(AxisEstimator, hist) == 17 && kHistory == 64,
              "the estimator's offsets in the assembly");
static_assert(offsetof(gen::Params, est_dt_m) == 0 && offsetof(gen::Params, spare_2) == 2 &&
                  offsetof(gen::Params, spare_4) == 4 && offsetof(gen::Params, est_dt) == 6 &&
                  offsetof(gen::Params, est_l1) == 8 && offsetof(gen::Params, est_l2) == 10 &&
                  offsetof(gen::Params, est_l3) == 12 && offsetof(gen::Params, force_max) == 14,
              "the parameters' offsets in the assembly");

// The unsigned product X K (X in X3..X0, K in K1:K0) divided by 2^16, floored, into R3..R0
// (R0, R2 even: movw); T scratch, Z a zero register. mulh16 adds the sign corrections.
#define WRIST_EST_MULH_U(X0, X1, X2, X3, K0, K1, R0, R1, R2, R3, T, Z) \
    "mul  " X0 ", " K0 "\n\t"                                                  \
    "mov  " T ", r1\n\t"                                                       \
    "mul  " X1 ", " K1 "\n\t"                                                  \
    "movw " R0 ", r0\n\t"                                                      \
    "mul  " X3 ", " K1 "\n\t"                                                  \
    "movw " R2 ", r0\n\t"                                                      \
    "mul  " X1 ", " K0 "\n\t"                                                  \
    "add  " T ", r0\n\t"                                                       \
    "adc  " R0 ", r1\n\t"                                                      \
    "adc  " R1 ", " Z "\n\t"                                                   \
    "adc  " R2 ", " Z "\n\t"                                                   \
    "adc  " R3 ", " Z "\n\t"                                                   \
    "mul  " X0 ", " K1 "\n\t"                                                  \
    "add  " T ", r0\n\t"                                                       \
    "adc  " R0 ", r1\n\t"                                                      \
    "adc  " R1 ", " Z "\n\t"                                                   \
    "adc  " R2 ", " Z "\n\t"                                                   \
    "adc  " R3 ", " Z "\n\t"                                                   \
    "mul  " X2 ", " K0 "\n\t"                                                  \
    "add  " R0 ", r0\n\t"                                                      \
    "adc  " R1 ", r1\n\t"                                                      \
    "adc  " R2 ", " Z "\n\t"                                                   \
    "adc  " R3 ", " Z "\n\t"                                                   \
    "mul  " X2 ", " K1 "\n\t"                                                  \
    "add  " R1 ", r0\n\t"                                                      \
    "adc  " R2 ", r1\n\t"                                                      \
    "adc  " R3 ", " Z "\n\t"                                                   \
    "mul  " X3 ", " K0 "\n\t"                                                  \
    "add  " R1 ", r0\n\t"                                                      \
    "adc  " R2 ", r1\n\t"                                                      \
    "adc  " R3 ", " Z "\n\t"
// mulh16's sign corrections: x k = X K - 2^16 [k < 0] X - 2^32 [x < 0] K (mod 2^48)
#define WRIST_EST_MULH_KSIGN(X0, X1, X2, X3, K1, R0, R1, R2, R3) \
    "sbrs " K1 ", 7\n\t"                                             \
    "rjmp 1f\n\t"                                                    \
    "sub  " R0 ", " X0 "\n\t"                                        \
    "sbc  " R1 ", " X1 "\n\t"                                        \
    "sbc  " R2 ", " X2 "\n\t"                                        \
    "sbc  " R3 ", " X3 "\n"                                          \
    "1:\n\t"
#define WRIST_EST_MULH_XSIGN(X3, K0, K1, R2, R3) \
    "sbrs " X3 ", 7\n\t"                             \
    "rjmp 2f\n\t"                                    \
    "sub  " R2 ", " K0 "\n\t"                        \
    "sbc  " R3 ", " K1 "\n"                          \
    "2:\n\t"
// r17..r14 = rshr32<SH>(mulh16(x, k)) for x in r21..r18, k in r23:r22 (the prediction's
// mulf_raw products: the arithmetic shift's last bit out rounds); scratch r24, r25 zero
#define WRIST_EST_MULF_RSHR(SH)                                                                      \
    WRIST_EST_MULH_U("r18", "r19", "r20", "r21", "r22", "r23", "r14", "r15", "r16", "r17", "r24", "r25") \
    WRIST_EST_MULH_KSIGN("r18", "r19", "r20", "r21", "r23", "r14", "r15", "r16", "r17")               \
    WRIST_EST_MULH_XSIGN("r21", "r22", "r23", "r16", "r17")                                           \
    ".rept " SH "\n\t"                                                                              \
    "asr  r17\n\t"                                                                                  \
    "ror  r16\n\t"                                                                                  \
    "ror  r15\n\t"                                                                                  \
    "ror  r14\n\t"                                                                                  \
    ".endr\n\t"                                                                                     \
    "adc  r14, r25\n\t"                                                                             \
    "adc  r15, r25\n\t"                                                                             \
    "adc  r16, r25\n\t"                                                                             \
    "adc  r17, r25\n\t"
// P3..P0 = a b, signed 16 x 16 (A1, B1 signed; all four in r16..r23; P0, P2 even), Z zero:
// the high x low products signed (mulsu: C = the sign), sign-extended by the sbc before each add.
#define WRIST_EST_MULS16(A0, A1, B0, B1, P0, P1, P2, P3, Z) \
    "muls  " A1 ", " B1 "\n\t"                                  \
    "movw  " P2 ", r0\n\t"                                      \
    "mul   " A0 ", " B0 "\n\t"                                  \
    "movw  " P0 ", r0\n\t"                                      \
    "mulsu " A1 ", " B0 "\n\t"                                  \
    "sbc   " P3 ", " Z "\n\t"                                   \
    "add   " P1 ", r0\n\t"                                      \
    "adc   " P2 ", r1\n\t"                                      \
    "adc   " P3 ", " Z "\n\t"                                   \
    "mulsu " B1 ", " A0 "\n\t"                                  \
    "sbc   " P3 ", " Z "\n\t"                                   \
    "add   " P1 ", r0\n\t"                                      \
    "adc   " P2 ", r1\n\t"                                      \
    "adc   " P3 ", " Z "\n\t"
// After a 32-bit add or subtract into A..D: on overflow (V) the saturated value, whose sign is
// the opposite of the wrapped result's (sat_add32, sat_sub32). Uses the T flag.
#define WRIST_EST_SAT(A, B, C, D) \
    "brvc 1f\n\t"                 \
    "bst  " D ", 7\n\t"           \
    "clr  " A "\n\t"              \
    "clr  " B "\n\t"              \
    "clr  " C "\n\t"              \
    "clr  " D "\n\t"              \
    "brtc 2f\n\t"                 \
    "com  " A "\n\t"              \
    "com  " B "\n\t"              \
    "com  " C "\n\t"              \
    "com  " D "\n\t"              \
    "lsr  " D "\n\t"              \
    "rjmp 1f\n"                   \
    "2:\n\t"                      \
    "sec\n\t"                     \
    "ror  " D "\n"                \
    "1:\n\t"
// H1:H0 (in r16..r31) = hi16_round of the value whose bytes 3, 2, 1 are H1, H0, B: +1 when B's
// top bit is set, unless that overflows (0x7FFF stays).
#define WRIST_EST_HI16_ROUND(B, H0, H1) \
    "sbrs " B ", 7\n\t"                 \
    "rjmp 3f\n\t"                       \
    "subi " H0 ", 0xFF\n\t"             \
    "sbci " H1 ", 0xFF\n\t"             \
    "brvc 3f\n\t"                       \
    "subi " H0 ", 0x01\n\t"             \
    "sbci " H1 ", 0x00\n"               \
    "3:\n\t"

// est_predict's steps (below; also in Controller::est_tick), up to its return: r1 left nonzero.
// The model force in r13..r10 (kept).
#define WRIST_EST_PREDICT_BODY                                                                      \
    "clr  r25\n\t"                                                                                  \
    /* f = sat(u + bias - model) (r21..r18; u + bias within +-2 force_max) */                       \
    "ldd  r22, Z+8\n\t"                                                                             \
    "ldd  r23, Z+9\n\t"                                                                             \
    "add  r18, r22\n\t"                                                                             \
    "adc  r19, r23\n\t"                                                                             \
    "ldd  r22, Z+10\n\t"                                                                            \
    "ldd  r23, Z+11\n\t"                                                                            \
    "adc  r20, r22\n\t"                                                                             \
    "adc  r21, r23\n\t"                                                                             \
    "sub  r18, r10\n\t"                                                                             \
    "sbc  r19, r11\n\t"                                                                             \
    "sbc  r20, r12\n\t"                                                                             \
    "sbc  r21, r13\n\t"                                                                             \
    WRIST_EST_SAT("r18", "r19", "r20", "r21")                                                       \
    /* dw = mulf_raw<19>(f, dt/m) = rshr32<3>(mulh16(f, dt/m)); X past the two spare slots */        \
    "ld   r22, X+\n\t"                                                                              \
    "ld   r23, X+\n\t"                                                                              \
    WRIST_EST_MULF_RSHR("3")                                                                        \
    "adiw r26, 4\n\t"                                                                               \
    /* omega' = sat(omega + dw), stored; wm = omega / 2 + omega' / 2 (r21..r18) */                  \
    "ldd  r18, Z+4\n\t"                                                                             \
    "ldd  r19, Z+5\n\t"                                                                             \
    "ldd  r20, Z+6\n\t"                                                                             \
    "ldd  r21, Z+7\n\t"                                                                             \
    "add  r14, r18\n\t"                                                                             \
    "adc  r15, r19\n\t"                                                                             \
    "adc  r16, r20\n\t"                                                                             \
    "adc  r17, r21\n\t"                                                                             \
    WRIST_EST_SAT("r14", "r15", "r16", "r17")                                                       \
    "std  Z+4, r14\n\t"                                                                             \
    "std  Z+5, r15\n\t"                                                                             \
    "std  Z+6, r16\n\t"                                                                             \
    "std  Z+7, r17\n\t"                                                                             \
    "asr  r21\n\t"                                                                                  \
    "ror  r20\n\t"                                                                                  \
    "ror  r19\n\t"                                                                                  \
    "ror  r18\n\t"                                                                                  \
    "asr  r17\n\t"                                                                                  \
    "ror  r16\n\t"                                                                                  \
    "ror  r15\n\t"                                                                                  \
    "ror  r14\n\t"                                                                                  \
    "add  r18, r14\n\t"                                                                             \
    "adc  r19, r15\n\t"                                                                             \
    "adc  r20, r16\n\t"                                                                             \
    "adc  r21, r17\n\t"                                                                             \
    /* the angle step mulf_raw<20>(wm, dt) = rshr32<4>(mulh16(wm, dt)) (r17..r14) */                \
    "ld   r22, X+\n\t"                                                                              \
    "ld   r23, X\n\t"                                                                               \
    WRIST_EST_MULF_RSHR("4")                                                                        \
    /* theta' = sat(theta + step), stored; the history's new slot: theta' - corr */                 \
    "ldd  r18, Z+0\n\t"                                                                             \
    "ldd  r19, Z+1\n\t"                                                                             \
    "ldd  r20, Z+2\n\t"                                                                             \
    "ldd  r21, Z+3\n\t"                                                                             \
    "add  r14, r18\n\t"                                                                             \
    "adc  r15, r19\n\t"                                                                             \
    "adc  r16, r20\n\t"                                                                             \
    "adc  r17, r21\n\t"                                                                             \
    WRIST_EST_SAT("r14", "r15", "r16", "r17")                                                       \
    "std  Z+0, r14\n\t"                                                                             \
    "std  Z+1, r15\n\t"                                                                             \
    "std  Z+2, r16\n\t"                                                                             \
    "std  Z+3, r17\n\t"                                                                             \
    "ldd  r18, Z+12\n\t"                                                                            \
    "sub  r14, r18\n\t"                                                                             \
    "ldd  r18, Z+13\n\t"                                                                            \
    "sbc  r15, r18\n\t"                                                                             \
    "ldd  r18, Z+14\n\t"                                                                            \
    "sbc  r16, r18\n\t"                                                                             \
    "ldd  r18, Z+15\n\t"                                                                            \
    "sbc  r17, r18\n\t"                                                                             \
    "ldd  r24, Z+16\n\t"                                                                            \
    "inc  r24\n\t"                                                                                  \
    "andi r24, 63\n\t"                                                                              \
    "std  Z+16, r24\n\t"                                                                            \
    "lsl  r24\n\t"                                                                                  \
    "lsl  r24\n\t"                                                                                  \
    "add  r30, r24\n\t"                                                                             \
    "adc  r31, r25\n\t"                                                                             \
    "std  Z+17, r14\n\t"                                                                            \
    "std  Z+18, r15\n\t"                                                                            \
    "std  Z+19, r16\n\t"                                                                            \
    "std  Z+20, r17\n\t"

// Called from est_predict (estimator.h) with Z = &e, X = &p, u_mean in r21..r18, the model force
// in r13..r10; clobbers r0, r14..r27, r30, r31 (r1 back at 0). In the body: X walks dt/m and dt,
// r25 zero, r17..r14 dw, then omega', then the angle step.
WRIST_TIMED __attribute__((naked, used)) void est_predict(EstAsm*) {
    __asm__ volatile(WRIST_EST_PREDICT_BODY
                     "clr  r1\n\t"
                     "ret\n\t");
}

// est_correct's steps (below; also in Controller::est_tick): DONE, the code at its end, ends the
// fine path (the other paths jump back into it); r1 left nonzero.
#define WRIST_EST_CORRECT_BODY(DONE)                                                                     \
    "clr  r17\n\t"                                                                                       \
    "movw r12, r20\n\t"                                                                                  \
    "adiw r26, 8\n\t"                                                                                    \
    /* Z = &hist[a] - 17, a = (head - ticks) & 63 (r22) */                                               \
    "movw r30, r24\n\t"                                                                                  \
    "ldd  r22, Z+16\n\t"                                                                                 \
    "sub  r22, r16\n\t"                                                                                  \
    "andi r22, 63\n\t"                                                                                   \
    "mov  r23, r22\n\t"                                                                                  \
    "lsl  r23\n\t"                                                                                       \
    "lsl  r23\n\t"                                                                                       \
    "add  r30, r23\n\t"                                                                                  \
    "adc  r31, r17\n\t"                                                                                  \
    "ldd  r6, Z+17\n\t"  /* hist[a] (r9..r6) */                                                          \
    "ldd  r7, Z+18\n\t"                                                                                  \
    "ldd  r8, Z+19\n\t"                                                                                  \
    "ldd  r9, Z+20\n\t"                                                                                  \
    "cp   r14, r17\n\t"                                                                                  \
    "cpc  r15, r17\n\t"                                                                                  \
    "brne 5f\n\t"                                                                                        \
    "movw r10, r6\n\t"  /* frac = 0: hist[a] */                                                          \
    "movw r22, r8\n\t"                                                                                   \
    "rjmp 6f\n"                                                                                          \
    "5:\n\t"                                                                                             \
    /* x = hist[a - 1] - hist[a] (r21..r18): slot a - 1 at Z+13, 256 bytes on for a = 0 (slot 63) */     \
    "tst  r22\n\t"                                                                                       \
    "brne 3f\n\t"                                                                                        \
    "inc  r31\n"                                                                                         \
    "3:\n\t"                                                                                             \
    "ldd  r18, Z+13\n\t"                                                                                 \
    "ldd  r19, Z+14\n\t"                                                                                 \
    "ldd  r20, Z+15\n\t"                                                                                 \
    "ldd  r21, Z+16\n\t"                                                                                 \
    "sub  r18, r6\n\t"                                                                                   \
    "sbc  r19, r7\n\t"                                                                                   \
    "sbc  r20, r8\n\t"                                                                                   \
    "sbc  r21, r9\n\t"                                                                                   \
    /* mulf_raw<15>(x, frac) = 2 mulh16(x, frac) (frac >= 0: no correction for its sign; |x */           \
    /* frac / 2^16| < 2^30, the doubling cannot saturate), plus hist[a] (r23, r22, r11, r10) */          \
    WRIST_EST_MULH_U("r18", "r19", "r20", "r21", "r14", "r15", "r10", "r11", "r22", "r23", "r16", "r17") \
    WRIST_EST_MULH_XSIGN("r21", "r14", "r15", "r22", "r23")                                              \
    "lsl  r10\n\t"                                                                                       \
    "rol  r11\n\t"                                                                                       \
    "rol  r22\n\t"                                                                                       \
    "rol  r23\n\t"                                                                                       \
    "add  r10, r6\n\t"                                                                                   \
    "adc  r11, r7\n\t"                                                                                   \
    "adc  r22, r8\n\t"                                                                                   \
    "adc  r23, r9\n"                                                                                     \
    "6:\n\t"  /* + corr (kept in r9..r6): theta_hat(t_c) */                                              \
    "movw r30, r24\n\t"                                                                                  \
    "ldd  r6, Z+12\n\t"                                                                                  \
    "ldd  r7, Z+13\n\t"                                                                                  \
    "ldd  r8, Z+14\n\t"                                                                                  \
    "ldd  r9, Z+15\n\t"                                                                                  \
    "add  r10, r6\n\t"                                                                                   \
    "adc  r11, r7\n\t"                                                                                   \
    "adc  r22, r8\n\t"                                                                                   \
    "adc  r23, r9\n\t"                                                                                   \
    /* d = sat(y - theta_hat) (r21..r18) */                                                              \
    "movw r30, r12\n\t"                                                                                  \
    "ld   r18, Z\n\t"                                                                                    \
    "ldd  r19, Z+1\n\t"                                                                                  \
    "ldd  r20, Z+2\n\t"                                                                                  \
    "ldd  r21, Z+3\n\t"                                                                                  \
    "sub  r18, r10\n\t"                                                                                  \
    "sbc  r19, r11\n\t"                                                                                  \
    "sbc  r20, r22\n\t"                                                                                  \
    "sbc  r21, r23\n\t"                                                                                  \
    WRIST_EST_SAT("r18", "r19", "r20", "r21")                                                            \
    "movw r30, r24\n\t"                                                                                  \
    /* fine: the top half of d + 31 below 62 (unsigned) */                                               \
    "movw r22, r20\n\t"                                                                                  \
    "subi r22, 0xE1\n\t"                                                                                 \
    "sbci r23, 0xFF\n\t"                                                                                 \
    "cpi  r22, 62\n\t"                                                                                   \
    "cpc  r23, r17\n\t"                                                                                  \
    "brlo 7f\n\t"                                                                                        \
    "rjmp 20f\n"                                                                                         \
    "7:\n\t"                                                                                             \
    /* fine: nu = rshr32<6>(d): bits 6..21, bit 5 the rounding carry */                                  \
    "lsl  r18\n\t"                                                                                       \
    "rol  r19\n\t"                                                                                       \
    "rol  r20\n\t"                                                                                       \
    "lsl  r18\n\t"                                                                                       \
    "rol  r19\n\t"                                                                                       \
    "rol  r20\n\t"                                                                                       \
    "lsl  r18\n\t"                                                                                       \
    "adc  r19, r17\n\t"                                                                                  \
    "adc  r20, r17\n\t"                                                                                  \
    /* dth = rshr32<8>(nu l1) (r21, r15, r14, r11): theta, corr */                                       \
    "ld   r22, X+\n\t"                                                                                   \
    "ld   r23, X+\n\t"                                                                                   \
    WRIST_EST_MULS16("r19", "r20", "r22", "r23", "r10", "r11", "r14", "r15", "r17")                      \
    "mov  r21, r15\n\t"                                                                                  \
    "lsl  r21\n\t"                                                                                       \
    "sbc  r21, r21\n\t"                                                                                  \
    "lsl  r10\n\t"                                                                                       \
    "adc  r11, r17\n\t"                                                                                  \
    "adc  r14, r17\n\t"                                                                                  \
    "adc  r15, r17\n\t"                                                                                  \
    "adc  r21, r17\n\t"                                                                                  \
    "ldd  r12, Z+0\n\t"                                                                                  \
    "ldd  r13, Z+1\n\t"                                                                                  \
    "ldd  r16, Z+2\n\t"                                                                                  \
    "ldd  r18, Z+3\n\t"                                                                                  \
    "add  r12, r11\n\t"                                                                                  \
    "adc  r13, r14\n\t"                                                                                  \
    "adc  r16, r15\n\t"                                                                                  \
    "adc  r18, r21\n\t"                                                                                  \
    WRIST_EST_SAT("r12", "r13", "r16", "r18")                                                            \
    "std  Z+0, r12\n\t"                                                                                  \
    "std  Z+1, r13\n\t"                                                                                  \
    "std  Z+2, r16\n\t"                                                                                  \
    "std  Z+3, r18\n\t"                                                                                  \
    "add  r6, r11\n\t"                                                                                   \
    "adc  r7, r14\n\t"                                                                                   \
    "adc  r8, r15\n\t"                                                                                   \
    "adc  r9, r21\n\t"                                                                                   \
    "std  Z+12, r6\n\t"                                                                                  \
    "std  Z+13, r7\n\t"                                                                                  \
    "std  Z+14, r8\n\t"                                                                                  \
    "std  Z+15, r9\n\t"                                                                                  \
    /* omega = sat(omega + rshr32<6>(nu l2)): P and its sign byte r21 shifted left by 2 */               \
    "ld   r22, X+\n\t"                                                                                   \
    "ld   r23, X+\n\t"                                                                                   \
    WRIST_EST_MULS16("r19", "r20", "r22", "r23", "r10", "r11", "r14", "r15", "r17")                      \
    "ldd  r12, Z+4\n\t"                                                                                  \
    "ldd  r13, Z+5\n\t"                                                                                  \
    "ldd  r16, Z+6\n\t"                                                                                  \
    "ldd  r18, Z+7\n\t"                                                                                  \
    "mov  r21, r15\n\t"                                                                                  \
    "lsl  r21\n\t"                                                                                       \
    "sbc  r21, r21\n\t"                                                                                  \
    "lsl  r10\n\t"                                                                                       \
    "rol  r11\n\t"                                                                                       \
    "rol  r14\n\t"                                                                                       \
    "rol  r15\n\t"                                                                                       \
    "rol  r21\n\t"                                                                                       \
    "lsl  r10\n\t"                                                                                       \
    "rol  r11\n\t"                                                                                       \
    "rol  r14\n\t"                                                                                       \
    "rol  r15\n\t"                                                                                       \
    "rol  r21\n\t"                                                                                       \
    "lsl  r10\n\t"                                                                                       \
    "adc  r12, r11\n\t"                                                                                  \
    "adc  r13, r14\n\t"                                                                                  \
    "adc  r16, r15\n\t"                                                                                  \
    "adc  r18, r21\n\t"                                                                                  \
    WRIST_EST_SAT("r12", "r13", "r16", "r18")                                                            \
    "std  Z+4, r12\n\t"                                                                                  \
    "std  Z+5, r13\n\t"                                                                                  \
    "std  Z+6, r16\n\t"                                                                                  \
    "std  Z+7, r18\n\t"                                                                                  \
    /* bias = sat(bias + rshr32<8>(nu l3)) (r18, r16, r13, r12), then the clamp */                       \
    "ld   r22, X+\n\t"                                                                                   \
    "ld   r23, X+\n\t"                                                                                   \
    WRIST_EST_MULS16("r19", "r20", "r22", "r23", "r10", "r11", "r14", "r15", "r17")                      \
    "ldd  r12, Z+8\n\t"                                                                                  \
    "ldd  r13, Z+9\n\t"                                                                                  \
    "ldd  r16, Z+10\n\t"                                                                                 \
    "ldd  r18, Z+11\n\t"                                                                                 \
    "mov  r21, r15\n\t"                                                                                  \
    "lsl  r21\n\t"                                                                                       \
    "sbc  r21, r21\n\t"                                                                                  \
    "lsl  r10\n\t"                                                                                       \
    "adc  r12, r11\n\t"                                                                                  \
    "adc  r13, r14\n\t"                                                                                  \
    "adc  r16, r15\n\t"                                                                                  \
    "adc  r18, r21\n\t"                                                                                  \
    WRIST_EST_SAT("r12", "r13", "r16", "r18")                                                            \
    /* clamp to +-force_max (>= 0: a bias below -force_max is negative, one above it positive) */        \
    "30:\n\t"                                                                                            \
    "ld   r10, X+\n\t"                                                                                   \
    "ld   r11, X+\n\t"                                                                                   \
    "ld   r14, X+\n\t"                                                                                   \
    "ld   r15, X\n\t"                                                                                    \
    "sbrc r15, 7\n\t"                                                                                    \
    "rjmp 31f\n\t"                                                                                       \
    "sbrc r18, 7\n\t"                                                                                    \
    "rjmp 8f\n\t"                                                                                        \
    "cp   r10, r12\n\t"  /* bias >= 0: force_max < bias -> force_max */                                  \
    "cpc  r11, r13\n\t"                                                                                  \
    "cpc  r14, r16\n\t"                                                                                  \
    "cpc  r15, r18\n\t"                                                                                  \
    "brge 9f\n\t"                                                                                        \
    "movw r12, r10\n\t"                                                                                  \
    "mov  r16, r14\n\t"                                                                                  \
    "mov  r18, r15\n\t"                                                                                  \
    "rjmp 9f\n"                                                                                          \
    "8:\n\t"  /* bias < 0: bias + force_max < 0 -> bias - (bias + force_max) = -force_max */             \
    "add  r10, r12\n\t"                                                                                  \
    "adc  r11, r13\n\t"                                                                                  \
    "adc  r14, r16\n\t"                                                                                  \
    "adc  r15, r18\n\t"                                                                                  \
    "brpl 9f\n\t"                                                                                        \
    "sub  r12, r10\n\t"                                                                                  \
    "sbc  r13, r11\n\t"                                                                                  \
    "sbc  r16, r14\n\t"                                                                                  \
    "sbc  r18, r15\n"                                                                                    \
    "9:\n\t"                                                                                             \
    "std  Z+8, r12\n\t"                                                                                  \
    "std  Z+9, r13\n\t"                                                                                  \
    "std  Z+10, r16\n\t"                                                                                 \
    "std  Z+11, r18\n\t"                                                                                 \
    DONE                                                                                                 \
    /* force_max < 0: lo = sat_neg32(force_max) > hi = force_max, so bias < lo ? lo : hi */              \
    "31:\n\t"                                                                                            \
    "clr  r19\n\t"                                                                                       \
    "clr  r20\n\t"                                                                                       \
    "clr  r21\n\t"                                                                                       \
    "clr  r22\n\t"                                                                                       \
    "sub  r19, r10\n\t"                                                                                  \
    "sbc  r20, r11\n\t"                                                                                  \
    "sbc  r21, r14\n\t"                                                                                  \
    "sbc  r22, r15\n\t"                                                                                  \
    "brvc 32f\n\t"                                                                                       \
    "ldi  r19, 0xFF\n\t"                                                                                 \
    "ldi  r20, 0xFF\n\t"                                                                                 \
    "ldi  r21, 0xFF\n\t"                                                                                 \
    "ldi  r22, 0x7F\n"                                                                                   \
    "32:\n\t"                                                                                            \
    "cp   r12, r19\n\t"                                                                                  \
    "cpc  r13, r20\n\t"                                                                                  \
    "cpc  r16, r21\n\t"                                                                                  \
    "cpc  r18, r22\n\t"                                                                                  \
    "brge 33f\n\t"                                                                                       \
    "mov  r12, r19\n\t"                                                                                  \
    "mov  r13, r20\n\t"                                                                                  \
    "mov  r16, r21\n\t"                                                                                  \
    "mov  r18, r22\n\t"                                                                                  \
    "rjmp 9b\n"                                                                                          \
    "33:\n\t"                                                                                            \
    "movw r12, r10\n\t"                                                                                  \
    "mov  r16, r14\n\t"                                                                                  \
    "mov  r18, r15\n\t"                                                                                  \
    "rjmp 9b\n"                                                                                          \
    /* coarse: nu = clamp(rshr32<14>(d), int16): bytes 3, 2 and the sign byte r18 shifted */             \
    /* left by 2 with the top of byte 1, its next bit the rounding carry */                              \
    "20:\n\t"                                                                                            \
    "mov  r18, r21\n\t"                                                                                  \
    "lsl  r18\n\t"                                                                                       \
    "sbc  r18, r18\n\t"                                                                                  \
    "lsl  r19\n\t"                                                                                       \
    "rol  r20\n\t"                                                                                       \
    "rol  r21\n\t"                                                                                       \
    "rol  r18\n\t"                                                                                       \
    "lsl  r19\n\t"                                                                                       \
    "rol  r20\n\t"                                                                                       \
    "rol  r21\n\t"                                                                                       \
    "rol  r18\n\t"                                                                                       \
    "lsl  r19\n\t"                                                                                       \
    "adc  r20, r17\n\t"                                                                                  \
    "adc  r21, r17\n\t"                                                                                  \
    "adc  r18, r17\n\t"                                                                                  \
    "mov  r22, r21\n\t"                                                                                  \
    "lsl  r22\n\t"                                                                                       \
    "sbc  r22, r22\n\t"                                                                                  \
    "cp   r22, r18\n\t"                                                                                  \
    "breq 21f\n\t"                                                                                       \
    "ldi  r20, 0xFF\n\t"                                                                                 \
    "ldi  r21, 0x7F\n\t"                                                                                 \
    "sbrs r18, 7\n\t"                                                                                    \
    "rjmp 21f\n\t"                                                                                       \
    "ldi  r20, 0x00\n\t"                                                                                 \
    "ldi  r21, 0x80\n"                                                                                   \
    "21:\n\t"                                                                                            \
    "mov  r19, r20\n\t"                                                                                  \
    "mov  r20, r21\n\t"                                                                                  \
    /* dth = nu l1: theta, corr */                                                                       \
    "ld   r22, X+\n\t"                                                                                   \
    "ld   r23, X+\n\t"                                                                                   \
    WRIST_EST_MULS16("r19", "r20", "r22", "r23", "r10", "r11", "r14", "r15", "r17")                      \
    "ldd  r12, Z+0\n\t"                                                                                  \
    "ldd  r13, Z+1\n\t"                                                                                  \
    "ldd  r16, Z+2\n\t"                                                                                  \
    "ldd  r18, Z+3\n\t"                                                                                  \
    "add  r12, r10\n\t"                                                                                  \
    "adc  r13, r11\n\t"                                                                                  \
    "adc  r16, r14\n\t"                                                                                  \
    "adc  r18, r15\n\t"                                                                                  \
    WRIST_EST_SAT("r12", "r13", "r16", "r18")                                                            \
    "std  Z+0, r12\n\t"                                                                                  \
    "std  Z+1, r13\n\t"                                                                                  \
    "std  Z+2, r16\n\t"                                                                                  \
    "std  Z+3, r18\n\t"                                                                                  \
    "add  r6, r10\n\t"                                                                                   \
    "adc  r7, r11\n\t"                                                                                   \
    "adc  r8, r14\n\t"                                                                                   \
    "adc  r9, r15\n\t"                                                                                   \
    "std  Z+12, r6\n\t"                                                                                  \
    "std  Z+13, r7\n\t"                                                                                  \
    "std  Z+14, r8\n\t"                                                                                  \
    "std  Z+15, r9\n\t"                                                                                  \
    /* omega = sat(omega + sat_shl32<2>(nu l2)); on an overflow of either shift the carry */             \
    /* is the product's sign */                                                                          \
    "ld   r22, X+\n\t"                                                                                   \
    "ld   r23, X+\n\t"                                                                                   \
    WRIST_EST_MULS16("r19", "r20", "r22", "r23", "r10", "r11", "r14", "r15", "r17")                      \
    "lsl  r10\n\t"                                                                                       \
    "rol  r11\n\t"                                                                                       \
    "rol  r14\n\t"                                                                                       \
    "rol  r15\n\t"                                                                                       \
    "brvs 22f\n\t"                                                                                       \
    "lsl  r10\n\t"                                                                                       \
    "rol  r11\n\t"                                                                                       \
    "rol  r14\n\t"                                                                                       \
    "rol  r15\n\t"                                                                                       \
    "brvc 23f\n"                                                                                         \
    "22:\n\t"                                                                                            \
    "sbc  r16, r16\n\t"                                                                                  \
    "com  r16\n\t"                                                                                       \
    "mov  r10, r16\n\t"                                                                                  \
    "mov  r11, r16\n\t"                                                                                  \
    "mov  r14, r16\n\t"                                                                                  \
    "mov  r15, r16\n\t"                                                                                  \
    "ldi  r21, 0x80\n\t"                                                                                 \
    "eor  r15, r21\n"                                                                                    \
    "23:\n\t"                                                                                            \
    "ldd  r12, Z+4\n\t"                                                                                  \
    "ldd  r13, Z+5\n\t"                                                                                  \
    "ldd  r16, Z+6\n\t"                                                                                  \
    "ldd  r18, Z+7\n\t"                                                                                  \
    "add  r12, r10\n\t"                                                                                  \
    "adc  r13, r11\n\t"                                                                                  \
    "adc  r16, r14\n\t"                                                                                  \
    "adc  r18, r15\n\t"                                                                                  \
    WRIST_EST_SAT("r12", "r13", "r16", "r18")                                                            \
    "std  Z+4, r12\n\t"                                                                                  \
    "std  Z+5, r13\n\t"                                                                                  \
    "std  Z+6, r16\n\t"                                                                                  \
    "std  Z+7, r18\n\t"                                                                                  \
    /* bias = sat(bias + nu l3), then the clamp */                                                       \
    "ld   r22, X+\n\t"                                                                                   \
    "ld   r23, X+\n\t"                                                                                   \
    WRIST_EST_MULS16("r19", "r20", "r22", "r23", "r10", "r11", "r14", "r15", "r17")                      \
    "ldd  r12, Z+8\n\t"                                                                                  \
    "ldd  r13, Z+9\n\t"                                                                                  \
    "ldd  r16, Z+10\n\t"                                                                                 \
    "ldd  r18, Z+11\n\t"                                                                                 \
    "add  r12, r10\n\t"                                                                                  \
    "adc  r13, r11\n\t"                                                                                  \
    "adc  r16, r14\n\t"                                                                                  \
    "adc  r18, r15\n\t"                                                                                  \
    WRIST_EST_SAT("r12", "r13", "r16", "r18")                                                            \
    "rjmp 30b\n\t"

// Called from est_correct (estimator.h) for a usable age with r25:r24 = &e, X = &p, r21:r20 = &y,
// r16 = ticks, r15:r14 = frac; clobbers r0, r6..r27, r30, r31 (r1 back at 0). In the body: r17
// zero, X walks the gains and force_max, Z = &e or the history; d r21..r18; nu r20:r19; the
// products P r15, r14, r11, r10.
WRIST_TIMED __attribute__((naked, used)) void est_correct(EstAsm*) {
    __asm__ volatile(WRIST_EST_CORRECT_BODY("clr  r1\n\t"
                                            "ret\n"));
}

// Controller::estimate by hand: est_predict's and est_correct's steps in line (no calls), their
// inputs set up from `this` at fixed offsets, the sample's age (est_age's steps) computed once
// for both corrections. Called from Controller::estimate (controller.h) with r25:r24 = this,
// r23:r22 = &in, both there again on return (the tick goes on with them: not spilled across the
// call); returns the flags in r18; clobbers r0, r4..r21, r26, r27, r30, r31 (r1 back at 0; r3:r2
// saved: the tick keeps `this` there). In the body: r3:r2 this, r5:r4 &in, r6 delay, r9:r8 &p;
// for the corrections (est_correct's steps keep r2..r5 and r25:r24, its &e): r3:r2 &angle[1],
// r4 ticks, r5 and the stack frac. Each prediction's model force: the axis's ctl_[a].model.
void Controller::est_tick(EstAsm*) {
    static_assert(offsetof(Controller, p_) == 0 && offsetof(Controller, started_) == 5 &&
                      offsetof(Controller, axes_) == 6 && offsetof(Controller, delay_) == 7 &&
                      offsetof(Controller, u_) == 8 && sizeof(ForceHistory) == 21 &&
                      offsetof(ForceHistory, mean) == 0 && offsetof(ForceHistory, newest) == 20 &&
                      offsetof(Controller, est_) == 50 && sizeof(AxisEstimator) == 273 && kAxes == 2,
                  "the controller's offsets in the assembly");
    static_assert(offsetof(TickInput, now_us) == 0 && offsetof(TickInput, camera) == 28 &&
                      offsetof(CameraSample, valid) == 0 && offsetof(CameraSample, capture_us) == 1 &&
                      offsetof(CameraSample, angle) == 5 && sizeof(Angle) == 4,
                  "the tick input's offsets in the assembly");
    static_assert(kTickSampleUsed == 2 && kTickSampleRejected == 4 && kHistory == 64, "the flags, the age's bound");
    __asm__ volatile(
        "push r2\n\t"  // (r3:r2 kept for the tick: its `this`)
        "push r3\n\t"
        "movw r2, r24\n\t"
        "movw r4, r22\n\t"
        "movw r30, r24\n\t"
        "ldd  r24, Z+5\n\t"  // started_: predict both axes
        "tst  r24\n\t"
        "brne 50f\n\t"
        "rjmp 40f\n"
        "50:\n\t"
        "ld   r8, Z\n\t"
        "ldd  r9, Z+1\n\t"
        "ldd  r6, Z+7\n\t"
        // axis 0: u_[0].at(delay) into r21..r18, Z = &est_[0], X = &p
        "ldd  r24, Z+28\n\t"
        "add  r24, r6\n\t"
        "andi r24, 3\n\t"
        "lsl  r24\n\t"
        "lsl  r24\n\t"
        "add  r30, r24\n\t"
        "adc  r31, __zero_reg__\n\t"
        "ldd  r18, Z+8\n\t"
        "ldd  r19, Z+9\n\t"
        "ldd  r20, Z+10\n\t"
        "ldd  r21, Z+11\n\t"
        "movw r30, r2\n\t"  // ctl_[0].model into r13..r10
        "subi r30, lo8(-(%[m0]))\n\t"
        "sbci r31, hi8(-(%[m0]))\n\t"
        "ld   r10, Z\n\t"
        "ldd  r11, Z+1\n\t"
        "ldd  r12, Z+2\n\t"
        "ldd  r13, Z+3\n\t"
        "movw r30, r2\n\t"
        "adiw r30, 50\n\t"
        "movw r26, r8\n\t"
        WRIST_EST_PREDICT_BODY
        "clr  r1\n\t"
        "movw r30, r2\n\t"  // axis 1 when both run: u_[1] at 29, est_[1] at 323
        "ldd  r24, Z+6\n\t"
        "cpi  r24, 2\n\t"
        "breq 51f\n\t"
        "rjmp 40f\n"
        "51:\n\t"
        "ldd  r24, Z+49\n\t"
        "add  r24, r6\n\t"
        "andi r24, 3\n\t"
        "lsl  r24\n\t"
        "lsl  r24\n\t"
        "add  r30, r24\n\t"
        "adc  r31, __zero_reg__\n\t"
        "ldd  r18, Z+29\n\t"
        "ldd  r19, Z+30\n\t"
        "ldd  r20, Z+31\n\t"
        "ldd  r21, Z+32\n\t"
        "movw r30, r2\n\t"  // ctl_[1].model
        "subi r30, lo8(-(%[m1]))\n\t"
        "sbci r31, hi8(-(%[m1]))\n\t"
        "ld   r10, Z\n\t"
        "ldd  r11, Z+1\n\t"
        "ldd  r12, Z+2\n\t"
        "ldd  r13, Z+3\n\t"
        "movw r30, r2\n\t"
        "subi r30, lo8(-323)\n\t"
        "sbci r31, hi8(-323)\n\t"
        "movw r26, r8\n\t"
        WRIST_EST_PREDICT_BODY
        "clr  r1\n"
        "40:\n\t"  // started_ = 1; no sample: flags 0
        "movw r30, r2\n\t"
        "ldi  r24, 1\n\t"
        "std  Z+5, r24\n\t"
        "movw r30, r4\n\t"
        "movw r24, r2\n\t"
        "movw r22, r4\n\t"
        "clr  r18\n\t"
        "ldd  r19, Z+28\n\t"
        "tst  r19\n\t"
        "brne 41f\n\t"
        "pop  r3\n\t"
        "pop  r2\n\t"
        "ret\n"
        "41:\n\t"  // since = now - capture (r23..r20): below 0 (a sample newer than the tick) as 0
        "ld   r20, Z\n\t"
        "ldd  r21, Z+1\n\t"
        "ldd  r22, Z+2\n\t"
        "ldd  r23, Z+3\n\t"
        "ldd  r24, Z+29\n\t"
        "sub  r20, r24\n\t"
        "ldd  r24, Z+30\n\t"
        "sbc  r21, r24\n\t"
        "ldd  r24, Z+31\n\t"
        "sbc  r22, r24\n\t"
        "ldd  r24, Z+32\n\t"
        "sbc  r23, r24\n\t"
        "brpl 42f\n\t"
        "clr  r20\n\t"
        "clr  r21\n\t"
        "rjmp 43f\n"
        "42:\n\t"  // usable: since < 62,000 (kHistory - 2 ticks), else rejected
        "cpi  r20, lo8(62000)\n\t"
        "ldi  r24, hi8(62000)\n\t"
        "cpc  r21, r24\n\t"
        "cpc  r22, __zero_reg__\n\t"
        "cpc  r23, __zero_reg__\n\t"
        "brlo 43f\n\t"
        "movw r24, r2\n\t"
        "movw r22, r4\n\t"
        "ldi  r18, 4\n\t"
        "pop  r3\n\t"
        "pop  r2\n\t"
        "ret\n"
        "43:\n\t"  // est_age's steps on u = r21:r20: ticks r16 (q), frac r15:r14; r17 zero, r24 k, r25 s
        "clr  r17\n\t"
        "clr  r16\n\t"
        "ldi  r24, 0x89\n\t"
        "mul  r20, r24\n\t"
        "mov  r14, r1\n\t"
        "mul  r21, r24\n\t"
        "add  r14, r0\n\t"
        "mov  r25, r1\n\t"
        "adc  r25, r17\n\t"
        "ldi  r24, 0x41\n\t"
        "mul  r20, r24\n\t"
        "add  r14, r0\n\t"
        "adc  r25, r1\n\t"
        "adc  r16, r17\n\t"
        "mul  r21, r24\n\t"
        "add  r25, r0\n\t"
        "adc  r16, r1\n\t"
        "movw r22, r20\n\t"  // r = u - 1000 q (r23:r22); r >= 1000: q + 1, r - 1000
        "ldi  r24, 0xE8\n\t"
        "mul  r16, r24\n\t"
        "sub  r22, r0\n\t"
        "sbc  r23, r1\n\t"
        "ldi  r24, 0x03\n\t"
        "mul  r16, r24\n\t"
        "sub  r23, r0\n\t"
        "cpi  r22, 0xE8\n\t"
        "cpc  r23, r24\n\t"
        "brlo 44f\n\t"
        "inc  r16\n\t"
        "subi r22, 0xE8\n\t"
        "sbci r23, 0x03\n"
        "44:\n\t"  // frac = floor(r 0x4189 / 2^9)
        "ldi  r24, 0x89\n\t"
        "mul  r22, r24\n\t"
        "mov  r14, r1\n\t"
        "mul  r23, r24\n\t"
        "add  r14, r0\n\t"
        "mov  r15, r1\n\t"
        "adc  r15, r17\n\t"
        "ldi  r24, 0x41\n\t"
        "mul  r22, r24\n\t"
        "add  r14, r0\n\t"
        "adc  r15, r1\n\t"
        "mul  r23, r24\n\t"
        "add  r15, r0\n\t"
        "lsr  r15\n\t"
        "ror  r14\n\t"
        "clr  r1\n\t"
        // axis 0's correction: r25:r24 = &est_[0], X = &p, r21:r20 = &angle[0]; axis 1's kept
        "movw r30, r4\n\t"
        "adiw r30, 33\n\t"
        "movw r20, r30\n\t"
        "adiw r30, 4\n\t"
        "movw r24, r2\n\t"
        "movw r2, r30\n\t"
        "movw r30, r24\n\t"
        "ld   r26, Z\n\t"
        "ldd  r27, Z+1\n\t"
        "adiw r24, 50\n\t"
        "mov  r4, r16\n\t"
        "mov  r5, r15\n\t"
        "push r14\n\t"
        WRIST_EST_CORRECT_BODY("rjmp 46f\n")
        "46:\n\t"
        "clr  r1\n\t"
        "pop  r14\n\t"
        "sbiw r24, 50\n\t"  // this = &est_[0] - 50: both axes?
        "movw r30, r24\n\t"
        "ldd  r18, Z+6\n\t"
        "cpi  r18, 2\n\t"
        "breq 52f\n\t"
        "rjmp 45f\n"
        "52:\n\t"
        "ld   r26, Z\n\t"
        "ldd  r27, Z+1\n\t"
        "subi r24, lo8(-323)\n\t"
        "sbci r25, hi8(-323)\n\t"
        "movw r20, r2\n\t"
        "mov  r16, r4\n\t"
        "mov  r15, r5\n\t"
        WRIST_EST_CORRECT_BODY("rjmp 46f\n")
        "46:\n\t"
        "clr  r1\n\t"
        "subi r24, lo8(323)\n\t"
        "sbci r25, hi8(323)\n"
        "45:\n\t"  // &in = &angle[1] - 37
        "movw r22, r2\n\t"
        "subi r22, 37\n\t"
        "sbc  r23, __zero_reg__\n\t"
        "ldi  r18, 2\n\t"
        "pop  r3\n\t"
        "pop  r2\n\t"
        "ret\n\t"
        :
        : [m0] "n"(offsetof(Controller, ctl_) + offsetof(AxisControl, model)),
          [m1] "n"(offsetof(Controller, ctl_) + sizeof(AxisControl) + offsetof(AxisControl, model)));
}

}  // namespace wrist

#endif  // __AVR__
