/* milrig_kinds.h - the structs and functions of milrig's compensators, generated from
 * milrig/export/cparams.py (`make c-header`); do not edit. Included by milrig.h. */

#ifndef MILRIG_KINDS_H
#define MILRIG_KINDS_H

/* ---- parts shared by several compensators ---------------------------------------------------- */

/* A second-order section, direct form II transposed (same recursion as scipy.signal.sosfilt). */
typedef struct {
    double b0;
    double b1;
    double b2;
    double a1;
    double a2;
} milrig_biquad;

/* The common safety bounds of every compensator ([compensator] table). */
typedef struct {
    double fe_max;              /* fault bound on |e2| (N) */
    double pos_max;             /* fault bound on |position| (m) */
    double limit;               /* output limit |u_c| (V) */
    int32_t apply;              /* 0: decide but output u_c = 0 */
} milrig_guard;

/* Motion estimation from the stroke position (velocity, predicted and low-passed acceleration). */
typedef struct {
    double period;              /* control period T (s) */
    milrig_biquad vel;          /* velocity low-pass H_v (biquad) */
    milrig_biquad acc;          /* acceleration low-pass H_a (biquad) */
    int32_t n_weights;          /* prediction window M (samples) */
    double weights[MILRIG_MAX_WEIGHTS]; /* prediction weights w_j, newest first (1/s) */
} milrig_estimator_params;

typedef struct {
    int32_t primed;             /* 0: no previous position (start, after a fault) */
    double p_prev;
    double v_prev;
    double vz1;                 /* biquad states */
    double vz2;                 /* biquad states */
    double az1;                 /* biquad states */
    double az2;                 /* biquad states */
    int32_t v_head;             /* ring of the last n_weights velocities: index of the newest */
    double v_buf[MILRIG_MAX_WEIGHTS];
} milrig_estimator_state;

/* The paper's Rule 1 window and Rule 2 spike detection. */
typedef struct {
    double horizon;             /* T_T, Rule 1 horizon (s) */
    int32_t extension;          /* window extension after a sign change (samples) */
    int32_t detect_mode;        /* MILRIG_DETECT_* detector mode */
    double threshold;           /* F_T, Rule 2 threshold (N) */
    int32_t n_envelope;         /* envelope length N */
    double envelope[MILRIG_MAX_ENVELOPE]; /* G_T(1..N) (N per envelope step) */
    int32_t stride;             /* D: samples per envelope step */
    double spike_sign;          /* sign of e2 at a positive-to-negative reversal */
} milrig_detector_params;

typedef struct {
    int32_t held;               /* window: direction remembered from the last active raw window */
    int32_t count;              /* window: extension samples used since the sign change */
    int32_t fe_head;            /* ring of the last N D + 1 errors: index of the newest */
    int32_t filled;             /* valid entries in it */
    double fe_buf[MILRIG_MAX_ENVELOPE + 1];
} milrig_detector_state;

/* The drive as the compensator knows it (datasheet model, control/drive.py). */
typedef struct {
    double k;                   /* force per command volt K_f G_a (N/V) */
    double a;                   /* current-loop pole exp(-2 pi f_c T) */
    int32_t delay;              /* computation delay d (samples) */
} milrig_drive;

/* The harm guard (control/harm.py): a gain lambda in [0, 1] on the force target of shaped and
 * predictive, adapted from the regression of the low-passed e2 on the compensator's high- and
 * low-passed full-gain force. */
typedef struct {
    double harm_hp;             /* harm guard: high-pass pole exp(-2 pi f_h T) */
    double harm_mu;             /* harm guard: correlations' forgetting factor exp(-T / tau_r) */
    double harm_step;           /* harm guard: lambda's step T / tau_l at |beta| = 1 */
    int32_t harm_on;            /* harm guard: 1 on, 0: lambda stays 1 */
    milrig_biquad harm_lp;      /* harm guard: low-pass on both signals (biquad) */
} milrig_harm;

