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

/* ---- parts shared by several compensators ----------------------------------------------- */

/* The common safety bounds of every compensator ([compensator] table). */
typedef struct {
    double fe_max;    /* |e2| above this is a fault (N) */
    double pos_max;   /* |position| above this is a fault (m) */
    double limit;     /* |u_c| <= limit (V) */
    int32_t apply;    /* 0: decide everything but output u_c = 0 */
} milrig_guard;

/* A second-order section, direct form II transposed (same recursion as scipy.signal.sosfilt). */
typedef struct {
    double b0, b1, b2, a1, a2;
} milrig_biquad;

/* Motion estimation from the stroke position (velocity, predicted and low-passed acceleration). */
typedef struct {
    double period;             /* control period T (s) */
    milrig_biquad vel;         /* velocity low-pass H_v */
    milrig_biquad acc;         /* acceleration low-pass H_a */
    int32_t n_weights;         /* M, 1..MILRIG_MAX_WEIGHTS */
    double weights[MILRIG_MAX_WEIGHTS]; /* a_pred = sum_j weights[j] v[k-j], newest first */
} milrig_estimator_params;

typedef struct {
    int32_t primed;            /* 0: no previous position (start, after a fault) */
    double p_prev, v_prev;
    double vz1, vz2, az1, az2; /* biquad states */
    int32_t v_head;            /* ring of the last n_weights velocities: index of the newest */
    double v_buf[MILRIG_MAX_WEIGHTS];
} milrig_estimator_state;

/* The paper's Rule 1 window and Rule 2 spike detection. */
#define MILRIG_DETECT_COMPLETE 0       /* window + threshold + envelope (also kind "none") */
#define MILRIG_DETECT_PROFILE_ONLY 1   /* threshold + envelope, no window */
#define MILRIG_DETECT_THRESHOLD_ONLY 2 /* threshold alone */

typedef struct {
    double horizon;            /* T_T (s) */
    int32_t extension;         /* samples the window is held after v changes sign */
    int32_t detect_mode;       /* MILRIG_DETECT_* */
    double threshold;          /* F_T (N) */
    int32_t n_envelope;        /* N, 1..MILRIG_MAX_ENVELOPE */
    double envelope[MILRIG_MAX_ENVELOPE]; /* G_T(1..N) (N per envelope step) */
    int32_t stride;            /* D: samples per envelope step; N * D <= MILRIG_MAX_ENVELOPE */
    double spike_sign;         /* sign of e2 a positive-to-negative reversal produces (-1/+1) */
} milrig_detector_params;

typedef struct {
    int32_t held;              /* window: direction remembered from the last active raw window */
    int32_t count;             /* window: extension samples used since the sign change */
    int32_t fe_head;           /* ring of the last N D + 1 errors: index of the newest */
    int32_t filled;            /* valid entries in it */
    double fe_buf[MILRIG_MAX_ENVELOPE + 1];
} milrig_detector_state;

/* The drive as the compensator knows it (datasheet model, control/drive.py). */
typedef struct {
    double k;                  /* force per command volt K_f G_a (N/V) */
    double a;                  /* current-loop pole exp(-2 pi f_c T), in [0, 1) */
    int32_t delay;             /* computation delay d (samples), 0..MILRIG_MAX_DELAY */
} milrig_drive;

/* The harm guard (control/harm.py): a gain lambda in [0, 1] on the force target of shaped and
 * predictive, adapted from the regression of the low-passed e2 on the compensator's high- and
 * low-passed full-gain force. */
typedef struct {
    double harm_hp;            /* high-pass pole exp(-2 pi f_h T), in [0, 1) */
    double harm_mu;            /* correlations' forgetting factor exp(-T / tau_r), in (0, 1] */
    double harm_step;          /* T / tau_l: lambda's step at |beta| = 1 */
    int32_t harm_on;           /* 0: lambda stays 1 */
    milrig_biquad harm_lp;     /* the low-pass on both signals */
} milrig_harm;

