/*
 * predictive.c - predictive friction feed-forward: the friction H samples ahead from the
 * position, through the drive's inverse, with the friction model identified online (kind
 * predictive), in C99.
 *
 * The C twin of control/predictive.py; keep the order of every floating-point operation as it
 * is there (a test requires bit-equal outputs; expm1 is libm's, which the numba kernel calls
 * too). Per sample k, H = delay + 1:
 *
 *   motion   each fit w: pi_w[k] = sum_j wp_{w,j} p[k-j], the least-squares polynomial through
 *            the last M_w positions at t_{k+H}
 *   models   each (fit w, transition length lambda): the Dahl state
 *            phi[k] = phi[k-1] - (sgn D - phi[k-1]) expm1(-|D| / lambda), D = pi_w[k] - pi_w[k-1],
 *            its prediction for t_k high-passed (alpha), the Coulomb level by scalar RLS of the
 *            high-passed force observer y = F_m_hat - x on it, the squared a-priori error
 *            weighted (mu); the model of the smallest residual is chosen (2 % margin)
 *   output   u_c through the drive's inverse to the target lambda F_c phi of the chosen model
 *            (armed, applied), clamped; lambda the harm guard's gain (milrig_parts.h)
 *
 * Faults: the output is held and no model learns; the positions are refilled from the next sane
 * sample, the friction states kept; the drive's force model keeps following the commands.
 */
#include "milrig_parts.h"

int milrig_predictive_init(const milrig_predictive_params *p, milrig_predictive_state *s)
{
    int i, total = 0, longest = 0;
    if (p == 0 || s == 0) {
        return MILRIG_EPARAMS;
    }
    if (!milrig__drive_ok(&p->drive) || p->n_fits < 1 || p->n_fits > MILRIG_MAX_FITS ||
        p->n_models < 1 || p->n_models > MILRIG_MAX_MODELS ||
        p->n_models > MILRIG_MAX_MODEL_HISTORY / (p->drive.delay + 1)) {
        return MILRIG_EPARAMS;
    }
    for (i = 0; i < p->n_fits; ++i) {
        if (p->fit_len[i] < 1 || p->fit_len[i] > MILRIG_MAX_FIT ||
            total > MILRIG_MAX_FIT_WEIGHTS - p->fit_len[i]) {
            return MILRIG_EPARAMS;
        }
        total += p->fit_len[i];
        longest = p->fit_len[i] > longest ? p->fit_len[i] : longest;
    }
    for (i = 0; i < p->n_models; ++i) {
        if (!(p->lam[i] > 0.0) || !isfinite(p->lam[i]) || p->model_fit[i] < 0 ||
            p->model_fit[i] >= p->n_fits) {
            return MILRIG_EPARAMS;
        }
    }
    if (!milrig__finite_all(p->wp, total) || p->n_wv < 1 || p->n_wv > longest ||
        !milrig__finite_all(p->wv, p->n_wv) || !milrig__finite_all(p->wa, p->n_wv) ||
        p->first < 0 || p->first >= p->n_models || !isfinite(p->fc0) || !(p->mu > 0.0) ||
        !(p->mu <= 1.0) || !isfinite(p->alpha) || !(p->adapt == 0 || p->adapt == 1) ||
        !isfinite(p->fc_max) || !isfinite(p->hyst) || !milrig__guard_ok(&p->guard) ||
        !milrig__harm_ok(&p->harm)) {
        return MILRIG_EPARAMS;
    }
    s->buf_head = 0;
    milrig__zero(s->buf, MILRIG_MAX_FIT);
    s->primed = 0;
    milrig__zero(s->fit_pi, MILRIG_MAX_FITS);
    milrig__zero(s->fit_dpi, MILRIG_MAX_FITS);
    milrig__zero(s->ph, MILRIG_MAX_MODELS);
    s->hist_head = 0;
    milrig__zero(s->hist, MILRIG_MAX_MODEL_HISTORY);
    milrig__zero(s->hp, MILRIG_MAX_MODELS);
    milrig__zero(s->res, MILRIG_MAX_MODELS);
    for (i = 0; i < MILRIG_MAX_MODELS; ++i) {
        s->th1[i] = p->fc0;
        s->p11[i] = MILRIG_RLS_PRIOR_LEVEL;
    }
    s->y = 0.0;
    s->yh = 0.0;
    s->best = p->first;
    s->g = 0.0;
    s->fm = 0.0;
    s->line_head = 0;
    milrig__zero(s->line, MILRIG_MAX_DELAY + 1);
    s->direction = 0;
    s->u = 0.0;
    s->v = 0.0;
    s->a = 0.0;
    milrig__harm_init(&s->harm);
    return MILRIG_OK;
}

/* predictive.dahl: the Dahl state after a displacement dp (never past sgn dp). */
static double dahl(double phi, double dp, double lam)
{
    double sg, out;
    if (dp == 0.0) {
        return phi;
    }
    sg = dp > 0.0 ? 1.0 : -1.0;
    out = phi - (sg - phi) * expm1(-fabs(dp) / lam);
    if (out > 1.0) {
        return 1.0;
    }
    if (out < -1.0) {
        return -1.0;
    }
    return out;
}