typedef struct {
    int32_t hist_head;          /* ring of the last delay + 1 full-gain targets */
    double hist[MILRIG_MAX_DELAY + 1];
    double c_prev;              /* c of the last sample (N) */
    double ch;                  /* c high-passed (N) */
    double cz1;                 /* the low-pass's states on c_h */
    double cz2;                 /* the low-pass's states on c_h */
    double ez1;                 /* the low-pass's states on e2 */
    double ez2;                 /* the low-pass's states on e2 */
    double rec;                 /* the correlations R_ec, R_cc (N^2) */
    double rcc;                 /* the correlations R_ec, R_cc (N^2) */
    double lam;                 /* the gain lambda */
    int32_t primed;             /* 0: the high-pass restarts from the next sample */
} milrig_harm_state;

/* ---- paper.c: the paper's compensator -------------------------------------------------------- */

/* The kinds of the paper's compensator (Table 1) are params: kind "none" has act = 0 (u_c = 0,
 * estimation, window and detection computed as diagnostics); complete, profile-only and
 * threshold-only have act = 1 and a detector mode MILRIG_DETECT_*. */
typedef struct {
    int32_t act;                /* 1: may trigger and output u_c; 0: diagnostics only (kind none) */
    milrig_estimator_params est;
    milrig_detector_params det;
    int32_t steps;              /* 1: one step; 2: two-step mode */
    double step;                /* Coulomb step dU (V) */
    double step1;               /* first step dU1 of two-step mode (V) */
    double step2_threshold;     /* |e2| level whose downward crossing fires step 2 (N) */
    int32_t buffer;             /* minimum samples between triggers */
    int32_t step2_delay;        /* > 0: step 2 this many samples after step 1 */
    milrig_guard guard;
    /* after a fault: samples of contradiction before the direction is reset */
    int32_t resync;
    double resync_velocity;     /* |v| a contradiction needs (m/s) */
    int32_t resync_window;      /* samples after a fault during which the check runs */
    int32_t always;             /* 1: that check runs at every sample */
} milrig_paper_params;

typedef struct {
    milrig_estimator_state est;
    milrig_detector_state det;
    int32_t direction;          /* estimated friction direction s_hat (-1/0/+1) */
    int32_t age;                /* samples since the last trigger (saturates at buffer) */
    int32_t phase;              /* two-step: 0 idle, 1 wait |e2| >= F_2, 2 wait |e2| < F_2 */
    double level;               /* Coulomb feed-forward s_hat dU / 2 (V) */
    double extra;               /* two-step overshoot still applied (V) */
    double u;                   /* last output (V) */
    double v;                   /* last estimates (held on a fault) */
    double a_pred;              /* last estimates (held on a fault) */
    double a_lpf;               /* last estimates (held on a fault) */
    int32_t after_fault;        /* samples sane since a fault (the check runs), -1: not running */
    int32_t contradicted;       /* samples the clear velocity has contradicted the direction */
} milrig_paper_state;

int milrig_paper_init(const milrig_paper_params *p, milrig_paper_state *s);
void milrig_paper_step(const milrig_paper_params *p, milrig_paper_state *s,
    const milrig_obs *obs, milrig_out *out);
void milrig_paper_run(const milrig_paper_params *p, milrig_paper_state *s, long n,
    const milrig_obs *obs, milrig_out *out);

/* ---- coulomb.c: Coulomb feed-forward with a hysteresis dead-band ----------------------------- */

typedef struct {
    milrig_estimator_params est;
    double level;               /* F_+ / (K_f G_a), the level for v > 0 (V) */
    double level_neg;           /* F_- / (K_f G_a), the level for v < 0 (V) */
    double vdb;                 /* dead-band half-width v_db (m/s) */
    int32_t pos_on;             /* 1: the level varies along the stroke (m(p) computed) */
    double pos_start;           /* p_0, the position of s = 0 (m) */
    double pos_inv_span;        /* 1 / L, L the span of s = 0 to 1 (1/m) */
    double pos_trend;           /* a_1, of 2 s - 1 */
    double pos_sin;             /* a_2, of sin 2 pi s */
    double pos_cos;             /* a_3, of cos 2 pi s */
    milrig_guard guard;
} milrig_coulomb_params;

