/*
 * shaped.c - the paper's trigger, then a Coulomb step shaped for the drive, its profile and size
 * learnt online (kind shaped), in C99.
 *
 * The C twin of control/shaped.py; keep the order of every floating-point operation as it is
 * there (a test requires bit-equal outputs). Per sample k, H = delay + 1:
 *
 *   detection  the paper's: estimation, Rule 1 window, Rule 2 detection (milrig_parts.h), the
 *              re-trigger buffer; a detection d asks for the new friction direction -d
 *   profile    at a trigger to direction s from the normalised level l_0 the level follows
 *              l_0 + (s - l_0) r[m], m = 0 .. N_p - 1, then decays to s by rho per sample;
 *              when an event that flipped the direction is complete, each r[m] learns
 *              r[m] += clip(gamma e2[k_t + m + H] / (F_c (s - l_0)), +-gamma), |r| <= 4
 *   level F_c  RLS with forgetting of the force observer y = F_m_hat - x (delayed to the centre
 *              of the fit) on the sign of the centred polynomial velocity, when it is fast enough
 *              and after each update the Q-filter r[m] <- (r[m-1] + 2 r[m] + r[m+1]) / 4
 *   output     u_c through the drive's inverse to the target lambda F_c l (armed, applied),
 *              clamped; lambda the harm guard's gain (milrig_parts.h), the profile learning
 *              with gamma lambda^2
 *
 * Faults: the paper's rules - output held, detector history cleared, nothing learnt, the
 * event in progress abandoned, time passing for the buffer; the motion estimate goes on while
 * the stroke reads, else re-primed; during a fault, resync_window after it (or always) a
 * direction the clear velocity contradicts for resync samples is reset to its sign (a plain
 * step of the level, the buffer cleared); the positions are refilled from the next sane
 * sample; the drive's force model keeps following the (finite) commands.
 */
#include "milrig_parts.h"

int milrig_shaped_init(const milrig_shaped_params *p, milrig_shaped_state *s)
{
    int i;
    if (p == 0 || s == 0) {
        return MILRIG_EPARAMS;
    }
    if (!milrig__estimator_ok(&p->est) || !milrig__detector_ok(&p->det) ||
        p->det.detect_mode != MILRIG_DETECT_COMPLETE || p->buffer < 0 || p->n_profile < 1 ||
        p->n_profile > MILRIG_MAX_PROFILE || !milrig__finite_all(p->prof0, p->n_profile) ||
        !milrig__drive_ok(&p->drive) || p->n_fit < 1 || p->n_fit > MILRIG_MAX_FIT ||
        !milrig__finite_all(p->wc, p->n_fit) || !isfinite(p->fc0) || !(p->mu > 0.0) ||
        !(p->mu <= 1.0) || !(p->adapt == 0 || p->adapt == 1) || !isfinite(p->speed) ||
        !isfinite(p->fc_max) || !isfinite(p->learn) || !isfinite(p->rho) ||
        !milrig__guard_ok(&p->guard) || !milrig__harm_ok(&p->harm)) {
        return MILRIG_EPARAMS;
    }
    milrig__estimator_init(&s->est);
    milrig__detector_init(&s->det);
    s->direction = 0;
    s->age = p->buffer;
    s->buf_head = 0;
    milrig__zero(s->buf, MILRIG_MAX_FIT);
    s->primed = 0;
    s->ys_head = 0;
    milrig__zero(s->ys, MILRIG_MAX_FIT / 2 + 1);
    s->fm = 0.0;
    s->line_head = 0;
    milrig__zero(s->line, MILRIG_MAX_DELAY + 1);
    s->th1 = p->fc0;
    s->th0 = 0.0;
    s->p11 = MILRIG_RLS_PRIOR_LEVEL;
    s->p10 = 0.0;
    s->p00 = MILRIG_RLS_PRIOR_OFFSET;
    s->g = 0.0;
    milrig__zero(s->prof, MILRIG_MAX_PROFILE);
    for (i = 0; i < p->n_profile; ++i) {
        s->prof[i] = p->prof0[i];
    }
    s->errs_head = 0;
    milrig__zero(s->errs, MILRIG_MAX_PROFILE);
    s->m = p->n_profile + p->drive.delay + 1;
    s->start = 0.0;
    s->lvl = 0.0;
    s->u = 0.0;
    s->v = 0.0;
    s->a_pred = 0.0;
    s->a_lpf = 0.0;
    s->after_fault = -1;
    s->contradicted = 0;
    milrig__harm_init(&s->harm);
    return MILRIG_OK;
}

