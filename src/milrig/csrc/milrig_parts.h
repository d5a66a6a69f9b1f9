/*
 * milrig_parts.h - the parts several compensators share, as static inline functions (private to
 * the library's sources; not part of the API).
 *
 * Each is the C twin of a Python kernel (named beside it) with the same floating-point
 * operations in the same order; keep them so (the tests require bit-equal outputs).
 *
 * Ring buffers: a tuple held newest first in Python (t[0] newest) is a ring of n entries here,
 * entry j (0 = newest) at buf[(head + j) mod n]; a push moves head back by one and overwrites
 * the oldest entry.
 */
#ifndef MILRIG_PARTS_H
#define MILRIG_PARTS_H

#include <math.h>

#include "milrig.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

/* Constants of the Python kernels (a test compares them). */
#define MILRIG_RLS_PRIOR_LEVEL 25.0   /* control/drive.py RLS_PRIOR[0] (N^2) */
#define MILRIG_RLS_PRIOR_OFFSET 100.0 /* control/drive.py RLS_PRIOR[1] (N^2) */
#define MILRIG_RLS_P_MAX 500.0        /* control/drive.py RLS_P_MAX = 4 (25 + 100) */
#define MILRIG_PROFILE_MAX 4.0        /* control/shaped.py PROFILE_MAX */
#define MILRIG_LEVEL_MIN 1e-6         /* control/shaped.py th_ok: a Coulomb level to learn with */
#define MILRIG_SWITCH_MARGIN 0.02     /* control/predictive.py SWITCH_MARGIN */
#define MILRIG_HARM_R_MIN 0.01        /* control/harm.py R_MIN (N^2) */
#define MILRIG_HARM_BETA_MAX 1.0      /* control/harm.py BETA_MAX */
#define MILRIG_TWO_PI 6.283185307179586 /* control/dither.py TWO_PI = 2 pi */
#define MILRIG_LEVEL_FLOOR 0.05       /* control/facts.py LEVEL_FLOOR: m(p)'s floor */

/* ---- checks of params (init) ---------------------------------------------------------------- */

static inline int milrig__finite_all(const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static inline int milrig__biquad_ok(const milrig_biquad *c)
{
    return isfinite(c->b0) && isfinite(c->b1) && isfinite(c->b2) && isfinite(c->a1) &&
           isfinite(c->a2);
}

static inline int milrig__guard_ok(const milrig_guard *g)
{
    return g->fe_max > 0.0 && g->pos_max > 0.0 && g->limit > 0.0 && isfinite(g->limit) &&
           (g->apply == 0 || g->apply == 1);
}

static inline int milrig__estimator_ok(const milrig_estimator_params *p)
{
    return p->period > 0.0 && isfinite(p->period) && milrig__biquad_ok(&p->vel) &&
           milrig__biquad_ok(&p->acc) && p->n_weights >= 1 && p->n_weights <= MILRIG_MAX_WEIGHTS &&
           milrig__finite_all(p->weights, p->n_weights);
}

static inline int milrig__detector_ok(const milrig_detector_params *p)
{
    return p->horizon > 0.0 && isfinite(p->horizon) && p->extension >= 0 &&
           p->detect_mode >= MILRIG_DETECT_COMPLETE &&
           p->detect_mode <= MILRIG_DETECT_THRESHOLD_ONLY && isfinite(p->threshold) &&
           p->n_envelope >= 1 && p->n_envelope <= MILRIG_MAX_ENVELOPE && p->stride >= 1 &&
           p->stride <= MILRIG_MAX_ENVELOPE / p->n_envelope &&
           milrig__finite_all(p->envelope, p->n_envelope) &&
           (p->spike_sign == 1.0 || p->spike_sign == -1.0);
}

static inline int milrig__drive_ok(const milrig_drive *p)
{
    return p->k > 0.0 && isfinite(p->k) && p->a >= 0.0 && p->a < 1.0 && p->delay >= 0 &&
           p->delay <= MILRIG_MAX_DELAY;
}

static inline int milrig__harm_ok(const milrig_harm *p)
{
    return p->harm_hp >= 0.0 && p->harm_hp < 1.0 && p->harm_mu > 0.0 && p->harm_mu <= 1.0 &&
           p->harm_step >= 0.0 && isfinite(p->harm_step) && (p->harm_on == 0 || p->harm_on == 1) &&
           milrig__biquad_ok(&p->harm_lp);
}

static inline void milrig__zero(double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        v[i] = 0.0;
    }
}

