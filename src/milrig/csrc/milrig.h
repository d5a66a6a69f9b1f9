/*
 * milrig.h - the friction compensators of milrig as a C99 library for real-time targets.
 *
 * One header, one source file per compensator:
 *
 *     paper.c       the paper's method (kinds none, complete, profile-only, threshold-only)
 *     coulomb.c     Coulomb feed-forward on the sign of the estimated velocity (kind coulomb)
 *     lugre.c       LuGre observer feed-forward (kind lugre)
 *     dob.c         disturbance observer on the force loop (kind dob)
 *     shaped.c      the paper's trigger, a drive-shaped learnt step (kind shaped)
 *     predictive.c  position-predicted Dahl friction through the drive's inverse (kind predictive)
 *     dither.c      a periodic dither command of fixed frequency and amplitude (kind dither)
 *
 * (milrig_parts.h: the parts several of them share, as static inline functions.) No heap, no
 * global state, no I/O: each compensator is a fixed-size params struct (the DERIVED values:
 * filter coefficients, fit weights, envelope per sample, times in samples, fault bounds, output
 * limit), a fixed-size state struct, and two calls:
 *
 *     milrig_<kind>_init(&params, &state)            once (and to reset); checks the params
 *     milrig_<kind>_step(&params, &state, &obs, &out) once per control sample (the config's rate)
 *
 * The arithmetic mirrors the numba kernels of the Python package operation for operation, so
 * outputs are bit-equal to them when compiled without floating-point contraction or fast-math
 * (e.g. gcc/clang: -std=c99 -O2 -ffp-contract=off). The params of a given config are written by
 * `milrig export c` (computed by the same Python code the simulator uses).
 *
 * Units and signs: SI. Force in N, position in m, voltage in V. e2 = z - x is the force error
 * (demand minus load-cell measurement); u is the command sent to the drive at the previous
 * sample; u_c is ADDED to the force controller's output.
 *
 * Faults (every kind): a sample whose e2 or position is not finite, or |e2| > fe_max, or
 * |position| > pos_max, is a fault (kind dob also rejects a non-finite or out-of-range x or u):
 * u_c holds its last value, out.fault = 1, and the compensator recovers by itself when samples
 * are sane again. For any input the output is finite and |u_c| <= params.guard.limit.
 */
#ifndef MILRIG_H
#define MILRIG_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MILRIG_VERSION "0.1.0"

/* Capacity of the fixed-size buffers (compile-time; the params say how much is used, and the
 * per-sample cost depends only on that). A generated milrig_config.c refuses to compile if its
 * params do not fit, and `milrig export` refuses a config beyond these defaults, naming the key.
 * The first two hold every config of the paper's compensator milrig accepts; a small target may
 * lower any of them with -D. */
#ifndef MILRIG_MAX_WEIGHTS
#define MILRIG_MAX_WEIGHTS 1000 /* prediction window: velocity samples in the polynomial fit */
#endif
#ifndef MILRIG_MAX_ENVELOPE
#define MILRIG_MAX_ENVELOPE 512 /* gradient envelope samples N D of Rule 2 */
#endif
#ifndef MILRIG_MAX_DELAY
#define MILRIG_MAX_DELAY 100 /* the drive's computation delay (samples) */
#endif
#ifndef MILRIG_MAX_FIT
#define MILRIG_MAX_FIT 2048 /* positions in one polynomial fit (shaped, predictive) */
#endif
#ifndef MILRIG_MAX_PROFILE
#define MILRIG_MAX_PROFILE 1024 /* samples of shaped's learnt step profile */
#endif
#ifndef MILRIG_MAX_FITS
#define MILRIG_MAX_FITS 8 /* predictive: fit windows */
#endif
#ifndef MILRIG_MAX_FIT_WEIGHTS
#define MILRIG_MAX_FIT_WEIGHTS 4096 /* predictive: weights of all fit windows together */
#endif
#ifndef MILRIG_MAX_MODELS
#define MILRIG_MAX_MODELS 256 /* predictive: models in the bank */
#endif
#ifndef MILRIG_MAX_MODEL_HISTORY
#define MILRIG_MAX_MODEL_HISTORY 4096 /* predictive: models x (delay + 1) predictions kept */
#endif

/* Return codes of init. */
#define MILRIG_OK 0
#define MILRIG_EPARAMS (-1)  /* params out of range: the state is not usable, do not step */

/* One control sample's measurements. */
typedef struct {
    double z;         /* force demand (N) */
    double x;         /* measured load-cell force (N) */
    double e2;        /* force error z - x (N) */
    double position;  /* measured stroke position (m) */
    double u;         /* previous command sent to the drive, u[k-1] (V) */
    int32_t armed;    /* 1: the compensator may act; 0: observe only (warm-up) */
} milrig_obs;

/* One control sample's result (the diagnostics' meaning per kind: docs/compensator.md). */
typedef struct {
    double u_c;         /* compensation voltage to add to the controller output (V) */
    int32_t trigger;    /* new friction direction when it changed this sample (-1/+1), else 0 */
    int32_t fault;      /* 1: this sample was rejected, u_c held */
    int32_t window;     /* paper, shaped: Rule 1 window (-1/0/+1); predictive: direction */
    int32_t detect;     /* paper, shaped: Rule 2 detection direction (-1/0/+1) */
    double velocity;    /* velocity estimate (m/s) */
    double accel_pred;  /* acceleration estimate (m/s^2) */
    double accel_lpf;   /* paper: low-passed acceleration (m/s^2); shaped, predictive: F_c (N) */
} milrig_out;

/* Codes some params take. */
#define MILRIG_DETECT_COMPLETE 0       /* window + threshold + envelope (also kind "none") */
#define MILRIG_DETECT_PROFILE_ONLY 1   /* threshold + envelope, no window */
#define MILRIG_DETECT_THRESHOLD_ONLY 2 /* threshold alone */
/* Waveforms of the dither (control/dither.py WAVEFORMS), each of peak 1. */
#define MILRIG_WAVE_SINE 0
#define MILRIG_WAVE_SQUARE 1
#define MILRIG_WAVE_TRIANGLE 2
#define MILRIG_DITHER_MIN_PERIOD 4 /* samples per dither period at least (control/dither.py) */

/* Each compensator's params and state structs and its three functions, and the parts they
 * share: generated from the one description of them in milrig/export/cparams.py. */
#include "milrig_kinds.h"

#ifdef __cplusplus
}
#endif

#endif /* MILRIG_H */
