/*
 * paper.c - the paper's friction compensator (Eamcharoenying, Hillis & Darling: Coulomb friction
 * compensation with a zero-velocity-crossing estimator, sections 4, 5 and 7), in C99.
 *
 * The C twin of the Python kernel control/paper.py (composing control/estimation.py, window.py,
 * detector.py, compensation.py; the fault rule of control/interface.py); a test drives both with the same streams
 * and requires bit-equal outputs, so keep the order of every floating-point operation as it is
 * there (the shared parts are in milrig_parts.h). Per sample k, with T = params.est.period:
 *
 *   estimation  v_raw = (p[k] - p[k-1]) / T   (first sample, and after a fault: v_raw = v[k-1])
 *               v = H_v(v_raw),  a_lpf = H_a((v - v[k-1]) / T),  a_pred = sum_j w_j v[k-j]
 *   Rule 1      for a in (a_pred, a_lpf): T0 = -v / a; w(a) = sgn v if 0 < T0 < T_T, else 0;
 *               window = w(a_pred) or else w(a_lpf); held `extension` samples after v changes sign
 *   Rule 2      direction d (the window, or sgn(s e2) without a window); detect when
 *               d s e2[k] >= F_T and d s (e2[k-n+1] - e2[k-n]) >= G_T(n) for n = 1..N
 *   step        a detection d asks for the new friction direction n = -d; it triggers when the
 *               buffer has expired and n differs from s_hat: u_c = n dU / 2 (one step), or
 *               n dU / 2 + sgn(n - s_hat) (dU1 - dU) |n - s_hat| / 2 until |e2| falls back
 *               below F_2 (two steps); |u_c| <= guard.limit.
 *
 * Compile without fast-math and without FP contraction (-ffp-contract=off) for bit-equality.
 */
#include "milrig_parts.h"

int milrig_paper_init(const milrig_paper_params *p, milrig_paper_state *s)
{
    if (p == 0 || s == 0) {
        return MILRIG_EPARAMS;
    }
    if (!(p->act == 0 || p->act == 1) || !milrig__estimator_ok(&p->est) ||
        !milrig__detector_ok(&p->det) || !(p->steps == 1 || p->steps == 2) ||
        !isfinite(p->step) || !isfinite(p->step1) || !isfinite(p->step2_threshold) ||
        p->buffer < 0 || p->step2_delay < 0 || !milrig__guard_ok(&p->guard) || p->resync < 0 ||
        p->resync_window < 0 || !(p->resync_velocity >= 0.0) || !isfinite(p->resync_velocity)) {
        return MILRIG_EPARAMS;
    }
    milrig__estimator_init(&s->est);
    milrig__detector_init(&s->det);
    s->direction = 0;
    s->age = p->buffer;
    s->phase = 0;
    s->level = 0.0;
    s->extra = 0.0;
    s->u = 0.0;
    s->v = 0.0;
    s->a_pred = 0.0;
    s->a_lpf = 0.0;
    s->after_fault = -1;
    s->contradicted = 0;
    return MILRIG_OK;
}

/* u_c: u limited to +-limit, or 0 in detection-only tests (apply = 0). */
static double compensation_output(const milrig_paper_params *p, double u)
{
    if (u > p->guard.limit) {
        u = p->guard.limit;
    } else if (u < -p->guard.limit) {
        u = -p->guard.limit;
    }
    if (p->guard.apply == 0) {
        u = 0.0;
    }
    return u;
}

/* Coulomb step, buffer, two-step mode (control/compensation.py: step). Returns the trigger. */
static int32_t compensation_step(const milrig_paper_params *p, milrig_paper_state *s,
                                 int32_t want, double fe)
{
    int32_t age = (s->age < p->buffer) ? s->age + 1 : p->buffer;
    int32_t direction = s->direction, phase = s->phase, triggered = 0;
    double level = s->level, extra = s->extra, u;
    if (want != 0 && want != direction && age >= p->buffer) {
        int32_t change = want - direction;
        double mag = (double)(change < 0 ? -change : change) / 2.0;
        direction = want;
        level = (double)want * p->step / 2.0;
        if (p->steps == 2) {
            extra = (change > 0 ? 1.0 : -1.0) * (p->step1 - p->step) * mag;
            phase = fabs(fe) >= p->step2_threshold ? 2 : 1;
        }
        age = 0;
        triggered = want;
    } else if (p->step2_delay > 0) {
        if (phase != 0 && age >= p->step2_delay) {
            phase = 0;
            extra = 0.0;
        }
    } else if (phase == 1) {
        if (fabs(fe) >= p->step2_threshold) {
            phase = 2;
        }
    } else if (phase == 2 && fabs(fe) < p->step2_threshold) {
        phase = 0;
        extra = 0.0;
    }
    if (phase != 0 && age >= p->buffer) { /* step 2 not fired within the buffer: fire it now */
        phase = 0;
        extra = 0.0;
    }
    u = compensation_output(p, level + extra);
    s->direction = direction;
    s->age = age;
    s->phase = phase;
    s->level = level;
    s->extra = extra;
    s->u = u;
    return triggered;
}