/* ---- guard (control/interface.py) --------------------------------------------------------- */

/* sane: a usable sample (finite, within the bounds). */
static inline int milrig__sane(const milrig_guard *g, const milrig_obs *obs)
{
    return isfinite(obs->e2) && isfinite(obs->position) && fabs(obs->e2) <= g->fe_max &&
           fabs(obs->position) <= g->pos_max;
}

/* position_sane: is the stroke reading usable? (a load-cell fault leaves the stroke measured) */
static inline int milrig__position_sane(const milrig_guard *g, const milrig_obs *obs)
{
    return isfinite(obs->position) && fabs(obs->position) <= g->pos_max;
}

/* The paper's fault rules: samples in a row (count so far) that the clear velocity estimate v
 * (|v| >= v_min) has contradicted the known direction, nothing else asked (want = 0) by an
 * armed compensator, while the resync rule runs (running >= 0). */
static inline int32_t milrig__contradiction(int32_t count, int32_t direction, double v,
                                            double v_min, int32_t want, int32_t armed,
                                            int32_t running)
{
    const int32_t sv = v > 0.0 ? 1 : -1;
    if (running >= 0 && want == 0 && armed != 0 && fabs(v) >= v_min && direction == -sv) {
        return count + 1;
    }
    return 0;
}

/* On a faulty sample: 0 (the resync rule runs from here) if it is on and the direction is
 * known, else -1 (paper.resync_running). */
static inline int32_t milrig__resync_running(int32_t resync, int32_t window, int32_t direction)
{
    return (resync > 0 && window > 0 && direction != 0) ? 0 : -1;
}

/* The resync rule on a sane sample (paper.resync_check): *after samples sane since a fault (-1:
 * not running), *count samples of contradiction. Returns 1 when the direction is to be set to
 * sgn(v) now (the caller clears *count). */
static inline int32_t milrig__resync_check(int32_t *after, int32_t *count, int32_t direction,
                                           double v, int32_t want, int32_t armed,
                                           int32_t resync, double v_min, int32_t window,
                                           int32_t always)
{
    if (*after < 0 && always == 0) {
        return 0;
    }
    if (*after >= 0) {
        *after += 1;
    }
    *count = milrig__contradiction(*count, direction, v, v_min, want, armed, 0);
    if (*after >= window) {
        *after = -1;
    }
    if (*count >= resync) {
        return 1;
    }
    if (*after < 0 && always == 0) {
        *count = 0;
    }
    return 0;
}

/* m(p): the Coulomb level's multiplier along the stroke (control/facts.py level_multiplier),
 * 1 + a_1 (2 s - 1) + a_2 sin 2 pi s + a_3 cos 2 pi s, s = (p - p_0) / L, floored; 1.0 exactly
 * when on is 0. */
static inline double milrig__level_multiplier(int32_t on, double start, double inv_span,
                                              double a1, double a2, double a3, double p)
{
    double s, w, m;
    if (on == 0) {
        return 1.0;
    }
    s = (p - start) * inv_span;
    w = MILRIG_TWO_PI * s;
    m = 1.0 + a1 * (2.0 * s - 1.0) + a2 * sin(w) + a3 * cos(w);
    return m > MILRIG_LEVEL_FLOOR ? m : MILRIG_LEVEL_FLOOR;
}

/* clamp: u limited to +-limit; a non-finite value becomes 0. */
static inline double milrig__clamp(const milrig_guard *g, double u)
{
    if (!isfinite(u)) {
        return 0.0;
    }
    if (u > g->limit) {
        return g->limit;
    }
    if (u < -g->limit) {
        return -g->limit;
    }
    return u;
}

static inline void milrig__out(milrig_out *out, double u_c, int32_t trigger, int32_t fault,
                               int32_t window, int32_t detect, double velocity,
                               double accel_pred, double accel_lpf)
{
    out->u_c = u_c;
    out->trigger = trigger;
    out->fault = fault;
    out->window = window;
    out->detect = detect;
    out->velocity = velocity;
    out->accel_pred = accel_pred;
    out->accel_lpf = accel_lpf;
}

/* ---- ring buffers (tuples newest first) ------------------------------------------------------ */

static inline void milrig__push(double *buf, int32_t *head, int n, double x)
{
    *head = (*head > 0 ? *head : n) - 1;
    buf[*head] = x;
}