typedef struct {
    milrig_estimator_state est;
    int32_t direction;          /* s_hat */
    double u;                   /* last output (V) */
    double v;                   /* last velocity estimate (m/s) */
} milrig_coulomb_state;

int milrig_coulomb_init(const milrig_coulomb_params *p, milrig_coulomb_state *s);
void milrig_coulomb_step(const milrig_coulomb_params *p, milrig_coulomb_state *s,
    const milrig_obs *obs, milrig_out *out);
void milrig_coulomb_run(const milrig_coulomb_params *p, milrig_coulomb_state *s, long n,
    const milrig_obs *obs, milrig_out *out);

/* ---- lugre.c: LuGre observer feed-forward ---------------------------------------------------- */

typedef struct {
    milrig_estimator_params est;
    double fc;                  /* Coulomb level F_c (N) */
    double fs;                  /* static level F_s (N) */
    double vs;                  /* Stribeck velocity v_s (m/s) */
    double sigma0;              /* bristle stiffness sigma_0 (N/m) */
    double sigma1;              /* bristle damping sigma_1 (N s/m) */
    double sigma2;              /* viscous coefficient sigma_2 (N s/m) */
    double volts_per_newton;    /* 1 / (K_f G_a) (V/N) */
    double up;                  /* the levels' factor for v >= 0, 2 / (1 + r) */
    double down;                /* the levels' factor for v < 0, 2 r / (1 + r) */
    int32_t pos_on;             /* 1: the level varies along the stroke (m(p) computed) */
    double pos_start;           /* p_0, the position of s = 0 (m) */
    double pos_inv_span;        /* 1 / L, L the span of s = 0 to 1 (1/m) */
    double pos_trend;           /* a_1, of 2 s - 1 */
    double pos_sin;             /* a_2, of sin 2 pi s */
    double pos_cos;             /* a_3, of cos 2 pi s */
    milrig_guard guard;
} milrig_lugre_params;

typedef struct {
    milrig_estimator_state est;
    double z;                   /* z_hat, estimated bristle deflection (m) */
    double u;                   /* last output (V) */
    double v;                   /* last velocity estimate (m/s) */
} milrig_lugre_state;

int milrig_lugre_init(const milrig_lugre_params *p, milrig_lugre_state *s);
void milrig_lugre_step(const milrig_lugre_params *p, milrig_lugre_state *s,
    const milrig_obs *obs, milrig_out *out);
void milrig_lugre_run(const milrig_lugre_params *p, milrig_lugre_state *s, long n,
    const milrig_obs *obs, milrig_out *out);

/* ---- dob.c: disturbance observer ------------------------------------------------------------- */

typedef struct {
    double gain;                /* nominal plant K_f G_a (N/V) */
    double a;                   /* lag pole exp(-2 pi f_c T) */
    double b;                   /* Q pole exp(-w_q T) */
    int32_t delay;              /* samples from a command to the drive */
    milrig_guard guard;
} milrig_dob_params;

typedef struct {
    int32_t primed;             /* 0: start-up or after a fault */
    double xn;                  /* nominal force x_n (N) */
    double q1;                  /* Q filter's first stage (N) */
    double dhat;                /* d_hat (N) */
    int32_t hist_head;          /* ring of the last delay + 1 commands: index of the newest */
    double hist[MILRIG_MAX_DELAY + 1];
    double u;                   /* last output (V) */
} milrig_dob_state;

int milrig_dob_init(const milrig_dob_params *p, milrig_dob_state *s);
void milrig_dob_step(const milrig_dob_params *p, milrig_dob_state *s,
    const milrig_obs *obs, milrig_out *out);
void milrig_dob_run(const milrig_dob_params *p, milrig_dob_state *s, long n,
    const milrig_obs *obs, milrig_out *out);

/* ---- shaped.c: the paper's trigger, a learnt step shaped for the drive ----------------------- */