/* The paper's velocity reset: the direction sgn(v) at once, a plain step (the level jumps, no
 * profile, nothing learnt), the buffer cleared. Returns the trigger. */
static int32_t shaped_reset(const milrig_shaped_params *p, milrig_shaped_state *s, double v)
{
    const int32_t d = v > 0.0 ? 1 : -1;
    const int32_t trig = d != s->direction ? d : 0;
    s->direction = d;
    s->lvl = (double)d;
    s->start = (double)d;
    s->age = p->buffer;
    s->contradicted = 0;
    return trig;
}

/* The learnt profile: each r[j] from the error it caused (errs newest first: r[j]'s error is
 * entry n_p - 1 - j), learn the guarded gain gamma lambda^2; then the Q-filter
 * r[m] <- (r[m-1] + 2 r[m] + r[m+1]) / 4, the end values repeated (shaped._smooth). */
static void learn_profile(const milrig_shaped_params *p, milrig_shaped_state *s, double gain,
                          double learn)
{
    const int n_p = p->n_profile;
    double lo, cur;
    int j;
    for (j = 0; j < n_p; ++j) {
        double dr = gain * milrig__at(s->errs, s->errs_head, n_p, n_p - 1 - j);
        double r;
        if (dr > learn) {
            dr = learn;
        } else if (dr < -learn) {
            dr = -learn;
        }
        r = s->prof[j] + dr;
        if (r > MILRIG_PROFILE_MAX) {
            r = MILRIG_PROFILE_MAX;
        } else if (r < -MILRIG_PROFILE_MAX) {
            r = -MILRIG_PROFILE_MAX;
        }
        s->prof[j] = r;
    }
    lo = s->prof[0];
    for (j = 0; j < n_p; ++j) {
        const double hi = j < n_p - 1 ? s->prof[j + 1] : s->prof[n_p - 1];
        cur = s->prof[j];
        s->prof[j] = 0.25 * lo + 0.5 * cur + 0.25 * hi;
        lo = cur;
    }
}

