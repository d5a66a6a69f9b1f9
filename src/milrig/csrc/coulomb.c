/*
 * coulomb.c - Coulomb friction feed-forward on the sign of the estimated velocity, with a
 * hysteresis dead-band (kind coulomb; Armstrong-Helouvry, Dupont & Canudas de Wit, 1994,
 * "A survey of models, analysis tools and compensation methods for the control of machines
 * with friction", Automatica 30(7)), in C99.
 *
 * The C twin of control/coulomb.py; keep the order of every floating-point operation as it is
 * there (a test requires bit-equal outputs). Per sample k:
 *
 *   v_hat[k] = H_v((p[k] - p[k-1]) / T)                 (milrig_parts.h: milrig__estimate)
 *   s_hat[k] = +1 if v_hat > v_db; -1 if v_hat < -v_db; s_hat[k-1] otherwise
 *   u_c[k]   = clamp(s_hat[k] (L m(p[k]))),  L = level = F_+ / (K_f G_a) if s_hat[k] > 0, else
 *              level_neg = F_- / (K_f G_a)  (F_+, F_- the levels of each direction: F_c_hat
 *              2 / (1 + r) and F_c_hat 2 r / (1 + r), r = compensator.friction.asymmetry),
 *              m(p) the level's multiplier along the stroke (milrig__level_multiplier; 1.0
 *              exactly when pos_on is 0)
 *
 * Faults: the output is held, the state does not advance, the velocity estimator is re-primed.
 */
#include "milrig_parts.h"

int milrig_coulomb_init(const milrig_coulomb_params *p, milrig_coulomb_state *s)
{
    if (p == 0 || s == 0) {
        return MILRIG_EPARAMS;
    }
    if (!milrig__estimator_ok(&p->est) || !isfinite(p->level) ||
        !isfinite(p->level_neg) || !(p->vdb >= 0.0) ||
        !isfinite(p->vdb) || !milrig__guard_ok(&p->guard) || (p->pos_on != 0 &&
        p->pos_on != 1) || !isfinite(p->pos_start) || !isfinite(p->pos_inv_span) ||
        !isfinite(p->pos_trend) || !isfinite(p->pos_sin) || !isfinite(p->pos_cos)) {
        return MILRIG_EPARAMS;
    }
    milrig__estimator_init(&s->est);
    s->direction = 0;
    s->u = 0.0;
    s->v = 0.0;
    return MILRIG_OK;
}

void milrig_coulomb_step(const milrig_coulomb_params *p, milrig_coulomb_state *s,
                         const milrig_obs *obs, milrig_out *out)
{
    double v, a_pred, a_lpf, u = 0.0;
    int32_t d, trig = 0;
    if (!milrig__sane(&p->guard, obs)) {
        s->est.primed = 0;
        milrig__out(out, s->u, 0, 1, 0, 0, s->v, 0.0, 0.0);
        return;
    }
    milrig__estimate(&p->est, &s->est, obs->position, &v, &a_pred, &a_lpf);
    /* the relay with hysteresis (coulomb.direction) */
    if (v > p->vdb) {
        d = 1;
    } else if (v < -p->vdb) {
        d = -1;
    } else {
        d = s->direction;
    }
    if (obs->armed != 0) {
        if (d != s->direction) {
            trig = d;
        }
        if (p->guard.apply != 0) {
            const double m = milrig__level_multiplier(p->pos_on, p->pos_start, p->pos_inv_span,
                                                      p->pos_trend, p->pos_sin, p->pos_cos,
                                                      obs->position);
            u = milrig__clamp(&p->guard, (double)d * ((d > 0 ? p->level : p->level_neg) * m));
        }
    }
    s->direction = d;
    s->u = u;
    s->v = v;
    milrig__out(out, u, trig, 0, 0, 0, v, 0.0, 0.0);
}

void milrig_coulomb_run(const milrig_coulomb_params *p, milrig_coulomb_state *s, long n,
                        const milrig_obs *obs, milrig_out *out)
{
    long k;
    for (k = 0; k < n; ++k) {
        milrig_coulomb_step(p, s, &obs[k], &out[k]);
    }
}