/* A plain Coulomb step to dir: no two-step overshoot (the velocity, not a spike, says that the
 * friction has turned); the buffer is not consulted and a running one is cleared, so the spike
 * of the next reversal may fire at once. Returns the trigger. */
static int32_t compensation_reset(const milrig_paper_params *p, milrig_paper_state *s, int32_t dir)
{
    const int32_t triggered = dir != s->direction ? dir : 0;
    s->level = (double)dir * p->step / 2.0;
    const double u = compensation_output(p, s->level);
    s->direction = dir;
    s->age = p->buffer;
    s->phase = 0;
    s->extra = 0.0;
    s->u = u;
    return triggered;
}

/* Samples in a row that the clear velocity has contradicted the known direction (resync rule). */
static int32_t contradicted(const milrig_paper_params *p, const milrig_paper_state *s,
                            const milrig_obs *obs, double v, int32_t want, int32_t running)
{
    return milrig__contradiction(s->contradicted, s->direction, v, p->resync_velocity, want,
                                 (obs->armed != 0 && p->act != 0) ? 1 : 0, running);
}

void milrig_paper_step(const milrig_paper_params *p, milrig_paper_state *s,
                       const milrig_obs *obs, milrig_out *out)
{
    const double fe = obs->e2;
    double v, a_pred, a_lpf;
    int32_t w, d, want, trig;
    if (!milrig__sane(&p->guard, obs)) {
        /* fault: hold the output, forget the detector's history */
        milrig__detector_reset(&s->det);
        /* the output held; time still passes for the re-trigger buffer */
        s->age = (s->age < p->buffer) ? s->age + 1 : p->buffer;
        /* a fault can only hide a reversal from a compensator that knows the direction */
        s->after_fault = milrig__resync_running(p->resync, p->resync_window, s->direction);
        if (milrig__position_sane(&p->guard, obs)) {
            /* a load-cell fault: the motion estimate goes on, the direction may be reset */
            milrig__estimate(&p->est, &s->est, obs->position, &v, &a_pred, &a_lpf);
            s->contradicted = contradicted(p, s, obs, v, 0, s->after_fault);
            s->v = v;
            s->a_pred = a_pred;
            s->a_lpf = a_lpf;
            trig = 0;
            if (s->after_fault >= 0 && s->contradicted >= p->resync) {
                trig = compensation_reset(p, s, v > 0.0 ? 1 : -1);
                s->contradicted = 0;
            }
            milrig__out(out, s->u, trig, 1, 0, 0, v, a_pred, a_lpf);
            return;
        }
        s->est.primed = 0;   /* re-primed: it restarts cleanly */
        s->contradicted = 0;
        milrig__out(out, s->u, 0, 1, 0, 0, s->v, s->a_pred, s->a_lpf);
        return;
    }
    milrig__estimate(&p->est, &s->est, obs->position, &v, &a_pred, &a_lpf);
    w = milrig__window(&p->det, &s->det, v, a_pred, a_lpf);
    d = milrig__detect(&p->det, &s->det, fe, w);
    want = (obs->armed != 0 && p->act != 0) ? -d : 0;
    if (milrig__resync_check(&s->after_fault, &s->contradicted, s->direction, v, want,
                             (obs->armed != 0 && p->act != 0) ? 1 : 0, p->resync,
                             p->resync_velocity, p->resync_window, p->always)) {
        /* a step answering no spike: the buffer does not apply */
        trig = compensation_reset(p, s, v > 0.0 ? 1 : -1);
        s->contradicted = 0;
        s->v = v;
        s->a_pred = a_pred;
        s->a_lpf = a_lpf;
        milrig__out(out, s->u, trig, 0, w, d, v, a_pred, a_lpf);
        return;
    }
    trig = compensation_step(p, s, want, fe);
    s->v = v;
    s->a_pred = a_pred;
    s->a_lpf = a_lpf;
    milrig__out(out, s->u, trig, 0, w, d, v, a_pred, a_lpf);
}

void milrig_paper_run(const milrig_paper_params *p, milrig_paper_state *s, long n,
                      const milrig_obs *obs, milrig_out *out)
{
    long k;
    for (k = 0; k < n; ++k) {
        milrig_paper_step(p, s, &obs[k], &out[k]);
    }
}