typedef struct {
    milrig_estimator_params est;
    milrig_detector_params det;
    int32_t buffer;             /* minimum samples between triggers */
    int32_t n_profile;          /* samples N_p of the learnt step profile */
    double prof0[MILRIG_MAX_PROFILE]; /* initial step profile r[m] (a step: 1) */
    milrig_drive drive;         /* the drive's datasheet model */
    int32_t n_fit;              /* positions in the centred velocity fit */
    double wc[MILRIG_MAX_FIT];  /* centred velocity fit weights, newest first (1/s) */
    double fc0;                 /* initial Coulomb level (N) */
    double mu;                  /* RLS forgetting factor per sample */
    int32_t adapt;              /* 0: keep fc0 */
    double speed;               /* |centred velocity| to learn the Coulomb level (m/s) */
    double fc_max;              /* Coulomb level bound (N) */
    double learn;               /* learnt profile's gain gamma */
    double rho;                 /* per-sample decay of the level after the profile */
    milrig_guard guard;
    /* after a fault: samples of contradiction before the direction is reset */
    int32_t resync;
    double resync_velocity;     /* |v| a contradiction needs (m/s) */
    int32_t resync_window;      /* samples after a fault during which the check runs */
    int32_t always;             /* 1: that check runs at every sample */
    milrig_harm harm;
} milrig_shaped_params;

typedef struct {
    milrig_estimator_state est;
    milrig_detector_state det;
    int32_t direction;
    int32_t age;
    int32_t buf_head;           /* ring of the last n_fit positions */
    double buf[MILRIG_MAX_FIT];
    int32_t primed;
    int32_t ys_head;            /* ring of the force observer y of the last n_fit / 2 + 1 samples */
    double ys[MILRIG_MAX_FIT / 2 + 1];
    double fm;                  /* motor force model F_m_hat(t_k) (N) */
    int32_t line_head;          /* ring of the commands u[k-1] .. u[k-1-d] */
    double line[MILRIG_MAX_DELAY + 1];
    double th1;                 /* RLS: Coulomb level (N) */
    double th0;                 /* RLS: offset (N) */
    double p11;                 /* RLS covariance */
    double p10;                 /* RLS covariance */
    double p00;                 /* RLS covariance */
    double g;                   /* own force model at t_{k+H-1} (N) */
    double prof[MILRIG_MAX_PROFILE]; /* learnt profile r[0..N_p-1] */
    int32_t errs_head;          /* ring of this event's errors */
    double errs[MILRIG_MAX_PROFILE];
    int32_t m;                  /* samples since the last trigger (saturates at N_p + H) */
    double start;               /* normalised level when the last trigger came */
    double lvl;                 /* normalised level now */
    double u;
    double v;
    double a_pred;
    double a_lpf;
    int32_t after_fault;        /* samples sane since a fault (resync check runs), -1: not */
    int32_t contradicted;       /* samples the clear velocity has contradicted the direction */
    milrig_harm_state harm;     /* the harm guard's state */
} milrig_shaped_state;

int milrig_shaped_init(const milrig_shaped_params *p, milrig_shaped_state *s);
void milrig_shaped_step(const milrig_shaped_params *p, milrig_shaped_state *s,
    const milrig_obs *obs, milrig_out *out);
void milrig_shaped_run(const milrig_shaped_params *p, milrig_shaped_state *s, long n,
    const milrig_obs *obs, milrig_out *out);

/* ---- predictive.c: predicted Dahl friction, a bank of models, the drive's inverse ------------ */

typedef struct {
    milrig_drive drive;         /* the drive's datasheet model */
    int32_t n_fits;             /* fit windows */
    int32_t fit_len[MILRIG_MAX_FITS]; /* positions in each fit */
    double wp[MILRIG_MAX_FIT_WEIGHTS]; /* the fits' weights (position at t_{k+H}), newest first */
    int32_t n_wv;               /* samples of the velocity and acceleration fits */
    double wv[MILRIG_MAX_FIT];  /* velocity fit weights (1/s) */
    double wa[MILRIG_MAX_FIT];  /* acceleration fit weights (1/s2) */
    int32_t n_models;           /* models in the bank */
    double lam[MILRIG_MAX_MODELS]; /* transition length lambda of each model (m) */
    int32_t model_fit[MILRIG_MAX_MODELS]; /* fit window of each model */
    int32_t first;              /* the model chosen at start-up */
    double fc0;                 /* initial Coulomb level (N) */
    double mu;                  /* RLS and residual forgetting factor per sample */
    double alpha;               /* high-pass pole exp(-2 pi f_h T) */
    int32_t adapt;              /* 0: keep fc0 and the first model */
    double fc_max;              /* Coulomb level bound (N) */
    double hyst;                /* |phi| beyond which the direction diagnostic flips */
    milrig_guard guard;
    milrig_harm harm;
} milrig_predictive_params;

