/*
 * dither.c - a periodic dither command of fixed frequency and amplitude (kind dither; Zames &
 * Shneydor, 1976, "Dither in nonlinear systems", IEEE TAC 21(5); Armstrong-Helouvry, Dupont &
 * Canudas de Wit, 1994, Automatica 30(7), section on dither), in C99.
 *
 * The C twin of control/dither.py; keep the order of every floating-point operation as it is
 * there (a test requires bit-equal outputs). Per sample k, with the counter n in 0 .. N - 1:
 *
 *   v_hat[k] = H_v((p[k] - p[k-1]) / T)                 (milrig_parts.h: milrig__estimate)
 *   theta    = (n + 1/2) / N
 *   w        = sin(2 pi theta) | square | triangle of peak 1   (MILRIG_WAVE_*)
 *   g        = max(0, 1 - |v_hat| / v_f) if v_f > 0, else 1
 *   u_c[k]   = clamp(A_u g w)      (0 when not armed, apply = 0 or A_u g = 0)
 *   n        = n + 1, back to 0 at N
 *
 * The counter counts every sample (the dither's clock). Faults: the output is held, the velocity
 * estimator is re-primed, only the counter advances.
 */
#include "milrig_parts.h"

int milrig_dither_init(const milrig_dither_params *p, milrig_dither_state *s)
{
    if (p == 0 || s == 0) {
        return MILRIG_EPARAMS;
    }
    if (!milrig__estimator_ok(&p->est) || p->cycle < MILRIG_DITHER_MIN_PERIOD ||
        p->waveform < MILRIG_WAVE_SINE || p->waveform > MILRIG_WAVE_TRIANGLE ||
        !(p->amplitude >= 0.0) || !isfinite(p->amplitude) || !(p->vfade >= 0.0) ||
        !isfinite(p->vfade) || !milrig__guard_ok(&p->guard)) {
        return MILRIG_EPARAMS;
    }
    milrig__estimator_init(&s->est);
    s->count = 0;
    s->u = 0.0;
    s->v = 0.0;
    return MILRIG_OK;
}

/* dither.wave: the waveform of peak 1 at sample count of a period of period samples. */
static double milrig__wave(int32_t waveform, int32_t count, int32_t period)
{
    const double theta = ((double)count + 0.5) / (double)period;
    if (waveform == MILRIG_WAVE_SQUARE) {
        if (theta < 0.5) {
            return 1.0;
        }
        if (theta > 0.5) {
            return -1.0;
        }
        return 0.0;
    }
    if (waveform == MILRIG_WAVE_TRIANGLE) {
        if (theta < 0.25) {
            return 4.0 * theta;
        }
        if (theta <= 0.75) {
            return 2.0 - 4.0 * theta;
        }
        return 4.0 * theta - 4.0;
    }
    return sin(MILRIG_TWO_PI * theta);
}

/* dither.fade_gain */
static double milrig__fade_gain(double vfade, double v)
{
    double g;
    if (vfade > 0.0) {
        g = 1.0 - fabs(v) / vfade;
        if (g > 0.0) {
            return g;
        }
        return 0.0;
    }
    return 1.0;
}

void milrig_dither_step(const milrig_dither_params *p, milrig_dither_state *s,
                        const milrig_obs *obs, milrig_out *out)
{
    double v, a_pred, a_lpf, a, u = 0.0;
    int32_t n = s->count + 1;
    if (n >= p->cycle) {
        n = 0;
    }
    if (!milrig__sane(&p->guard, obs)) {
        s->est.primed = 0;
        s->count = n;
        milrig__out(out, s->u, 0, 1, 0, 0, s->v, 0.0, 0.0);
        return;
    }
    milrig__estimate(&p->est, &s->est, obs->position, &v, &a_pred, &a_lpf);
    a = p->amplitude * milrig__fade_gain(p->vfade, v);
    if (obs->armed != 0 && p->guard.apply != 0 && a > 0.0) { /* (no -0.0 of a faded dither) */
        u = milrig__clamp(&p->guard, a * milrig__wave(p->waveform, s->count, p->cycle));
    }
    s->count = n;
    s->u = u;
    s->v = v;
    milrig__out(out, u, 0, 0, 0, 0, v, 0.0, 0.0);
}

void milrig_dither_run(const milrig_dither_params *p, milrig_dither_state *s, long n,
                       const milrig_obs *obs, milrig_out *out)
{
    long k;
    for (k = 0; k < n; ++k) {
        milrig_dither_step(p, s, &obs[k], &out[k]);
    }
}