typedef struct {
    int32_t hist_head;         /* ring of the last delay + 1 full-gain targets */
    double hist[MILRIG_MAX_DELAY + 1];
    double c_prev;             /* c of the last sample (N) */
    double ch;                 /* c high-passed (N) */
    double cz1, cz2;           /* the low-pass's states on c_h */
    double ez1, ez2;           /* the low-pass's states on e2 */
    double rec, rcc;           /* the correlations R_ec, R_cc (N^2) */
    double lam;                /* the gain lambda */
    int32_t primed;            /* 0: the high-pass restarts from the next sample */
} milrig_harm_state;

/* ---- paper.c: the paper's compensator ----------------------------------------------------- */

/* The kinds of the paper's compensator (Table 1) are params: kind "none" has act = 0 (u_c = 0,
 * estimation, window and detection computed as diagnostics); complete, profile-only and
 * threshold-only have act = 1 and the detector mode above. */
typedef struct {
    int32_t act;               /* 1: may trigger and output u_c; 0: diagnostics only */
    milrig_estimator_params est;
    milrig_detector_params det;
    /* Coulomb step, re-trigger buffer, two-step mode */
    int32_t steps;             /* 1 or 2 */
    double step;               /* dU: Coulomb step (V) */
    double step1;              /* dU1: first step of two-step mode (V) */
    double step2_threshold;    /* |e2| level whose downward crossing fires step 2 (N) */
    int32_t buffer;            /* minimum samples between triggers */
    int32_t step2_delay;       /* > 0: step 2 this many samples after step 1 */
    milrig_guard guard;
    /* after a fault: a direction the clear velocity estimate contradicts is reset */
    int32_t resync;            /* samples of contradiction before the reset (0: off) */
    double resync_velocity;    /* |v| a contradiction needs (m/s) */
    int32_t resync_window;     /* samples after a fault during which the check runs */
    int32_t always;            /* 1: the check runs at every sample (resync_always) */
} milrig_paper_params;

typedef struct {
    milrig_estimator_state est;
    milrig_detector_state det;
    int32_t direction;         /* estimated friction direction s_hat (-1/0/+1) */
    int32_t age;               /* samples since the last trigger (saturates at buffer) */
    int32_t phase;             /* two-step: 0 idle, 1 wait |e2| >= F_2, 2 wait |e2| < F_2 */
    double level;              /* Coulomb feed-forward s_hat dU / 2 (V) */
    double extra;              /* two-step overshoot still applied (V) */
    double u;                  /* last output (V) */
    double v, a_pred, a_lpf;   /* last estimates (held on a fault) */
    int32_t after_fault;       /* samples sane since a fault (the check runs), -1: not running */
    int32_t contradicted;      /* samples the clear velocity has contradicted the direction */
} milrig_paper_state;

int milrig_paper_init(const milrig_paper_params *p, milrig_paper_state *s);
void milrig_paper_step(const milrig_paper_params *p, milrig_paper_state *s,
                       const milrig_obs *obs, milrig_out *out);
void milrig_paper_run(const milrig_paper_params *p, milrig_paper_state *s, long n,
                      const milrig_obs *obs, milrig_out *out);

/* ---- coulomb.c: Coulomb feed-forward with a hysteresis dead-band --------------------------- */

typedef struct {
    milrig_estimator_params est; /* the velocity estimate (2 weights; accelerations unused) */
    double level;              /* F_+ / (K_f G_a) (V): the level for v > 0 */
    double level_neg;          /* F_- / (K_f G_a) (V): the level for v < 0 */
    double vdb;                /* dead-band half-width v_db (m/s) */
    int32_t pos_on;            /* 1: the level varies along the stroke (m(p) computed) */
    double pos_start;          /* p_0 (m): s = 0 */
    double pos_inv_span;       /* 1 / L (1/m) */
    double pos_trend;          /* a_1, of 2 s - 1 */
    double pos_sin;            /* a_2, of sin 2 pi s */
    double pos_cos;            /* a_3, of cos 2 pi s */
    milrig_guard guard;
} milrig_coulomb_params;

typedef struct {
    milrig_estimator_state est;
    int32_t direction;         /* s_hat */
    double u;                  /* last output (V) */
    double v;                  /* last velocity estimate (m/s) */
} milrig_coulomb_state;