/* Entry j (0 = newest) of a ring of n, j < n. */
static inline double milrig__at(const double *buf, int32_t head, int n, int j)
{
    int i = head + j;
    return buf[i < n ? i : i - n];
}

/* Every entry x (control/tuples.py fill). */
static inline void milrig__fill(double *buf, int32_t *head, int n, double x)
{
    int i;
    for (i = 0; i < n; ++i) {
        buf[i] = x;
    }
    *head = 0;
}

/* sum_{j<m} w[j] entry j, accumulated from j = 0 (control/tuples.py dot; m <= n). */
static inline double milrig__dot(const double *w, int m, const double *buf, int32_t head, int n)
{
    double acc = 0.0;
    int j, first = n - head;
    if (first > m) {
        first = m;
    }
    for (j = 0; j < first; ++j) {
        acc += w[j] * buf[head + j];
    }
    for (; j < m; ++j) {
        acc += w[j] * buf[j - first];
    }
    return acc;
}

/* ---- motion estimation (control/estimation.py) ---------------------------------------------- */

/* One sample of a DF-II-T biquad (biquad_step). */
static inline double milrig__biquad_step(const milrig_biquad *c, double *z1, double *z2, double x)
{
    double y = c->b0 * x + *z1;
    *z1 = c->b1 * x - c->a1 * y + *z2;
    *z2 = c->b2 * x - c->a2 * y;
    return y;
}

/* initial_state */
static inline void milrig__estimator_init(milrig_estimator_state *s)
{
    s->primed = 0;
    s->p_prev = 0.0;
    s->v_prev = 0.0;
    s->vz1 = 0.0;
    s->vz2 = 0.0;
    s->az1 = 0.0;
    s->az2 = 0.0;
    s->v_head = 0;
    milrig__zero(s->v_buf, MILRIG_MAX_WEIGHTS);
}

/* step: advance with a new position sample. */
static inline void milrig__estimate(const milrig_estimator_params *p, milrig_estimator_state *s,
                                    double pos, double *v_out, double *a_pred_out,
                                    double *a_lpf_out)
{
    double v_raw, v, a_raw;
    if (s->primed == 0) { /* no previous position: hold the last velocity (0 at start) */
        v_raw = s->v_prev;
    } else {
        v_raw = (pos - s->p_prev) / p->period;
    }
    v = milrig__biquad_step(&p->vel, &s->vz1, &s->vz2, v_raw);
    a_raw = (v - s->v_prev) / p->period;
    *a_lpf_out = milrig__biquad_step(&p->acc, &s->az1, &s->az2, a_raw);
    milrig__push(s->v_buf, &s->v_head, p->n_weights, v);
    *a_pred_out = milrig__dot(p->weights, p->n_weights, s->v_buf, s->v_head, p->n_weights);
    s->primed = 1;
    s->p_prev = pos;
    s->v_prev = v;
    *v_out = v;
}

/* ---- Rule 1 window (control/window.py) and Rule 2 detector (control/detector.py) ------------ */

static inline void milrig__detector_init(milrig_detector_state *s)
{
    s->held = 0;
    s->count = 0;
    s->fe_head = 0;
    s->filled = 0;
    milrig__zero(s->fe_buf, MILRIG_MAX_ENVELOPE + 1);
}

/* After a fault: window closed, history forgotten (window.WindowState(0, 0), detector.reset). */
static inline void milrig__detector_reset(milrig_detector_state *s)
{
    s->held = 0;
    s->count = 0;
    s->filled = 0;
}

/* raw_window: w(a) of Rule 1 for one acceleration estimate. */
static inline int32_t milrig__raw_window(double horizon, double v, double a)
{
    double t0;
    if (a == 0.0 || v == 0.0) {
        return 0;
    }
    t0 = -v / a;
    if (0.0 < t0 && t0 < horizon) {
        return v > 0.0 ? 1 : -1;
    }
    return 0;
}

/* window.step: Rule 1 with extension. */
static inline int32_t milrig__window(const milrig_detector_params *p, milrig_detector_state *s,
                                     double v, double a_pred, double a_lpf)
{
    int32_t w = milrig__raw_window(p->horizon, v, a_pred);
    int32_t d;
    int crossed;
    if (w == 0) {
        w = milrig__raw_window(p->horizon, v, a_lpf);
    }
    if (w != 0) {
        s->held = w;
        s->count = 0;
        return w;
    }
    d = s->held;
    crossed = (d > 0 && v < 0.0) || (d < 0 && v > 0.0);
    if (d != 0 && crossed && s->count < p->extension) {
        s->count += 1;
        return d;
    }
    s->held = 0;
    s->count = 0;
    return 0;
}

