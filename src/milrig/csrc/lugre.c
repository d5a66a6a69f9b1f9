/*
 * lugre.c - LuGre-observer-based friction feed-forward (kind lugre; Canudas de Wit, Olsson,
 * Astrom & Lischinsky, 1995, "A new model for control of systems with friction", IEEE
 * Transactions on Automatic Control 40(3)), in C99.
 *
 * The C twin of control/lugre.py; keep the order of every floating-point operation as it is
 * there (a test requires bit-equal outputs; exp is libm's, which the numba kernel calls too).
 * Per sample k, the observer integrated exactly over the sample with v_hat held:
 *
 *   g          = (F_c + (F_s - F_c) exp(-(v_hat / v_s)^2)) m_dir m(p[k])
 *                (m_dir = up for v_hat >= 0, down below; m(p) milrig__level_multiplier)
 *   alpha      = sigma_0 |v_hat| / g,   z_ss = sgn(v_hat) g / sigma_0
 *   z_hat[k+1] = z_ss + (z_hat[k] - z_ss) exp(-alpha T)       (alpha > 0; else z_hat held)
 *   F_hat      = sigma_0 z_hat[k+1] + sigma_1 (z_hat[k+1] - z_hat[k]) / T + sigma_2 v_hat
 *   u_c        = clamp(F_hat / (K_f G_a))
 *
 * T is params.est.period (the Python params' period, the same value). Faults: the output is
 * held, z_hat kept, the velocity estimator re-primed.
 */
#include "milrig_parts.h"

int milrig_lugre_init(const milrig_lugre_params *p, milrig_lugre_state *s)
{
    if (p == 0 || s == 0) {
        return MILRIG_EPARAMS;
    }
    if (!milrig__estimator_ok(&p->est) || !(p->fc >= 0.0) || !isfinite(p->fc) ||
        !(p->fs >= 0.0) || !isfinite(p->fs) || !(p->vs > 0.0) || !isfinite(p->vs) ||
        !(p->sigma0 > 0.0) || !isfinite(p->sigma0) || !isfinite(p->sigma1) ||
        !isfinite(p->sigma2) || !isfinite(p->volts_per_newton) || !(p->up > 0.0) ||
        !isfinite(p->up) || !(p->down > 0.0) || !isfinite(p->down) ||
        !milrig__guard_ok(&p->guard) || (p->pos_on != 0 && p->pos_on != 1) ||
        !isfinite(p->pos_start) || !isfinite(p->pos_inv_span) || !isfinite(p->pos_trend) ||
        !isfinite(p->pos_sin) || !isfinite(p->pos_cos)) {
        return MILRIG_EPARAMS;
    }
    milrig__estimator_init(&s->est);
    s->z = 0.0;
    s->u = 0.0;
    s->v = 0.0;
    return MILRIG_OK;
}

static int32_t sgn(double x)
{
    return x > 0.0 ? 1 : (x < 0.0 ? -1 : 0);
}

/* lugre.observe: the observer over one sample at velocity v, the level times m (m(p));
 * returns z_hat', sets *f = F_hat. */
static double observe(const milrig_lugre_params *p, double z, double v, double m, double *f)
{
    const double r = v / p->vs;
    const double g = ((p->fc + (p->fs - p->fc) * exp(-r * r)) *
                      (v >= 0.0 ? p->up : p->down)) * m; /* lugre.level times m */
    double alpha, z_new, zdot;
    if (g <= 0.0) { /* no Coulomb or static level: no bristle force */
        *f = p->sigma2 * v;
        return 0.0;
    }
    alpha = p->sigma0 * fabs(v) / g;
    if (alpha > 0.0) {
        const double z_ss = v > 0.0 ? g / p->sigma0 : -g / p->sigma0;
        z_new = z_ss + (z - z_ss) * exp(-alpha * p->est.period);
    } else {
        z_new = z;
    }
    zdot = (z_new - z) / p->est.period;
    *f = p->sigma0 * z_new + p->sigma1 * zdot + p->sigma2 * v;
    return z_new;
}

void milrig_lugre_step(const milrig_lugre_params *p, milrig_lugre_state *s, const milrig_obs *obs,
                       milrig_out *out)
{
    double v, a_pred, a_lpf, z, f, u = 0.0;
    int32_t trig = 0;
    if (!milrig__sane(&p->guard, obs)) {
        s->est.primed = 0;
        milrig__out(out, s->u, 0, 1, 0, 0, s->v, 0.0, 0.0);
        return;
    }
    milrig__estimate(&p->est, &s->est, obs->position, &v, &a_pred, &a_lpf);
    z = observe(p, s->z, v,
                milrig__level_multiplier(p->pos_on, p->pos_start, p->pos_inv_span, p->pos_trend,
                                         p->pos_sin, p->pos_cos, obs->position), &f);
    if (obs->armed != 0) {
        const int32_t d_new = sgn(z), d_old = sgn(s->z);
        if (d_new != 0 && d_new != d_old) {
            trig = d_new;
        }
        if (p->guard.apply != 0) {
            u = milrig__clamp(&p->guard, f * p->volts_per_newton);
        }
    }
    s->z = z;
    s->u = u;
    s->v = v;
    milrig__out(out, u, trig, 0, 0, 0, v, 0.0, 0.0);
}

void milrig_lugre_run(const milrig_lugre_params *p, milrig_lugre_state *s, long n,
                      const milrig_obs *obs, milrig_out *out)
{
    long k;
    for (k = 0; k < n; ++k) {
        milrig_lugre_step(p, s, &obs[k], &out[k]);
    }
}