int milrig_coulomb_init(const milrig_coulomb_params *p, milrig_coulomb_state *s);
void milrig_coulomb_step(const milrig_coulomb_params *p, milrig_coulomb_state *s,
                         const milrig_obs *obs, milrig_out *out);
void milrig_coulomb_run(const milrig_coulomb_params *p, milrig_coulomb_state *s, long n,
                        const milrig_obs *obs, milrig_out *out);

/* ---- lugre.c: LuGre observer feed-forward ----------------------------------------------- */

typedef struct {
    milrig_estimator_params est; /* the velocity estimate; est.period is the observer's T */
    double fc;                 /* Coulomb level F_c (N) */
    double fs;                 /* static level F_s (N) */
    double vs;                 /* Stribeck velocity v_s (m/s) */
    double sigma0;             /* bristle stiffness (N/m) */
    double sigma1;             /* bristle damping (N s/m) */
    double sigma2;             /* viscous coefficient (N s/m) */
    double volts_per_newton;   /* 1 / (K_f G_a) (V/N) */
    double up;                 /* the levels' factor for v >= 0, 2 / (1 + r) */
    double down;               /* the levels' factor for v < 0, 2 r / (1 + r) */
    int32_t pos_on;            /* 1: the level varies along the stroke (m(p) computed) */
    double pos_start;          /* p_0 (m): s = 0 */
    double pos_inv_span;       /* 1 / L (1/m) */
    double pos_trend;          /* a_1, of 2 s - 1 */
    double pos_sin;            /* a_2, of sin 2 pi s */
    double pos_cos;            /* a_3, of cos 2 pi s */
    milrig_guard guard;
} milrig_lugre_params;

typedef struct {
    milrig_estimator_state est;
    double z;                  /* z_hat, estimated bristle deflection (m) */
    double u;                  /* last output (V) */
    double v;                  /* last velocity estimate (m/s) */
} milrig_lugre_state;

int milrig_lugre_init(const milrig_lugre_params *p, milrig_lugre_state *s);
void milrig_lugre_step(const milrig_lugre_params *p, milrig_lugre_state *s,
                       const milrig_obs *obs, milrig_out *out);
void milrig_lugre_run(const milrig_lugre_params *p, milrig_lugre_state *s, long n,
                      const milrig_obs *obs, milrig_out *out);

/* ---- dob.c: disturbance observer -------------------------------------------------------- */

typedef struct {
    double gain;               /* nominal plant: K_f G_a (N/V) */
    double a;                  /* lag pole exp(-2 pi f_c T), in [0, 1) */
    double b;                  /* Q pole exp(-w_q T), in [0, 1) */
    int32_t delay;             /* samples from a command to the drive, 0..MILRIG_MAX_DELAY */
    milrig_guard guard;
} milrig_dob_params;

typedef struct {
    int32_t primed;            /* 0: start-up or after a fault */
    double xn;                 /* nominal force x_n (N) */
    double q1;                 /* Q filter's first stage (N) */
    double dhat;               /* d_hat (N) */
    int32_t hist_head;         /* ring of the last delay + 1 commands: index of the newest */
    double hist[MILRIG_MAX_DELAY + 1];
    double u;                  /* last output (V) */
} milrig_dob_state;

int milrig_dob_init(const milrig_dob_params *p, milrig_dob_state *s);
void milrig_dob_step(const milrig_dob_params *p, milrig_dob_state *s, const milrig_obs *obs,
                     milrig_out *out);
void milrig_dob_run(const milrig_dob_params *p, milrig_dob_state *s, long n,
                    const milrig_obs *obs, milrig_out *out);

/* ---- shaped.c: the paper's trigger, a learnt step shaped for the drive --------------------- */

