// The SMC laws by hand on the AVR: the same values as control.cpp's C++ (tests/test_avr_laws.py
// checks it bit for bit), in about 3/4 of the cycles of the compiler's code for the default law
// and half for the paper's: avr-gcc spends more cycles moving and saving registers than
// computing there. Each checks first that the parameters are on its path and otherwise jumps,
// the arguments untouched, to the C++ (wrist_smc_paper_law_c, wrist_smc_law_c, wrist_smc_law2_c). The assembly
// reads parameters and states at fixed offsets: static_asserts stop the build when they move.
// The host build has only the C++ (control.cpp).
#if defined(__AVR__)
#include <stddef.h>

#include "control.h"
#include "estimator.h"

namespace wrist {

extern "C" LawOut wrist_smc_paper_law_c(bool sgn, const gen::Params& p, const Tables& t, const AxisRef& ref,
                                        Angle theta, Rate omega, Sigma& sigma);
extern "C" LawOut wrist_smc_law_c(const gen::Params& p, const Tables& t, AxisControl& c, const AxisRef& ref,
                                  Angle theta, Rate omega, Sigma& sigma);
extern "C" uint8_t wrist_smc_law2_c(const gen::Params& p, const Tables& t, AxisControl* c, const AxisRef* ref,
                                    const AxisEstimator* e, Force* force, Sigma* sigma);

// The same values by hand on the AVR (avr-gcc spends more cycles moving and saving registers
// than computing here), for P2 = 1 and force_max >= 0 (else it jumps to control.cpp's C++): the same
// steps, the products as mulh16's and mul_us16's byte products, the tanh as tanh_mag_q16's.
// Arguments (avr-gcc's ABI): sgn r24, &p r23:r22, &t r21:r20, &ref r19:r18, theta r17..r14,
// omega r13..r10, &sigma r9:r8; the LawOut back in r18..r22 (u, sat).
// In the body: Z = &p; r2..r5 s18 (P1 e, then sigma's Q18); r24..r27 e, then u (Q19); T = sgn,
// then s18's sign.
static_assert(offsetof(gen::Params, force_max) == 14 && offsetof(gen::Params, sp_p1) == 22 &&
                  offsetof(gen::Params, sp_p2) == 24 && offsetof(gen::Params, sp_a) == 26 &&
                  offsetof(gen::Params, sp_b) == 28 && offsetof(Tables, tanh) == 0,
              "the offsets in the assembly");
// r = floor(x k / 2^16) (mulh16) for x in X3..X0, k in r23:r22, into R3..R0; scratch r18, r19
#define WRIST_ASM_MULH16(X0, X1, X2, X3, R0, R1, R2, R3) \
    "clr  r19\n\t"                                          \
    "mul  " X0 ", r22\n\t"                                  \
    "mov  r18, r1\n\t"                                      \
    "mul  " X1 ", r23\n\t"                                  \
    "movw " R0 ", r0\n\t"                                   \
    "mul  " X3 ", r23\n\t"                                  \
    "movw " R2 ", r0\n\t"                                   \
    "mul  " X1 ", r22\n\t"                                  \
    "add  r18, r0\n\t"                                      \
    "adc  " R0 ", r1\n\t"                                   \
    "adc  " R1 ", r19\n\t"                                  \
    "adc  " R2 ", r19\n\t"                                  \
    "adc  " R3 ", r19\n\t"                                  \
    "mul  " X0 ", r23\n\t"                                  \
    "add  r18, r0\n\t"                                      \
    "adc  " R0 ", r1\n\t"                                   \
    "adc  " R1 ", r19\n\t"                                  \
    "adc  " R2 ", r19\n\t"                                  \
    "adc  " R3 ", r19\n\t"                                  \
    "mul  " X2 ", r22\n\t"                                  \
    "add  " R0 ", r0\n\t"                                   \
    "adc  " R1 ", r1\n\t"                                   \
    "adc  " R2 ", r19\n\t"                                  \
    "adc  " R3 ", r19\n\t"                                  \
    "mul  " X2 ", r23\n\t"                                  \
    "add  " R1 ", r0\n\t"                                   \
    "adc  " R2 ", r1\n\t"                                   \
    "adc  " R3 ", r19\n\t"                                  \
    "mul  " X3 ", r22\n\t"                                  \
    "add  " R1 ", r0\n\t"                                   \
    "adc  " R2 ", r1\n\t"                                   \
    "adc  " R3 ", r19\n\t"                                  \
    "sbrs r23, 7\n\t"                                       \
    "rjmp 1f\n\t"                                           \
    "sub  " R0 ", " X0 "\n\t"                               \
    "sbc  " R1 ", " X1 "\n\t"                               \
    "sbc  " R2 ", " X2 "\n\t"                               \
    "sbc  " R3 ", " X3 "\n"                                 \
    "1:\n\t"                                                \
    "sbrs " X3 ", 7\n\t"                                    \
    "rjmp 2f\n\t"                                           \
    "sub  " R2 ", r22\n\t"                                  \
    "sbc  " R3 ", r23\n"                                    \
    "2:\n\t"

WRIST_TIMED __attribute__((naked)) LawOut smc_paper_law(bool, const gen::Params&, const Tables&, const AxisRef&,
                                                        Angle, Rate, Sigma&) {
    __asm__ volatile(
        // off the path: P2 != 1 or force_max < 0 (the arguments untouched)
        "movw r30, r22\n\t"
        "ldd  r26, Z+24\n\t"
        "ldd  r27, Z+25\n\t"
        "cpi  r26, 0x00\n\t"
        "brne 90f\n\t"
        "cpi  r27, 0x04\n\t"
        "brne 90f\n\t"
        "ldd  r26, Z+17\n\t"
        "sbrs r26, 7\n\t"
        "rjmp 91f\n"
        "90:\n\t"
        "jmp  wrist_smc_paper_law_c\n"
        "91:\n\t"
        "push r2\n\t"
        "push r3\n\t"
        "push r4\n\t"
        "push r5\n\t"
        "push r6\n\t"
        "push r7\n\t"
        "bst  r24, 0\n\t"
        // e = theta - ref.pos, saturated (r27..r24)
        "movw r26, r18\n\t"
        "ld   r18, X+\n\t"
        "ld   r19, X+\n\t"
        "ld   r22, X+\n\t"
        "ld   r23, X\n\t"
        "movw r24, r14\n\t"
        "movw r26, r16\n\t"
        "sub  r24, r18\n\t"
        "sbc  r25, r19\n\t"
        "sbc  r26, r22\n\t"
        "sbc  r27, r23\n\t"
        "brvc 3f\n\t"
        "sbrs r27, 7\n\t"
        "rjmp 4f\n\t"
        "ldi  r24, 0xFF\n\t"
        "ldi  r25, 0xFF\n\t"
        "ldi  r26, 0xFF\n\t"
        "ldi  r27, 0x7F\n\t"
        "rjmp 3f\n"
        "4:\n\t"
        "ldi  r24, 0x00\n\t"
        "ldi  r25, 0x00\n\t"
        "ldi  r26, 0x00\n\t"
        "ldi  r27, 0x80\n"
        "3:\n\t"
        // P1 e (Q18) into r5..r2
        "ldd  r22, Z+22\n\t"
        "ldd  r23, Z+23\n\t"
        WRIST_ASM_MULH16("r24", "r25", "r26", "r27", "r2", "r3", "r4", "r5")
        // P2 theta' = floor(omega / 2^6) (r27..r24), the sum saturated: s18 (r5..r2)
        "mov  r18, r10\n\t"
        "mov  r24, r11\n\t"
        "mov  r25, r12\n\t"
        "mov  r26, r13\n\t"
        "clr  r27\n\t"
        "sbrc r26, 7\n\t"
        "com  r27\n\t"
        "lsl  r18\n\t"
        "rol  r24\n\t"
        "rol  r25\n\t"
        "rol  r26\n\t"
        "rol  r27\n\t"
        "lsl  r18\n\t"
        "rol  r24\n\t"
        "rol  r25\n\t"
        "rol  r26\n\t"
        "rol  r27\n\t"
        "add  r2, r24\n\t"
        "adc  r3, r25\n\t"
        "adc  r4, r26\n\t"
        "adc  r5, r27\n\t"
        "brvc 3f\n\t"
        "mov  r18, r5\n\t"
        "clr  r2\n\t"
        "clr  r3\n\t"
        "clr  r4\n\t"
        "ldi  r19, 0x80\n\t"
        "mov  r5, r19\n\t"
        "sbrs r18, 7\n\t"
        "rjmp 3f\n\t"
        "com  r2\n\t"
        "com  r3\n\t"
        "com  r4\n\t"
        "ldi  r19, 0x7F\n\t"
        "mov  r5, r19\n"
        "3:\n\t"
        // sigma = s18 2^2 saturated (Q20), stored
        "movw r18, r2\n\t"
        "movw r22, r4\n\t"
        "mov  r24, r5\n\t"
        "subi r24, 0xE0\n\t"
        "andi r24, 0xC0\n\t"
        "breq 3f\n\t"
        "ldi  r18, 0x00\n\t"
        "ldi  r19, 0x00\n\t"
        "ldi  r22, 0x00\n\t"
        "ldi  r23, 0x80\n\t"
        "sbrc r5, 7\n\t"
        "rjmp 4f\n\t"
        "ldi  r18, 0xFF\n\t"
        "ldi  r19, 0xFF\n\t"
        "ldi  r22, 0xFF\n\t"
        "ldi  r23, 0x7F\n\t"
        "rjmp 4f\n"
        "3:\n\t"
        "lsl  r18\n\t"
        "rol  r19\n\t"
        "rol  r22\n\t"
        "rol  r23\n\t"
        "lsl  r18\n\t"
        "rol  r19\n\t"
        "rol  r22\n\t"
        "rol  r23\n"
        "4:\n\t"
        "movw r26, r8\n\t"
        "st   X+, r18\n\t"
        "st   X+, r19\n\t"
        "st   X+, r22\n\t"
        "st   X, r23\n\t"
        // u = -a theta' (Q19, r27..r24)
        "ldd  r22, Z+26\n\t"
        "ldd  r23, Z+27\n\t"
        WRIST_ASM_MULH16("r10", "r11", "r12", "r13", "r24", "r25", "r26", "r27")
        "com  r27\n\t"
        "com  r26\n\t"
        "com  r25\n\t"
        "neg  r24\n\t"
        "sbci r25, 0xFF\n\t"
        "sbci r26, 0xFF\n\t"
        "sbci r27, 0xFF\n\t"
        // sigma = 0: no switching term
        "mov  r18, r2\n\t"
        "or   r18, r3\n\t"
        "or   r18, r4\n\t"
        "or   r18, r5\n\t"
        "brne 3f\n\t"
        "rjmp 70f\n"
        "3:\n\t"
        "ldd  r22, Z+28\n\t"
        "ldd  r23, Z+29\n\t"
        "brtc 58f\n\t"
        // sgn: m = b 2^8 (r21..r18), T s18's sign
        "bst  r5, 7\n\t"
        "clr  r18\n\t"
        "mov  r19, r22\n\t"
        "mov  r20, r23\n\t"
        "clr  r21\n\t"
        "sbrc r20, 7\n\t"
        "com  r21\n\t"
        "rjmp 65f\n"
        "58:\n\t"
        // tanh: |s18| (r5..r2), T its sign
        "bst  r5, 7\n\t"
        "brtc 3f\n\t"
        "clr  r18\n\t"
        "com  r2\n\t"
        "com  r3\n\t"
        "com  r4\n\t"
        "com  r5\n\t"
        "sec\n\t"
        "adc  r2, r18\n\t"
        "adc  r3, r18\n\t"
        "adc  r4, r18\n\t"
        "adc  r5, r18\n"
        "3:\n\t"
        "movw r6, r30\n\t"
        "movw r30, r20\n\t"
        "ld   r18, Z\n\t"
        "ldd  r19, Z+1\n\t"
        "movw r30, r18\n\t"
        "tst  r5\n\t"
        "brne 50f\n\t"
        "ldi  r18, 0x20\n\t"
        "cp   r4, r18\n\t"
        "brsh 50f\n\t"
        // |s18| < 8: 2^3 |s18| holds the cell in r4, the 16-bit fraction in r3:r2 (r5 = 0)
        "lsl  r2\n\t"
        "rol  r3\n\t"
        "rol  r4\n\t"
        "lsl  r2\n\t"
        "rol  r3\n\t"
        "rol  r4\n\t"
        "lsl  r2\n\t"
        "rol  r3\n\t"
        "rol  r4\n\t"
        "add  r30, r4\n\t"
        "adc  r31, r5\n\t"
        "add  r30, r4\n\t"
        "adc  r31, r5\n\t"
        "lpm  r18, Z+\n\t"
        "lpm  r19, Z+\n\t"
        "lpm  r20, Z+\n\t"
        "lpm  r21, Z\n\t"
        "sub  r20, r18\n\t"
        "sbc  r21, r19\n\t"
        // t0 + round(fr d / 2^16): bytes 1..3 of the product (fr unsigned, d signed)
        "mul  r2, r20\n\t"
        "mov  r4, r1\n\t"
        "mul  r3, r21\n\t"
        "movw r30, r0\n\t"
        "mul  r3, r20\n\t"
        "add  r4, r0\n\t"
        "adc  r30, r1\n\t"
        "adc  r31, r5\n\t"
        "mul  r2, r21\n\t"
        "add  r4, r0\n\t"
        "adc  r30, r1\n\t"
        "adc  r31, r5\n\t"
        "sbrs r21, 7\n\t"
        "rjmp 3f\n\t"
        "sub  r30, r2\n\t"
        "sbc  r31, r3\n"
        "3:\n\t"
        "lsl  r4\n\t"
        "adc  r30, r5\n\t"
        "adc  r31, r5\n\t"
        "add  r30, r18\n\t"
        "adc  r31, r19\n\t"
        "rjmp 55f\n"
        "50:\n\t"  // |s18| >= 8: the last entry
        "subi r31, 0xFE\n\t"
        "lpm  r18, Z+\n\t"
        "lpm  r19, Z\n\t"
        "movw r30, r18\n"
        "55:\n\t"
        // m = floor(mag b / 2^8) (mag r31:r30 unsigned, b r23:r22) into r21..r18
        "clr  r21\n\t"
        "mul  r30, r22\n\t"
        "mov  r18, r1\n\t"
        "mul  r31, r23\n\t"
        "mov  r19, r0\n\t"
        "mov  r20, r1\n\t"
        "mul  r31, r22\n\t"
        "add  r18, r0\n\t"
        "adc  r19, r1\n\t"
        "adc  r20, r21\n\t"
        "mul  r30, r23\n\t"
        "add  r18, r0\n\t"
        "adc  r19, r1\n\t"
        "adc  r20, r21\n\t"
        "sbrs r23, 7\n\t"
        "rjmp 3f\n\t"
        "sub  r19, r30\n\t"
        "sbc  r20, r31\n"
        "3:\n\t"
        "sbrc r20, 7\n\t"
        "com  r21\n\t"
        "movw r30, r6\n"
        "65:\n\t"  // u -= m, or += for sigma < 0
        "brts 3f\n\t"
        "sub  r24, r18\n\t"
        "sbc  r25, r19\n\t"
        "sbc  r26, r20\n\t"
        "sbc  r27, r21\n\t"
        "rjmp 70f\n"
        "3:\n\t"
        "add  r24, r18\n\t"
        "adc  r25, r19\n\t"
        "adc  r26, r20\n\t"
        "adc  r27, r21\n"
        "70:\n\t"  // clip19_fast: f = force_max (r21..r18)
        "ldd  r18, Z+14\n\t"
        "ldd  r19, Z+15\n\t"
        "ldd  r20, Z+16\n\t"
        "ldd  r21, Z+17\n\t"
        "mov  r22, r27\n\t"
        "subi r22, 0xFC\n\t"
        "andi r22, 0xF8\n\t"
        "brne 75f\n\t"
        ".rept 5\n\t"
        "lsl  r24\n\t"
        "rol  r25\n\t"
        "rol  r26\n\t"
        "rol  r27\n\t"
        ".endr\n\t"
        // v = 2^5 u: v > f for v >= 0, v < -f (v + f < 0, no overflow) for v < 0
        "sbrc r27, 7\n\t"
        "rjmp 72f\n\t"
        "cp   r18, r24\n\t"
        "cpc  r19, r25\n\t"
        "cpc  r20, r26\n\t"
        "cpc  r21, r27\n\t"
        "brlt 76f\n\t"
        "rjmp 79f\n"
        "72:\n\t"
        "movw r22, r24\n\t"
        "movw r30, r26\n\t"
        "add  r22, r18\n\t"
        "adc  r23, r19\n\t"
        "adc  r30, r20\n\t"
        "adc  r31, r21\n\t"
        "brmi 77f\n"
        "79:\n\t"
        "movw r18, r24\n\t"
        "movw r20, r26\n\t"
        "clr  r22\n\t"
        "rjmp 80f\n"
        "75:\n\t"  // |u| >= 2^26
        "sbrc r27, 7\n\t"
        "rjmp 77f\n"
        "76:\n\t"
        "andi r18, 0xE0\n\t"
        "ldi  r22, 1\n\t"
        "rjmp 80f\n"
        "77:\n\t"
        "andi r18, 0xE0\n\t"
        "com  r21\n\t"
        "com  r20\n\t"
        "com  r19\n\t"
        "neg  r18\n\t"
        "sbci r19, 0xFF\n\t"
        "sbci r20, 0xFF\n\t"
        "sbci r21, 0xFF\n\t"
        "ldi  r22, 1\n"
        "80:\n\t"
        "clr  r23\n\t"
        "clr  r24\n\t"
        "clr  r25\n\t"
        "clr  r1\n\t"
        "pop  r7\n\t"
        "pop  r6\n\t"
        "pop  r5\n\t"
        "pop  r4\n\t"
        "pop  r3\n\t"
        "pop  r2\n\t"
        "ret\n\t");
}

// The same values by hand on the AVR, for 1/phi = 1, force_max >= 0, s_w_max >= 0 and |c| < 0.5
// N s/rad (|s_c| < 2^11: c 2^4 is one 16-bit factor) (else it jumps to control.cpp's C++):
// wrist_smc_law_c's steps in the order that keeps the fewest values live (the model's terms, then
// omega's, e's, w's), the errors' two_scale16 (T: fine), the products as mul_ss16's, each term
// rounded as the C++ rounds it (the rounding bit added by the carry of adc/sbc), the tanh as
// tanh_mag_q16's.
// smc_law's arguments (avr-gcc's ABI): &p r25:r24, &t r23:r22, &c r21:r20, &ref r19:r18, theta
// r17..r14, omega r13..r10, &sigma r9:r8; the LawOut back in r18..r22 (u, sat). Its steps are
// smc_law_axis's, shared with smc_law2 (both axes).
// In smc_law_axis: Y = &p, Z = &ref; r7:r6 &c; r5..r2 u (Q19); r13..r10 omega, then e', sigma, |sigma|; r17..r14
// theta, then e, dw and the clamped w + dw; r21:r20 e' and e in 16 bits; on the stack t.tanh.
static_assert(offsetof(gen::Params, s_lam) == 30 && offsetof(gen::Params, s_inv_phi) == 34 &&
                  offsetof(gen::Params, s_k) == 36 && offsetof(gen::Params, s_c) == 38 &&
                  offsetof(gen::Params, s_mlam) == 42 &&
                  offsetof(gen::Params, s_mki) == 44 && offsetof(gen::Params, s_meta) == 46 &&
                  offsetof(gen::Params, s_w_max) == 48 && offsetof(gen::Params, s_kidt) == 52 &&
                  offsetof(AxisControl, w) == 0 && offsetof(AxisControl, model) == 4 &&
                  offsetof(AxisRef, vel) == 4 && offsetof(AxisRef, ff) == 8,
              "the offsets in the assembly");
// A wrapped difference R3..R0 (of a sub/sbc: V set) saturated: its sign is the opposite of the
// true one. Scratch r18.
#define WRIST_ASM_SAT_LOW(R0, R1, R2, R3) \
    "brvc 19f\n\t"                        \
    "sbrs " R3 ", 7\n\t"                  \
    "rjmp 18f\n\t"                        \
    "ldi  r18, 0xFF\n\t"                  \
    "mov  " R0 ", r18\n\t"                \
    "mov  " R1 ", r18\n\t"                \
    "mov  " R2 ", r18\n\t"                \
    "ldi  r18, 0x7F\n\t"                  \
    "mov  " R3 ", r18\n\t"                \
    "rjmp 19f\n"                          \
    "18:\n\t"                             \
    "clr  " R0 "\n\t"                     \
    "clr  " R1 "\n\t"                     \
    "clr  " R2 "\n\t"                     \
    "ldi  r18, 0x80\n\t"                  \
    "mov  " R3 ", r18\n"                  \
    "19:\n\t"
// r = x k (mul_ss16) for x in r21:r20 and k in r23:r22 (signed: muls/mulsu), into R3..R0;
// scratch r19 (the zero). (mulsu leaves the partial product's sign in C: sbc extends it.)
#define WRIST_ASM_MULS16(R0, R1, R2, R3) \
    "clr  r19\n\t"                       \
    "muls r21, r23\n\t"                  \
    "movw " R2 ", r0\n\t"                \
    "mul  r20, r22\n\t"                  \
    "movw " R0 ", r0\n\t"                \
    "mulsu r21, r22\n\t"                 \
    "sbc  " R3 ", r19\n\t"               \
    "add  " R1 ", r0\n\t"                \
    "adc  " R2 ", r1\n\t"                \
    "adc  " R3 ", r19\n\t"               \
    "mulsu r23, r20\n\t"                 \
    "sbc  " R3 ", r19\n\t"               \
    "add  " R1 ", r0\n\t"                \
    "adc  " R2 ", r1\n\t"                \
    "adc  " R3 ", r19\n\t"
// hi16_round of the 32-bit value whose high word is r21:r20 and byte 1 is B1: + 1 when B1's top
// bit is set, unless the word is 0x7FFF (sbci's V: the increment overflowed, undone)
#define WRIST_ASM_HI16_ROUND(B1) \
    "sbrs " B1 ", 7\n\t"         \
    "rjmp 17f\n\t"               \
    "subi r20, 0xFF\n\t"         \
    "sbci r21, 0xFF\n\t"         \
    "brvc 17f\n\t"               \
    "subi r20, 0x01\n\t"         \
    "sbci r21, 0x00\n"           \
    "17:\n\t"
// two_scale16 of X3..X0 into r21:r20, T set when fine: X / 2^8 rounded while |X3:X2 + 127| is
// below 254 (unsigned), else hi16_round(X) (X2 even: movw); scratch r18, r19
#define WRIST_ASM_TWO_SCALE(X0, X1, X2, X3) \
    "mov  r18, " X2 "\n\t"                  \
    "mov  r19, " X3 "\n\t"                  \
    "subi r18, 0x81\n\t"                    \
    "sbci r19, 0xFF\n\t"                    \
    "tst  r19\n\t"                          \
    "brne 15f\n\t"                          \
    "cpi  r18, 0xFE\n\t"                    \
    "brsh 15f\n\t"                          \
    "mov  r18, " X0 "\n\t"                  \
    "lsl  r18\n\t"                          \
    "mov  r20, " X1 "\n\t"                  \
    "mov  r21, " X2 "\n\t"                  \
    "adc  r20, r19\n\t"                     \
    "adc  r21, r19\n\t"                     \
    "set\n\t"                               \
    "rjmp 16f\n"                            \
    "15:\n\t"                               \
    "clt\n\t"                               \
    "movw r20, " X2 "\n\t"                  \
    WRIST_ASM_HI16_ROUND(X1)                \
    "16:\n\t"
// for x + rshr32<8>(r27..r24) or x - it: the carry = r24's top bit (the rounding), r24 = r27's
// sign byte; then adc (sbc) x's bytes with r25, r26, r27, r24
#define WRIST_ASM_RSHR8_CARRY \
    "lsl  r24\n\t"            \
    "ldi  r24, 0\n\t"         \
    "sbrc r27, 7\n\t"         \
    "ldi  r24, 0xFF\n\t"

// u (r5..r2) -= the product in r27..r24, as it is (T clear: coarse) or a byte right when fine (T
// set), rounded by the top bit of the byte dropped. FIRST is the coarse path's first subtraction:
// "sub", or "sbc" when the carry already holds the rounding bit of a shift before it.
#define WRIST_ASM_U_SUB_TWO_SCALE(FIRST) \
    "brts 3f\n\t"                    \
    FIRST "  r2, r24\n\t"            \
    "sbc  r3, r25\n\t"               \
    "sbc  r4, r26\n\t"               \
    "sbc  r5, r27\n\t"               \
    "rjmp 4f\n"                       \
    "3:\n\t"                         \
    WRIST_ASM_RSHR8_CARRY              \
    "sbc  r2, r25\n\t"               \
    "sbc  r3, r26\n\t"               \
    "sbc  r4, r27\n\t"               \
    "sbc  r5, r24\n"                  \
    "4:\n\t"

// The law's entry check: off its path (1/phi != 1, force_max < 0, |c| >= 2^11 or s_w_max < 0; &p in
// r25:r24) to FALLBACK, the C++, with the arguments untouched.
#define WRIST_ASM_SMC_CHECK(FALLBACK) \
    "movw r30, r24\n\t"      \
    "ldd  r26, Z+34\n\t"     \
    "ldd  r27, Z+35\n\t"     \
    "subi r27, 0x08\n\t"     \
    "or   r26, r27\n\t"      \
    "brne 90f\n\t"           \
    "ldd  r26, Z+17\n\t"     \
    "ldd  r27, Z+51\n\t"     \
    "or   r26, r27\n\t"      \
    "brmi 90f\n\t"           \
    "ldd  r26, Z+39\n\t"     \
    "subi r26, 0xF8\n\t"     \
    "andi r26, 0xF0\n\t"     \
    "breq 91f\n"             \
    "90:\n\t"                \
    "jmp  " FALLBACK "\n"    \
    "91:\n\t"
// an estimate's theta and omega (X = &e, X+) into r17..r14, r13..r10: smc_law_axis's
#define WRIST_ASM_SMC_LOAD_EST                                                                        \
    "ld   r14, X+\n\t" "ld   r15, X+\n\t" "ld   r16, X+\n\t" "ld   r17, X+\n\t" "ld   r10, X+\n\t" \
    "ld   r11, X+\n\t" "ld   r12, X+\n\t" "ld   r13, X\n\t"
// smc_law's registers saved (the ABI's call-saved ones it changes: not r9:r8, &sigma) and restored
#define WRIST_ASM_SMC_SAVE "push r2\n\t" "push r3\n\t" "push r4\n\t" "push r5\n\t" "push r6\n\t" "push r7\n\t" \
    "push r10\n\t" "push r11\n\t" "push r12\n\t" "push r13\n\t" "push r14\n\t" \
    "push r15\n\t" "push r16\n\t" "push r17\n\t" "push r28\n\t" "push r29\n\t"
#define WRIST_ASM_SMC_RESTORE "pop  r29\n\t" "pop  r28\n\t" "pop  r17\n\t" "pop  r16\n\t" "pop  r15\n\t" \
    "pop  r14\n\t" "pop  r13\n\t" "pop  r12\n\t" "pop  r11\n\t" "pop  r10\n\t" \
    "pop  r7\n\t" "pop  r6\n\t" "pop  r5\n\t" "pop  r4\n\t" "pop  r3\n\t" "pop  r2\n\t"

// The law's steps for one axis, called by smc_law and smc_law2 with their own conventions: Y = &p,
// Z = &ref, r7:r6 = &c, r9:r8 = &sigma, theta in r17..r14, omega in r13..r10, t.tanh in r25:r24.
// Back with u in r5..r2 and the clip's side in r19 (0, 1, -1), sigma, w and the model stored, Y and r9..r6
// kept, r1 = 0; every other register clobbered. (A function of its own: the bench times it, the
// law of one axis without the entry check and the register saves its callers do.)
WRIST_TIMED __attribute__((naked, used)) void smc_law_axis() {
    __asm__ volatile(
        "push r24\n\t"  // t.tanh: on the stack until the tanh
        "push r25\n\t"
        // u = rshr5(th16 k + om16 c 2^4) (Q24 to Q19: 2^3 of it, the top 4 of its 5 bytes, the
        // next bit rounding); th16, om16: theta's and omega's rounded high words
        "movw r20, r16\n\t"
        WRIST_ASM_HI16_ROUND("r15")
        "ldd  r22, Y+36\n\t"
        "ldd  r23, Y+37\n\t"
        WRIST_ASM_MULS16("r2", "r3", "r4", "r5")
        "movw r20, r12\n\t"
        WRIST_ASM_HI16_ROUND("r11")
        "ldd  r22, Y+38\n\t"
        "ldd  r23, Y+39\n\t"
        "swap r23\n\t"  // (c 2^4: the nibbles by swap)
        "andi r23, 0xF0\n\t"
        "swap r22\n\t"
        "eor  r23, r22\n\t"
        "andi r22, 0xF0\n\t"
        "eor  r23, r22\n\t"
        WRIST_ASM_MULS16("r24", "r25", "r26", "r27")
        "add  r24, r2\n\t"
        "adc  r25, r3\n\t"
        "adc  r26, r4\n\t"
        "adc  r27, r5\n\t"
        "movw r20, r30\n\t"  // c.model = the sum (est_model): by Z = &c, &ref kept in r21:r20
        "movw r30, r6\n\t"
        "std  Z+4, r24\n\t"
        "std  Z+5, r25\n\t"
        "std  Z+6, r26\n\t"
        "std  Z+7, r27\n\t"
        "movw r30, r20\n\t"
        "clr  r19\n\t"
        "sbrc r27, 7\n\t"
        "com  r19\n\t"
        // (u's sum mod 2^32 in any order: m theta_r'' (ref.ff, Q19) first, the rounding bit its carry)
        "ldd  r2, Z+8\n\t"
        "ldd  r3, Z+9\n\t"
        "ldd  r4, Z+10\n\t"
        "ldd  r5, Z+11\n\t"
        ".rept 3\n\t"
        "lsl  r24\n\t"
        "rol  r25\n\t"
        "rol  r26\n\t"
        "rol  r27\n\t"
        "rol  r19\n\t"
        ".endr\n\t"
        "lsl  r24\n\t"
        "adc  r2, r25\n\t"
        "adc  r3, r26\n\t"
        "adc  r4, r27\n\t"
        "adc  r5, r19\n\t"
        // e' = theta' - theta_r', saturated, in place; ed16 (r21:r20, T fine); u -= m lam e'
        "ldd  r24, Z+4\n\t"
        "ldd  r25, Z+5\n\t"
        "ldd  r26, Z+6\n\t"
        "ldd  r27, Z+7\n\t"
        "sub  r10, r24\n\t"
        "sbc  r11, r25\n\t"
        "sbc  r12, r26\n\t"
        "sbc  r13, r27\n\t"
        WRIST_ASM_SAT_LOW("r10", "r11", "r12", "r13")
        WRIST_ASM_TWO_SCALE("r10", "r11", "r12", "r13")
        "ldd  r22, Y+42\n\t"
        "ldd  r23, Y+43\n\t"
        WRIST_ASM_MULS16("r24", "r25", "r26", "r27")
        WRIST_ASM_U_SUB_TWO_SCALE("sub")
        // sigma = e' / 2^4 (floor)
        ".rept 4\n\t"
        "asr  r13\n\t"
        "ror  r12\n\t"
        "ror  r11\n\t"
        "ror  r10\n\t"
        ".endr\n\t"
        // e = theta - theta_r, saturated, in place; e16 (r21:r20, T fine)
        "ld   r24, Z\n\t"
        "ldd  r25, Z+1\n\t"
        "ldd  r26, Z+2\n\t"
        "ldd  r27, Z+3\n\t"
        "sub  r14, r24\n\t"
        "sbc  r15, r25\n\t"
        "sbc  r16, r26\n\t"
        "sbc  r17, r27\n\t"
        WRIST_ASM_SAT_LOW("r14", "r15", "r16", "r17")
        WRIST_ASM_TWO_SCALE("r14", "r15", "r16", "r17")
        // sigma += lam e
        "ldd  r22, Y+30\n\t"
        "ldd  r23, Y+31\n\t"
        WRIST_ASM_MULS16("r24", "r25", "r26", "r27")
        "brts 3f\n\t"
        "add  r10, r24\n\t"
        "adc  r11, r25\n\t"
        "adc  r12, r26\n\t"
        "adc  r13, r27\n\t"
        "rjmp 4f\n"
        "3:\n\t"
        WRIST_ASM_RSHR8_CARRY
        "adc  r10, r25\n\t"
        "adc  r11, r26\n\t"
        "adc  r12, r27\n\t"
        "adc  r13, r24\n"
        "4:\n\t"
        // u -= m ki e: the product right by 2 (the carry: its rounding bit), by a byte more when fine
        "ldd  r22, Y+44\n\t"
        "ldd  r23, Y+45\n\t"
        WRIST_ASM_MULS16("r24", "r25", "r26", "r27")
        ".rept 2\n\t"
        "asr  r27\n\t"
        "ror  r26\n\t"
        "ror  r25\n\t"
        "ror  r24\n\t"
        ".endr\n\t"
        WRIST_ASM_U_SUB_TWO_SCALE("sbc")
        // dw = ki dt e (Q20) into r17..r14: the product 2 bits left (40 bits, r18 the top byte),
        // then bytes 1..4 (coarse) or 2..4 (fine), the top bit of the byte below (the rounding) in the carry
        "ldd  r22, Y+52\n\t"
        "ldd  r23, Y+53\n\t"
        WRIST_ASM_MULS16("r14", "r15", "r16", "r17")
        "clr  r18\n\t"
        "sbrc r17, 7\n\t"
        "com  r18\n\t"
        ".rept 2\n\t"
        "lsl  r14\n\t"
        "rol  r15\n\t"
        "rol  r16\n\t"
        "rol  r17\n\t"
        "rol  r18\n\t"
        ".endr\n\t"
        "brts 3f\n\t"
        "lsl  r14\n\t"
        "mov  r14, r15\n\t"
        "mov  r15, r16\n\t"
        "mov  r16, r17\n\t"
        "mov  r17, r18\n\t"
        "rjmp 4f\n"
        "3:\n\t"
        "lsl  r15\n\t"
        "movw r14, r16\n\t"
        "mov  r16, r18\n\t"
        "mov  r17, r18\n"
        "4:\n\t"
        // w (r21..r18) from &c (r7:r6) (movw, ld: the carry kept); w's candidate w + dw (r17..r14,
        // the carry dw's rounding); sigma += w, stored
        "movw r26, r6\n\t"
        "ld   r18, X+\n\t"
        "ld   r19, X+\n\t"
        "ld   r20, X+\n\t"
        "ld   r21, X\n\t"
        "adc  r14, r18\n\t"
        "adc  r15, r19\n\t"
        "adc  r16, r20\n\t"
        "adc  r17, r21\n\t"
        "add  r10, r18\n\t"
        "adc  r11, r19\n\t"
        "adc  r12, r20\n\t"
        "adc  r13, r21\n\t"
        "movw r26, r8\n\t"
        "st   X+, r10\n\t"
        "st   X+, r11\n\t"
        "st   X+, r12\n\t"
        "st   X, r13\n\t"
        // w's candidate: clamp(w + dw, -w_max, w_max) into r17..r14; none when its top byte lies
        // strictly within +-w_max's (r25, >= 0), the usual case
        "ldd  r25, Y+51\n\t"
        "cp   r17, r25\n\t"
        "brge 23f\n\t"
        "mov  r24, r25\n\t"
        "neg  r24\n\t"
        "cp   r24, r17\n\t"
        "brlt 25f\n"
        "23:\n\t"
        "ldd  r22, Y+48\n\t"
        "ldd  r23, Y+49\n\t"
        "ldd  r24, Y+50\n\t"
        "clr  r18\n\t"
        "clr  r19\n\t"
        "movw r20, r18\n\t"
        "sub  r18, r22\n\t"
        "sbc  r19, r23\n\t"
        "sbc  r20, r24\n\t"
        "sbc  r21, r25\n\t"
        "cp   r14, r18\n\t"
        "cpc  r15, r19\n\t"
        "cpc  r16, r20\n\t"
        "cpc  r17, r21\n\t"
        "brge 24f\n\t"
        "movw r14, r18\n\t"
        "movw r16, r20\n\t"
        "rjmp 25f\n"
        "24:\n\t"
        "cp   r22, r14\n\t"
        "cpc  r23, r15\n\t"
        "cpc  r24, r16\n\t"
        "cpc  r25, r17\n\t"
        "brge 25f\n\t"
        "movw r14, r22\n\t"
        "movw r16, r24\n"
        "25:\n\t"
        // tanh(|sigma|) (r13..r10, in place: sigma is stored), T sigma's sign; Z = t.tanh from the stack
        "bst  r13, 7\n\t"
        "brtc 26f\n\t"
        "clr  r18\n\t"
        "com  r10\n\t"
        "com  r11\n\t"
        "com  r12\n\t"
        "com  r13\n\t"
        "sec\n\t"
        "adc  r10, r18\n\t"
        "adc  r11, r18\n\t"
        "adc  r12, r18\n\t"
        "adc  r13, r18\n"
        "26:\n\t"
        "pop  r31\n\t"
        "pop  r30\n\t"
        "tst  r13\n\t"
        "brne 28f\n\t"
        "sbrc r12, 7\n\t"
        "rjmp 28f\n\t"
        // |sigma| < 8: 2 |sigma| holds the cell in r12, the 16-bit fraction in r11:r10 (r13 = 0)
        "lsl  r10\n\t"
        "rol  r11\n\t"
        "rol  r12\n\t"
        "add  r30, r12\n\t"
        "adc  r31, r13\n\t"
        "add  r30, r12\n\t"
        "adc  r31, r13\n\t"
        "lpm  r18, Z+\n\t"
        "lpm  r19, Z+\n\t"
        "lpm  r22, Z+\n\t"
        "lpm  r23, Z\n\t"
        "sub  r22, r18\n\t"
        "sbc  r23, r19\n\t"
        "mul  r10, r22\n\t"
        "mov  r20, r1\n\t"
        "mul  r11, r23\n\t"
        "movw r24, r0\n\t"
        "mul  r11, r22\n\t"
        "add  r20, r0\n\t"
        "adc  r24, r1\n\t"
        "adc  r25, r13\n\t"
        "mul  r10, r23\n\t"
        "add  r20, r0\n\t"
        "adc  r24, r1\n\t"
        "adc  r25, r13\n\t"
        "sbrs r23, 7\n\t"
        "rjmp 27f\n\t"
        "sub  r24, r10\n\t"
        "sbc  r25, r11\n"
        "27:\n\t"
        "lsl  r20\n\t"
        "adc  r24, r13\n\t"
        "adc  r25, r13\n\t"
        "add  r24, r18\n\t"
        "adc  r25, r19\n\t"
        "rjmp 29f\n"
        "28:\n\t"  // |sigma| >= 8: the last entry
        "subi r31, 0xFE\n\t"
        "lpm  r24, Z+\n\t"
        "lpm  r25, Z\n"
        "29:\n\t"
        // sw = floor(mag m eta / 2^8) (mag r25:r24 unsigned) into r21..r18; u -= sw, or += for sigma < 0
        "ldd  r22, Y+46\n\t"
        "ldd  r23, Y+47\n\t"
        "clr  r21\n\t"
        "mul  r24, r22\n\t"
        "mov  r18, r1\n\t"
        "mul  r25, r23\n\t"
        "mov  r19, r0\n\t"
        "mov  r20, r1\n\t"
        "mul  r25, r22\n\t"
        "add  r18, r0\n\t"
        "adc  r19, r1\n\t"
        "adc  r20, r21\n\t"
        "mul  r24, r23\n\t"
        "add  r18, r0\n\t"
        "adc  r19, r1\n\t"
        "adc  r20, r21\n\t"
        "sbrs r23, 7\n\t"
        "rjmp 30f\n\t"
        "sub  r19, r24\n\t"
        "sbc  r20, r25\n"
        "30:\n\t"
        "sbrc r20, 7\n\t"
        "com  r21\n\t"
        "brts 31f\n\t"
        "sub  r2, r18\n\t"
        "sbc  r3, r19\n\t"
        "sbc  r4, r20\n\t"
        "sbc  r5, r21\n\t"
        "rjmp 32f\n"
        "31:\n\t"
        "add  r2, r18\n\t"
        "adc  r3, r19\n\t"
        "adc  r4, r20\n\t"
        "adc  r5, r21\n"
        "32:\n\t"
        // clip19_fast: f = force_max (r25..r22); out in r5..r2, the side in r19 (0, 1, -1)
        "mov  r18, r5\n\t"
        "subi r18, 0xFC\n\t"
        "andi r18, 0xF8\n\t"
        "brne 35f\n\t"
        ".rept 5\n\t"
        "lsl  r2\n\t"
        "rol  r3\n\t"
        "rol  r4\n\t"
        "rol  r5\n\t"
        ".endr\n\t"
        // v = 2^5 u not clipped when its top byte lies strictly within +-f's (r25, >= 0), the usual case
        "ldd  r25, Y+17\n\t"
        "cp   r5, r25\n\t"
        "brge 34f\n\t"
        "mov  r24, r25\n\t"
        "neg  r24\n\t"
        "cp   r24, r5\n\t"
        "brge 34f\n\t"
        "clr  r19\n\t"
        "rjmp 38f\n"
        "34:\n\t"
        "ldd  r22, Y+14\n\t"
        "ldd  r23, Y+15\n\t"
        "ldd  r24, Y+16\n\t"
        // v > f for v >= 0, v < -f (v + f < 0, no overflow) for v < 0
        "sbrc r5, 7\n\t"
        "rjmp 33f\n\t"
        "cp   r22, r2\n\t"
        "cpc  r23, r3\n\t"
        "cpc  r24, r4\n\t"
        "cpc  r25, r5\n\t"
        "brlt 36f\n\t"
        "clr  r19\n\t"
        "rjmp 38f\n"
        "33:\n\t"
        "movw r18, r2\n\t"
        "movw r20, r4\n\t"
        "add  r18, r22\n\t"
        "adc  r19, r23\n\t"
        "adc  r20, r24\n\t"
        "adc  r21, r25\n\t"
        "brmi 37f\n\t"
        "clr  r19\n\t"
        "rjmp 38f\n"
        "35:\n\t"  // |u| >= 2^26
        "ldd  r22, Y+14\n\t"
        "ldd  r23, Y+15\n\t"
        "ldd  r24, Y+16\n\t"
        "ldd  r25, Y+17\n\t"
        "sbrc r5, 7\n\t"
        "rjmp 37f\n"
        "36:\n\t"
        "andi r22, 0xE0\n\t"
        "movw r2, r22\n\t"
        "movw r4, r24\n\t"
        "ldi  r19, 1\n\t"
        "rjmp 38f\n"
        "37:\n\t"
        "andi r22, 0xE0\n\t"
        "com  r25\n\t"
        "com  r24\n\t"
        "com  r23\n\t"
        "neg  r22\n\t"
        "sbci r23, 0xFF\n\t"
        "sbci r24, 0xFF\n\t"
        "sbci r25, 0xFF\n\t"
        "movw r2, r22\n\t"
        "movw r4, r24\n\t"
        "ldi  r19, 0xFF\n"
        "38:\n\t"
        // w stored at &c (r7:r6) unless held: clipped (r19 != 0) and the candidate (r17..r14)
        // moving w the way it was clipped (below w at &c for +1, above it for -1)
        "movw r26, r6\n\t"
        "tst  r19\n\t"
        "breq 40f\n\t"
        "ld   r18, X+\n\t"  // (ld keeps the flags: the compare with w byte by byte)
        "cp   r14, r18\n\t"
        "ld   r18, X+\n\t"
        "cpc  r15, r18\n\t"
        "ld   r18, X+\n\t"
        "cpc  r16, r18\n\t"
        "ld   r18, X\n\t"
        "cpc  r17, r18\n\t"
        "sbrc r19, 7\n\t"
        "rjmp 39f\n\t"
        "brlt 41f\n\t"
        "rjmp 42f\n"
        "39:\n\t"
        "breq 41f\n\t"
        "brge 41f\n"
        "42:\n\t"
        "movw r26, r6\n"
        "40:\n\t"
        "st   X+, r14\n\t"
        "st   X+, r15\n\t"
        "st   X+, r16\n\t"
        "st   X, r17\n"
        "41:\n\t"
        "clr  r1\n\t"
        "ret\n\t");
}

WRIST_TIMED __attribute__((naked)) LawOut smc_law(const gen::Params&, const Tables&, AxisControl&, const AxisRef&,
                                                  Angle, Rate, Sigma&) {
    __asm__ volatile(
        WRIST_ASM_SMC_CHECK("wrist_smc_law_c")
        WRIST_ASM_SMC_SAVE
        "movw r28, r24\n\t"
        "movw r6, r20\n\t"
        "movw r30, r22\n\t"
        "ld   r24, Z\n\t"
        "ldd  r25, Z+1\n\t"
        "movw r30, r18\n\t"
        "call %x[law]\n\t"
        "mov  r22, r19\n\t"
        "andi r22, 1\n\t"
        "movw r18, r2\n\t"
        "movw r20, r4\n\t"
        WRIST_ASM_SMC_RESTORE
        "ret\n\t"
        :
        : [law] "i"(&smc_law_axis));
}

// Both axes (smc_law2 in control.h: its conventions): &p r25:r24, &t r23:r22, c r21:r20, ref
// r19:r18, e r17:r16, force r15:r14, sigma r13:r12; the flag back in r24. The check once, then only
// the registers its caller keeps saved; for axis 1 the stack holds t.tanh, &ref[1], &force[0] and
// &e[1] (pushed in that order) across axis 0's steps. Off the path to the C++ (the ABI's: it keeps
// more than the caller asks).
static_assert(offsetof(AxisEstimator, theta) == 0 && offsetof(AxisEstimator, omega) == 4 &&
                  sizeof(AxisRef) == 12 && sizeof(Force) == 4 && sizeof(Sigma) == 4,
              "the pair's offsets and strides");
WRIST_TIMED __attribute__((naked, used)) void smc_law2_asm() {
    __asm__ volatile(
        WRIST_ASM_SMC_CHECK("wrist_smc_law2_c")
        "push r2\n\t"
        "push r3\n\t"
        "push r28\n\t"
        "push r29\n\t"
        "movw r28, r24\n\t"
        "movw r6, r20\n\t"
        "movw r8, r12\n\t"
        "movw r30, r22\n\t"
        "ld   r24, Z\n\t"
        "ldd  r25, Z+1\n\t"
        "push r24\n\t"
        "push r25\n\t"
        "movw r26, r18\n\t"
        "adiw r26, 12\n\t"
        "push r26\n\t"
        "push r27\n\t"
        "push r14\n\t"
        "push r15\n\t"
        "movw r26, r16\n\t"
        "subi r16, lo8(-(%[se]))\n\t"
        "sbci r17, hi8(-(%[se]))\n\t"
        "push r16\n\t"
        "push r17\n\t"
        WRIST_ASM_SMC_LOAD_EST
        "movw r30, r18\n\t"
        "call %x[law]\n\t"
        "pop  r27\n\t"  // axis 1: its estimate
        "pop  r26\n\t"
        WRIST_ASM_SMC_LOAD_EST
        "pop  r27\n\t"  // force[0]
        "pop  r26\n\t"
        "st   X+, r2\n\t"
        "st   X+, r3\n\t"
        "st   X+, r4\n\t"
        "st   X+, r5\n\t"
        "movw r20, r8\n\t"  // &sigma[1], &c[1]
        "subi r20, lo8(-4)\n\t"
        "sbci r21, hi8(-4)\n\t"
        "movw r8, r20\n\t"
        "movw r20, r6\n\t"
        "subi r20, lo8(-(%[sc]))\n\t"
        "sbci r21, hi8(-(%[sc]))\n\t"
        "movw r6, r20\n\t"
        "pop  r31\n\t"  // &ref[1]
        "pop  r30\n\t"
        "pop  r25\n\t"  // t.tanh
        "pop  r24\n\t"
        "push r26\n\t"  // &force[1], axis 0's side across axis 1's steps
        "push r27\n\t"
        "push r19\n\t"
        "call %x[law]\n\t"
        "pop  r18\n\t"
        "pop  r27\n\t"
        "pop  r26\n\t"
        "st   X+, r2\n\t"
        "st   X+, r3\n\t"
        "st   X+, r4\n\t"
        "st   X, r5\n\t"
        "or   r19, r18\n\t"  // clipped: either side nonzero (1 or -1: bit 0)
        "mov  r24, r19\n\t"
        "andi r24, 1\n\t"
        "pop  r29\n\t"
        "pop  r28\n\t"
        "pop  r3\n\t"
        "pop  r2\n\t"
        "ret\n\t"
        :
        : [law] "i"(&smc_law_axis), [se] "n"(sizeof(AxisEstimator)), [sc] "n"(sizeof(AxisControl)));
}
#undef WRIST_ASM_MULH16
#undef WRIST_ASM_MULS16
#undef WRIST_ASM_HI16_ROUND
#undef WRIST_ASM_SAT_LOW
#undef WRIST_ASM_TWO_SCALE
#undef WRIST_ASM_RSHR8_CARRY
#undef WRIST_ASM_SMC_CHECK
#undef WRIST_ASM_SMC_SAVE
#undef WRIST_ASM_SMC_RESTORE
#undef WRIST_ASM_SMC_LOAD_EST

}  // namespace wrist
#endif  // __AVR__
