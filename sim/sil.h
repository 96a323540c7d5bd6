/* Lockstep software-in-the-loop: the firmware core (native build) drives the C++ plant through
 * its real output, step targets per motor -> spool positions -> tendon tensions, in simulated
 * time: control at 1 kHz, the plant integrated by RK4 `substeps` times per tick, a camera model.
 */
#ifndef WRIST_SIM_SIL_H
#define WRIST_SIM_SIL_H
#include <stdint.h>
#include "plant.h"
#ifdef __cplusplus
extern "C" {
#endif
#if defined(__GNUC__)
#pragma GCC visibility push(default)
#endif

typedef struct wr_camera {
    int ideal;          /* 1: the true angle every tick, no latency, no noise */
    double rate_hz;     /* realistic: frames per second */
    double latency_s;   /* capture -> delivery to the controller */
    double noise_rad;   /* standard deviation of the angle noise, per axis */
    double phase_s;     /* time of the first capture */
    uint64_t seed;
} wr_camera;

typedef struct wr_sil {
    int controller;           /* wrist::ControllerKind: 0 smc-paper, 1 smc-sgn, 2 smc, 3 pid */
    int substeps;             /* RK4 steps per 1 ms tick */
    int n;                    /* ticks */
    int axes;                 /* 2: both axes; 1: ulnar only (firmware and plant; flexion held at 0) */
    double steps_per_m;       /* motor microsteps per metre of tendon (the plant's side) */
    const int32_t* params;    /* raw parameter block (wristctl.firmware.tables.PARAMS order), NULL: default */
    int nparams;
    const uint16_t* tanh;     /* tables, NULL: the generated defaults */
    const int16_t* dl;
    const int32_t* tmb;
    const double* ref_pos;    /* n x 2 */
    const double* ref_vel;
    const double* ref_acc;
    /* outputs, n rows each; any may be NULL */
    double* theta;            /* n x 2 true angle at the tick */
    double* omega;            /* n x 2 */
    double* u;                /* n x 2 commanded force */
    double* u_plant;          /* n x 2 force the tendons apply at the tick */
    double* sigma;            /* n x 2 */
    double* measured;         /* n x 2 camera sample delivered at this tick (NaN: none) */
    double* estimate;         /* n x 2 */
    double* est_omega;        /* n x 2 */
    double* tensions;         /* n x 4 plant tensions at the tick */
    double* tensions_cmd;     /* n x 4 the firmware's tensions */
    int32_t* steps;           /* n x 4 step targets */
    uint8_t* flags;           /* n */
    int actuation_delay;      /* ticks the motors move later than the tick after their targets' (0..2; the Mega: 2) */
} wr_sil;

/* 0: ok; 1: bad arguments; 2: the plant diverged (non-finite state). */
int wr_sil_run(const wr_plant* plant, const wr_camera* camera, wr_sil* run);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif
#ifdef __cplusplus
}
#endif
#endif