typedef struct {
    milrig_estimator_params est;
    milrig_detector_params det; /* detect_mode = MILRIG_DETECT_COMPLETE */
    int32_t buffer;            /* minimum samples between triggers */
    int32_t n_profile;         /* N_p, 1..MILRIG_MAX_PROFILE */
    double prof0[MILRIG_MAX_PROFILE]; /* initial step profile r[0..N_p-1] (a step: all 1) */
    milrig_drive drive;
    int32_t n_fit;             /* positions in the centred velocity fit, 1..MILRIG_MAX_FIT */
    double wc[MILRIG_MAX_FIT]; /* centred velocity from the last n_fit positions, newest first */
    double fc0;                /* initial Coulomb level (N) */
    double mu;                 /* RLS forgetting factor per sample, in (0, 1] */
    int32_t adapt;             /* 0: keep fc0 */
    double speed;              /* |centred velocity| at least this to learn F_c (m/s) */
    double fc_max;             /* Coulomb level bound (N) */
    double learn;              /* ILC gain gamma */
    double rho;                /* per-sample decay of the level's deviation after the profile */
    milrig_guard guard;
    /* the paper's fault rules, as in milrig_paper_params */
    int32_t resync;
    double resync_velocity;
    int32_t resync_window;
    int32_t always;
    milrig_harm harm;          /* the harm guard */
} milrig_shaped_params;

typedef struct {
    milrig_estimator_state est;
    milrig_detector_state det;
    int32_t direction;
    int32_t age;
    int32_t buf_head;          /* ring of the last n_fit positions */
    double buf[MILRIG_MAX_FIT];
    int32_t primed;
    int32_t ys_head;           /* ring of the force observer y of the last n_fit / 2 + 1 samples */
    double ys[MILRIG_MAX_FIT / 2 + 1];
    double fm;                 /* motor force model F_m_hat(t_k) (N) */
    int32_t line_head;         /* ring of the commands u[k-1] .. u[k-1-d] */
    double line[MILRIG_MAX_DELAY + 1];
    double th1, th0;           /* RLS: Coulomb level (N), offset (N) */
    double p11, p10, p00;      /* RLS covariance */
    double g;                  /* own force model at t_{k+H-1} (N) */
    double prof[MILRIG_MAX_PROFILE]; /* learnt profile r[0..N_p-1] */
    int32_t errs_head;         /* ring of this event's errors */
    double errs[MILRIG_MAX_PROFILE];
    int32_t m;                 /* samples since the last trigger (saturates at N_p + H) */
    double start;              /* normalised level when the last trigger came */
    double lvl;                /* normalised level now */
    double u, v, a_pred, a_lpf;
    int32_t after_fault;       /* samples sane since a fault (resync check runs), -1: not */
    int32_t contradicted;      /* samples the clear velocity has contradicted the direction */
    milrig_harm_state harm;    /* the harm guard's state */
} milrig_shaped_state;

int milrig_shaped_init(const milrig_shaped_params *p, milrig_shaped_state *s);
void milrig_shaped_step(const milrig_shaped_params *p, milrig_shaped_state *s,
                        const milrig_obs *obs, milrig_out *out);
void milrig_shaped_run(const milrig_shaped_params *p, milrig_shaped_state *s, long n,
                       const milrig_obs *obs, milrig_out *out);

/* ---- predictive.c: predicted Dahl friction, a bank of models, the drive's inverse ---------- */

typedef struct {
    milrig_drive drive;
    int32_t n_fits;            /* fit windows, 1..MILRIG_MAX_FITS */
    int32_t fit_len[MILRIG_MAX_FITS]; /* positions in each fit, 1..MILRIG_MAX_FIT */
    double wp[MILRIG_MAX_FIT_WEIGHTS]; /* each fit's weights (position at t_{k+H}), one after
                                          the other, newest first */
    int32_t n_wv;              /* samples of the velocity and acceleration fits (diagnostics) */
    double wv[MILRIG_MAX_FIT]; /* velocity at t_k, newest first */
    double wa[MILRIG_MAX_FIT]; /* acceleration at t_k, newest first */
    int32_t n_models;          /* models in the bank, 1..MILRIG_MAX_MODELS */
    double lam[MILRIG_MAX_MODELS];  /* each model's transition length (m) */
    int32_t model_fit[MILRIG_MAX_MODELS]; /* each model's fit window */
    int32_t first;             /* the model chosen at start-up */
    double fc0;                /* initial Coulomb level (N) */
    double mu;                 /* RLS and residual forgetting factor per sample, in (0, 1] */
    double alpha;              /* high-pass pole exp(-2 pi f_h T) */
    int32_t adapt;             /* 0: keep fc0 and the first model */
    double fc_max;             /* Coulomb level bound (N) */
    double hyst;               /* |phi| beyond which the direction diagnostic flips */
    milrig_guard guard;
    milrig_harm harm;          /* the harm guard */
} milrig_predictive_params;