/* detector.step: push FE(i); the detected crossing direction or 0. */
static inline int32_t milrig__detect(const milrig_detector_params *p, milrig_detector_state *s,
                                     double fe, int32_t window)
{
    const int m = p->n_envelope * p->stride + 1;
    int32_t d;
    int n;
    milrig__push(s->fe_buf, &s->fe_head, m, fe);
    s->filled = (s->filled < m) ? s->filled + 1 : m;
    if (p->detect_mode == MILRIG_DETECT_COMPLETE) {
        d = window;
    } else {
        double sf = p->spike_sign * fe;
        d = sf > 0.0 ? 1 : (sf < 0.0 ? -1 : 0);
    }
    if (d == 0 || (double)d * p->spike_sign * fe < p->threshold) {
        return 0;
    }
    if (p->detect_mode == MILRIG_DETECT_THRESHOLD_ONLY) {
        return d;
    }
    if (s->filled < m) {
        return 0;
    }
    /* hist[(n-1) D] - hist[n D] for n = 1..N, hist newest first */
    for (n = 1; n <= p->n_envelope; ++n) {
        double rise = milrig__at(s->fe_buf, s->fe_head, m, (n - 1) * p->stride) -
                      milrig__at(s->fe_buf, s->fe_head, m, n * p->stride);
        if ((double)d * p->spike_sign * rise < p->envelope[n - 1]) {
            return 0;
        }
    }
    return d;
}

/* ---- the drive (control/drive.py) ----------------------------------------------------------- */

/* force_model_step: the motor force model at this sample from the command line (ring of
 * delay + 1 commands, newest first; a non-finite command holds the line). */
static inline double milrig__force_model(const milrig_drive *p, double f, double *line,
                                         int32_t *head, double u_prev)
{
    const int n = p->delay + 1;
    if (isfinite(u_prev)) {
        milrig__push(line, head, n, u_prev);
    }
    return p->a * f + (1.0 - p->a) * p->k * milrig__at(line, *head, n, n - 1);
}

/* inverse_step: the command that brings the compensator's force to target in H samples; g is
 * its model force at t_{k+H-1}, updated. |u| <= limit. */
static inline double milrig__inverse(const milrig_drive *p, double *g, double target, double limit)
{
    double u = (target - p->a * *g) / ((1.0 - p->a) * p->k);
    if (!isfinite(u)) {
        u = 0.0;
    }
    if (u > limit) {
        u = limit;
    } else if (u < -limit) {
        u = -limit;
    }
    *g = p->a * *g + (1.0 - p->a) * p->k * u;
    return u;
}

/* rls_step: RLS of (F_c, offset) = (th[0], th[1]) on y = F_c phi + offset, covariance
 * (p11, p10, p00) = (cov[0], cov[1], cov[2]); F_c in [0, fc_max]. Returns the a-priori error. */
static inline double milrig__rls(double *th, double *cov, double phi, double y, double mu,
                                 double fc_max)
{
    const double th1 = th[0], th0 = th[1], p11 = cov[0], p10 = cov[1], p00 = cov[2];
    double pr1 = p11 * phi + p10;
    double pr0 = p10 * phi + p00;
    double den = mu + phi * pr1 + pr0;
    double k1 = pr1 / den;
    double k0 = pr0 / den;
    double err = y - (th1 * phi + th0);
    double n1 = th1 + k1 * err;
    double n0 = th0 + k0 * err;
    double f = p11 + p00 < MILRIG_RLS_P_MAX ? 1.0 / mu : 1.0;
    double q11 = (p11 - k1 * pr1) * f;
    double q10 = (p10 - k1 * pr0) * f;
    double q00 = (p00 - k0 * pr0) * f;
    if (n1 < 0.0) {
        n1 = 0.0;
    } else if (n1 > fc_max) {
        n1 = fc_max;
    }
    if (!(isfinite(n1) && isfinite(n0) && isfinite(q11) && isfinite(q10) && isfinite(q00) &&
          isfinite(err))) {
        return 0.0;
    }
    th[0] = n1;
    th[1] = n0;
    cov[0] = q11;
    cov[1] = q10;
    cov[2] = q00;
    return err;
}

/* rls1_step: scalar RLS of th on y = th phi (variance p), th in [0, th_max]. Returns the
 * a-priori error. */