typedef struct {
    int32_t buf_head;           /* ring of the last positions (the longest fit's length) */
    double buf[MILRIG_MAX_FIT];
    int32_t primed;             /* 0: refill the history from the next sane sample */
    double fit_pi[MILRIG_MAX_FITS]; /* each fit's predicted position of the last sample */
    double fit_dpi[MILRIG_MAX_FITS]; /* its last increment */
    double ph[MILRIG_MAX_MODELS]; /* each model's Dahl state predicted for t_{k+H} */
    int32_t hist_head;          /* the models' rings of their last delay + 1 predictions */
    /* model m's ring at [m (delay + 1), (m + 1) (delay + 1)) */
    double hist[MILRIG_MAX_MODEL_HISTORY];
    double hp[MILRIG_MAX_MODELS]; /* high-passed Dahl state at t_k */
    double th1[MILRIG_MAX_MODELS]; /* RLS: Coulomb level (N) */
    double p11[MILRIG_MAX_MODELS]; /* RLS variance */
    double res[MILRIG_MAX_MODELS]; /* weighted squared a-priori error (N^2) */
    double y;                   /* force observer y = F_m_hat - x of the last sample (N) */
    double yh;                  /* y high-passed (N) */
    int32_t best;               /* the chosen model */
    double g;                   /* own force model at t_{k+H-1} (N) */
    double fm;                  /* motor force model F_m_hat(t_k) (N) */
    int32_t line_head;          /* ring of the commands u[k-1] .. u[k-1-d] */
    double line[MILRIG_MAX_DELAY + 1];
    int32_t direction;          /* estimated friction direction (-1/0/+1) */
    double u;                   /* last output (V) */
    double v;                   /* last velocity estimate (m/s) */
    double a;                   /* last acceleration estimate (m/s^2) */
    milrig_harm_state harm;     /* the harm guard's state */
} milrig_predictive_state;

int milrig_predictive_init(const milrig_predictive_params *p, milrig_predictive_state *s);
void milrig_predictive_step(const milrig_predictive_params *p, milrig_predictive_state *s,
    const milrig_obs *obs, milrig_out *out);
void milrig_predictive_run(const milrig_predictive_params *p, milrig_predictive_state *s, long n,
    const milrig_obs *obs, milrig_out *out);

/* ---- dither.c: a periodic dither command ----------------------------------------------------- */

typedef struct {
    milrig_estimator_params est;
    int32_t cycle;              /* N: samples per dither period */
    int32_t waveform;           /* MILRIG_WAVE_* dither waveform */
    double amplitude;           /* A_u: peak of the dither command (V) */
    /* v_f: |velocity| at which a faded dither is gone (0: no fade) (m/s) */
    double vfade;
    milrig_guard guard;
} milrig_dither_params;

typedef struct {
    milrig_estimator_state est;
    int32_t count;              /* n: the sample counter, 0 .. cycle - 1 */
    double u;                   /* last output (V) */
    double v;                   /* last velocity estimate (m/s) */
} milrig_dither_state;

int milrig_dither_init(const milrig_dither_params *p, milrig_dither_state *s);
void milrig_dither_step(const milrig_dither_params *p, milrig_dither_state *s,
    const milrig_obs *obs, milrig_out *out);
void milrig_dither_run(const milrig_dither_params *p, milrig_dither_state *s, long n,
    const milrig_obs *obs, milrig_out *out);

#endif /* MILRIG_KINDS_H */