typedef struct {
    int32_t buf_head;          /* ring of the last positions (the longest fit's length) */
    double buf[MILRIG_MAX_FIT];
    int32_t primed;            /* 0: refill the history from the next sane sample */
    double fit_pi[MILRIG_MAX_FITS];   /* each fit's predicted position of the last sample */
    double fit_dpi[MILRIG_MAX_FITS];  /* its last increment */
    double ph[MILRIG_MAX_MODELS];     /* each model's Dahl state predicted for t_{k+H} */
    int32_t hist_head;         /* the models' rings of their last delay + 1 predictions */
    double hist[MILRIG_MAX_MODEL_HISTORY]; /* model m's ring at [m (delay + 1), ...) */
    double hp[MILRIG_MAX_MODELS];     /* high-passed Dahl state at t_k */
    double th1[MILRIG_MAX_MODELS];    /* RLS: Coulomb level (N) */
    double p11[MILRIG_MAX_MODELS];    /* RLS variance */
    double res[MILRIG_MAX_MODELS];    /* weighted squared a-priori error (N^2) */
    double y;                  /* force observer y = F_m_hat - x of the last sample (N) */
    double yh;                 /* y high-passed (N) */
    int32_t best;              /* the chosen model */
    double g;                  /* own force model at t_{k+H-1} (N) */
    double fm;                 /* motor force model F_m_hat(t_k) (N) */
    int32_t line_head;         /* ring of the commands u[k-1] .. u[k-1-d] */
    double line[MILRIG_MAX_DELAY + 1];
    int32_t direction;
    double u, v, a;
    milrig_harm_state harm;    /* the harm guard's state */
} milrig_predictive_state;

int milrig_predictive_init(const milrig_predictive_params *p, milrig_predictive_state *s);
void milrig_predictive_step(const milrig_predictive_params *p, milrig_predictive_state *s,
                            const milrig_obs *obs, milrig_out *out);
void milrig_predictive_run(const milrig_predictive_params *p, milrig_predictive_state *s,
                           long n, const milrig_obs *obs, milrig_out *out);

/* ---- dither.c: a periodic dither command ---------------------------------------------------- */

/* Waveforms of the dither (control/dither.py WAVEFORMS), each of peak 1. */
#define MILRIG_WAVE_SINE 0
#define MILRIG_WAVE_SQUARE 1
#define MILRIG_WAVE_TRIANGLE 2
#define MILRIG_DITHER_MIN_PERIOD 4 /* samples per dither period at least (control/dither.py) */

typedef struct {
    milrig_estimator_params est; /* the velocity estimate (2 weights; accelerations unused) */
    int32_t cycle;             /* N: samples per dither period, >= MILRIG_DITHER_MIN_PERIOD */
    int32_t waveform;          /* MILRIG_WAVE_* */
    double amplitude;          /* A_u: peak of the dither command (V) */
    double vfade;              /* v_f: |v_hat| at which a faded dither is gone (m/s); 0: no fade */
    milrig_guard guard;
} milrig_dither_params;

typedef struct {
    milrig_estimator_state est;
    int32_t count;             /* n: the sample counter, 0 .. cycle - 1 */
    double u;                  /* last output (V) */
    double v;                  /* last velocity estimate (m/s) */
} milrig_dither_state;

int milrig_dither_init(const milrig_dither_params *p, milrig_dither_state *s);
void milrig_dither_step(const milrig_dither_params *p, milrig_dither_state *s,
                        const milrig_obs *obs, milrig_out *out);
void milrig_dither_run(const milrig_dither_params *p, milrig_dither_state *s, long n,
                       const milrig_obs *obs, milrig_out *out);

#ifdef __cplusplus
}
#endif

#endif /* MILRIG_H */