void milrig_shaped_step(const milrig_shaped_params *p, milrig_shaped_state *s,
                        const milrig_obs *obs, milrig_out *out)
{
    const int n_p = p->n_profile, h = p->drive.delay + 1, n_ys = p->n_fit / 2 + 1;
    const double fe = obs->e2;
    double v, a_pred, a_lpf, y, target, u, dir;
    int32_t w, d, want, reset, trig = 0;
    s->fm = milrig__force_model(&p->drive, s->fm, s->line, &s->line_head, obs->u);
    s->age = s->age < p->buffer ? s->age + 1 : p->buffer;   /* time passes, faults or not */
    if (!milrig__sane(&p->guard, obs)) {
        const int32_t running =
            milrig__resync_running(p->resync, p->resync_window, s->direction);
        milrig__detector_reset(&s->det);
        s->primed = 0;
        s->m = n_p + h;
        s->after_fault = running;
        milrig__harm_unprime(&s->harm);
        if (milrig__position_sane(&p->guard, obs)) {
            milrig__estimate(&p->est, &s->est, obs->position, &v, &a_pred, &a_lpf);
            s->contradicted = milrig__contradiction(s->contradicted, s->direction, v,
                                                    p->resync_velocity, 0, obs->armed, running);
            if (running >= 0 && s->contradicted >= p->resync) {
                trig = shaped_reset(p, s, v);
            }
            s->v = v;
            s->a_pred = a_pred;
            s->a_lpf = a_lpf;
        } else {
            s->est.primed = 0;
            s->contradicted = 0;
        }
        milrig__out(out, s->u, trig, 1, 0, 0, s->v, s->a_pred, s->th1);
        return;
    }
    /* the paper's detection */
    milrig__estimate(&p->est, &s->est, obs->position, &v, &a_pred, &a_lpf);
    w = milrig__window(&p->det, &s->det, v, a_pred, a_lpf);
    d = milrig__detect(&p->det, &s->det, fe, w);
    want = obs->armed != 0 ? -d : 0;
    /* the paper's resync after a fault (or always) */
    reset = milrig__resync_check(&s->after_fault, &s->contradicted, s->direction, v, want,
                                 obs->armed, p->resync, p->resync_velocity, p->resync_window,
                                 p->always);
    if (reset != 0) {
        trig = shaped_reset(p, s, v);
        s->m = n_p + h;
    } else if (want != 0 && want != s->direction && s->age >= p->buffer) {
        s->direction = want;
        s->age = 0;
        trig = want;
        s->m = 0;
        s->start = s->lvl;
    }
    dir = (double)s->direction;
    /* the learnt profile: record this event's error, learn from it when it is complete */
    if (s->m < n_p + h) {
        /* the guard slows a faded compensator */
        const double learn = p->learn * milrig__harm_trust(&p->harm, &s->harm);
        if (s->m >= h) {
            milrig__push(s->errs, &s->errs_head, n_p, fe);
        }
        if (s->m == n_p + h - 1 && dir * (dir - s->start) > 1.0 && learn > 0.0 &&
            s->th1 > MILRIG_LEVEL_MIN) {
            learn_profile(p, s, learn / (s->th1 * (dir - s->start)), learn);
        }
        s->m += 1;
    }
    /* this sample's normalised level (for t_{k+H}): the profile, then back to the direction */
    if (s->m - 1 < n_p) {
        s->lvl = s->start + (dir - s->start) * s->prof[s->m - 1];
    } else {
        s->lvl = dir + (s->lvl - dir) * p->rho;
    }
    /* the Coulomb level: y (delayed to the fit's centre) against the centred velocity's sign */
    if (s->primed == 0) {
        milrig__fill(s->buf, &s->buf_head, p->n_fit, obs->position);
    } else {
        milrig__push(s->buf, &s->buf_head, p->n_fit, obs->position);
    }
    y = isfinite(obs->x) ? s->fm - obs->x : NAN;
    milrig__push(s->ys, &s->ys_head, n_ys, y);
    if (p->adapt != 0 && s->primed != 0) {
        const double vc = milrig__dot(p->wc, p->n_fit, s->buf, s->buf_head, p->n_fit);
        const double yc = milrig__at(s->ys, s->ys_head, n_ys, n_ys - 1);
        if (fabs(vc) >= p->speed && isfinite(yc)) {
            double th[2], cov[3];
            th[0] = s->th1;
            th[1] = s->th0;
            cov[0] = s->p11;
            cov[1] = s->p10;
            cov[2] = s->p00;
            (void)milrig__rls(th, cov, vc > 0.0 ? 1.0 : -1.0, yc, p->mu, p->fc_max);
            s->th1 = th[0];
            s->th0 = th[1];
            s->p11 = cov[0];
            s->p10 = cov[1];
            s->p00 = cov[2];
        }
    }
    /* the step, through the drive's inverse, scaled by the harm guard's gain */
    target = (obs->armed != 0 && p->guard.apply != 0) ? s->th1 * s->lvl : 0.0;
    u = milrig__inverse(&p->drive, &s->g, milrig__harm_gain(&p->harm, &s->harm) * target,
                        p->guard.limit);
    u = milrig__clamp(&p->guard, u);
    milrig__harm_step(&p->harm, &s->harm, h, fe, target);
    s->primed = 1;
    s->u = u;
    s->v = v;
    s->a_pred = a_pred;
    s->a_lpf = a_lpf;
    milrig__out(out, u, trig, 0, w, d, v, a_pred, s->th1);
}

void milrig_shaped_run(const milrig_shaped_params *p, milrig_shaped_state *s, long n,
                       const milrig_obs *obs, milrig_out *out)
{
    long k;
    for (k = 0; k < n; ++k) {
        milrig_shaped_step(p, s, &obs[k], &out[k]);
    }
}