static inline double milrig__rls1(double *th, double *p, double phi, double y, double mu,
                                  double th_max)
{
    double pr = *p * phi;
    double k = pr / (mu + phi * pr);
    double err = y - *th * phi;
    double n = *th + k * err;
    double q = (*p - k * pr) * (*p < MILRIG_RLS_P_MAX ? 1.0 / mu : 1.0);
    if (n < 0.0) {
        n = 0.0;
    } else if (n > th_max) {
        n = th_max;
    }
    if (!(isfinite(n) && isfinite(q) && isfinite(err))) {
        return 0.0;
    }
    *th = n;
    *p = q;
    return err;
}

/* ---- the harm guard (control/harm.py) -------------------------------------------------------- */

/* the filters and correlations cleared (at start-up, and after a non-finite update) */
static inline void milrig__harm_clear(milrig_harm_state *s)
{
    s->ch = 0.0;
    s->cz1 = 0.0;
    s->cz2 = 0.0;
    s->ez1 = 0.0;
    s->ez2 = 0.0;
    s->rec = 0.0;
    s->rcc = 0.0;
}

/* initial_state: full gain, nothing correlated. */
static inline void milrig__harm_init(milrig_harm_state *s)
{
    s->hist_head = 0;
    milrig__zero(s->hist, MILRIG_MAX_DELAY + 1);
    s->c_prev = 0.0;
    milrig__harm_clear(s);
    s->lam = 1.0;
    s->primed = 0;
}

/* gain: lambda (1 with the guard off). */
static inline double milrig__harm_gain(const milrig_harm *p, const milrig_harm_state *s)
{
    return p->harm_on != 0 ? s->lam : 1.0;
}

/* trust: lambda^2, how far the compensator's own learning may go on. */
static inline double milrig__harm_trust(const milrig_harm *p, const milrig_harm_state *s)
{
    const double lam = milrig__harm_gain(p, s);
    return lam * lam;
}

/* step: one sample, e2 the force error, target the full-gain force target F*[k]; the ring of
 * the last h = delay + 1 targets gives c[k] = F*[k - h]. A non-finite input holds the state. */
static inline void milrig__harm_step(const milrig_harm *p, milrig_harm_state *s, int h,
                                     double e2, double target)
{
    double c, ch, cl, el, cz1, cz2, ez1, ez2, rec, rcc, lam, beta;
    if (!(isfinite(e2) && isfinite(target))) {
        return;
    }
    c = milrig__at(s->hist, s->hist_head, h, h - 1);
    milrig__push(s->hist, &s->hist_head, h, target);
    ch = s->primed != 0 ? p->harm_hp * (s->ch + c - s->c_prev) : 0.0;
    cz1 = s->cz1;
    cz2 = s->cz2;
    cl = milrig__biquad_step(&p->harm_lp, &cz1, &cz2, ch);
    ez1 = s->ez1;
    ez2 = s->ez2;
    el = milrig__biquad_step(&p->harm_lp, &ez1, &ez2, e2);
    rec = p->harm_mu * s->rec + (1.0 - p->harm_mu) * el * cl;
    rcc = p->harm_mu * s->rcc + (1.0 - p->harm_mu) * cl * cl;
    lam = s->lam;
    if (rcc >= MILRIG_HARM_R_MIN) {
        beta = rec / rcc;
        if (beta > MILRIG_HARM_BETA_MAX) {
            beta = MILRIG_HARM_BETA_MAX;
        } else if (beta < -MILRIG_HARM_BETA_MAX) {
            beta = -MILRIG_HARM_BETA_MAX;
        }
        lam = lam + p->harm_step * beta;
        if (lam > 1.0) {
            lam = 1.0;
        } else if (lam < 0.0) {
            lam = 0.0;
        }
    }
    s->c_prev = c;
    s->primed = 1;
    if (!(isfinite(rec) && isfinite(rcc) && isfinite(lam) && isfinite(cz1) && isfinite(cz2) &&
          isfinite(ez1) && isfinite(ez2))) {
        milrig__harm_clear(s);
        return;
    }
    s->ch = ch;
    s->cz1 = cz1;
    s->cz2 = cz2;
    s->ez1 = ez1;
    s->ez2 = ez2;
    s->rec = rec;
    s->rcc = rcc;
    s->lam = lam;
}

/* unprime: after a fault the high-pass restarts from the next sane sample. */
static inline void milrig__harm_unprime(milrig_harm_state *s)
{
    s->primed = 0;
}

#endif /* MILRIG_PARTS_H */