void milrig_predictive_step(const milrig_predictive_params *p, milrig_predictive_state *s,
                            const milrig_obs *obs, milrig_out *out)
{
    const int h = p->drive.delay + 1;
    int i, m, off, n_buf = 0, learn, old, new_oldest, best;
    double yh, phi, v, a, target, u, vb;
    int32_t direction, trig;
    /* the force model follows the command even through a fault (the command is ours) */
    s->fm = milrig__force_model(&p->drive, s->fm, s->line, &s->line_head, obs->u);
    if (!milrig__sane(&p->guard, obs)) {
        s->primed = 0;
        milrig__harm_unprime(&s->harm);
        milrig__out(out, s->u, 0, 1, s->direction, 0, s->v, s->a, s->th1[s->best]);
        return;
    }
    /* 1. motion: each polynomial fit, H samples ahead */
    for (i = 0; i < p->n_fits; ++i) {
        n_buf = p->fit_len[i] > n_buf ? p->fit_len[i] : n_buf;
    }
    if (s->primed == 0) {
        milrig__fill(s->buf, &s->buf_head, n_buf, obs->position);
    } else {
        milrig__push(s->buf, &s->buf_head, n_buf, obs->position);
    }
    for (i = 0, off = 0; i < p->n_fits; off += p->fit_len[i], ++i) {
        const double pi = milrig__dot(p->wp + off, p->fit_len[i], s->buf, s->buf_head, n_buf);
        s->fit_dpi[i] = s->primed == 0 ? 0.0 : pi - s->fit_pi[i];
        s->fit_pi[i] = pi;
    }
    /* 2. + 3. the bank: each model's Dahl state, Coulomb level and residual; the best one */
    learn = p->adapt != 0 && isfinite(obs->x);
    yh = s->yh;
    if (isfinite(obs->x)) {
        const double y = s->fm - obs->x;
        yh = s->primed != 0 ? p->alpha * (s->yh + y - s->y) : 0.0;
        s->y = y;
        s->yh = yh;
    }
    old = s->hist_head;              /* the rings' slot of the oldest prediction, overwritten */
    s->hist_head = (old > 0 ? old : h) - 1;
    new_oldest = s->hist_head + h - 1 < h ? s->hist_head + h - 1 : s->hist_head - 1;
    for (m = 0; m < p->n_models; ++m) {
        double *hist = s->hist + m * h;
        const double ph = dahl(s->ph[m], s->fit_dpi[p->model_fit[m]], p->lam[m]);
        const double was_oldest = hist[s->hist_head];
        double hp;
        hist[s->hist_head] = s->ph[m];
        hp = p->alpha * (s->hp[m] + hist[new_oldest] - was_oldest);
        s->ph[m] = ph;
        s->hp[m] = hp;
        if (learn) {
            const double err = milrig__rls1(&s->th1[m], &s->p11[m], hp, yh, p->mu, p->fc_max);
            s->res[m] = p->mu * s->res[m] + (1.0 - p->mu) * err * err;
        }
    }
    /* tuples.select: the running minimum with a switching margin, from the last choice */
    best = s->best;
    vb = s->res[best];
    for (m = 0; m < p->n_models; ++m) {
        if (s->res[m] < (1.0 - MILRIG_SWITCH_MARGIN) * vb) {
            best = m;
            vb = s->res[m];
        }
    }
    s->best = best;
    phi = s->ph[best];
    v = milrig__dot(p->wv, p->n_wv, s->buf, s->buf_head, n_buf);
    a = milrig__dot(p->wa, p->n_wv, s->buf, s->buf_head, n_buf);
    /* direction diagnostic */
    direction = s->direction;
    if (phi > p->hyst) {
        direction = 1;
    } else if (phi < -p->hyst) {
        direction = -1;
    }
    trig = (direction != s->direction && obs->armed != 0) ? direction : 0;
    /* 4. through the drive's inverse, scaled by the harm guard's gain */
    target = (obs->armed != 0 && p->guard.apply != 0) ? s->th1[best] * phi : 0.0;
    u = milrig__inverse(&p->drive, &s->g, milrig__harm_gain(&p->harm, &s->harm) * target,
                        p->guard.limit);
    u = milrig__clamp(&p->guard, u);
    milrig__harm_step(&p->harm, &s->harm, h, obs->e2, target);
    s->primed = 1;
    s->direction = direction;
    s->u = u;
    s->v = v;
    s->a = a;
    milrig__out(out, u, trig, 0, direction, 0, v, a, s->th1[best]);
}

void milrig_predictive_run(const milrig_predictive_params *p, milrig_predictive_state *s,
                           long n, const milrig_obs *obs, milrig_out *out)
{
    long k;
    for (k = 0; k < n; ++k) {
        milrig_predictive_step(p, s, &obs[k], &out[k]);
    }
}
