/*
 * fmu_common.h - what the FMI 3.0 and FMI 2.0 wrappers (fmi3.c, fmi2.c) share: the instance's
 * values (params, state, inputs, outputs), who may set what when, and the step.
 *
 * milrig_fmu.h, generated per config by `milrig export fmu`, lists the variables as X-macro
 * tables MILRIG_FMU_FLOAT64 / _INT32 / _BOOLEAN of (value reference, lvalue, role); the lvalues
 * are written in terms of V, a pointer to the fmu_values below. milrig_config.h (included by
 * it) names the config's compensator: milrig_config_params_t / _state_t, milrig_config_init /
 * _step, and its control period MILRIG_CONFIG_PERIOD_S.
 */
#ifndef MILRIG_FMU_COMMON_H
#define MILRIG_FMU_COMMON_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "milrig.h"
#include "milrig_fmu.h"

typedef enum { PHASE_INSTANTIATED, PHASE_INIT, PHASE_STEP, PHASE_TERMINATED } fmu_phase;

/* ROLE_PARAMETER: variability fixed; ROLE_TUNABLE: variability tunable, a param the step reads
 * afresh every sample and no state is derived from at init, so it may change between steps. */
typedef enum {
    ROLE_INDEPENDENT,
    ROLE_PARAMETER,
    ROLE_TUNABLE,
    ROLE_INPUT,
    ROLE_OUTPUT
} fmu_role;

/* Everything an FMU state snapshot holds. */
typedef struct {
    milrig_config_params_t p;
    milrig_config_state_t s;
    milrig_obs obs;
    milrig_out out;
    int32_t use_zx; /* 1: e2 = z - x computed here; 0: the e2 input is used */
    double time;
    fmu_phase phase;
} fmu_values;

/* The values after instantiation: the config's params, inputs at their start values. */
static void fmu_defaults(fmu_values *v)
{
    memset(v, 0, sizeof *v);
    v->p = milrig_config_params;
    v->obs.armed = 1;
    v->use_zx = 0;
    v->phase = PHASE_INSTANTIATED;
}

/* Fixed parameters before the end of initialization; tunable parameters and inputs until
 * terminated. */
static int fmu_settable(const fmu_values *v, fmu_role role)
{
    switch (role) {
    case ROLE_PARAMETER:
        return v->phase == PHASE_INSTANTIATED || v->phase == PHASE_INIT;
    case ROLE_TUNABLE:
    case ROLE_INPUT:
        return v->phase != PHASE_TERMINATED;
    default:
        return 0;
    }
}

/* 1 when a tunable parameter was just set while stepping: its new value must pass the checks
 * of init before the next step uses it (fmu_params_ok). */
static int fmu_retuned(const fmu_values *v, fmu_role role)
{
    return role == ROLE_TUNABLE && v->phase == PHASE_STEP;
}

/* 1 when the params pass the compensator's checks: init on a scratch state (the instance's
 * state is untouched, so a tuned value takes effect at the next step without a reset). */
static int fmu_params_ok(const fmu_values *v)
{
    milrig_config_state_t *scratch = (milrig_config_state_t *)malloc(sizeof *scratch);
    int ok;
    if (scratch == NULL) {
        return 0;
    }
    ok = milrig_config_init(&v->p, scratch) == MILRIG_OK;
    free(scratch);
    return ok;
}

/* End of initialization: check the params, start the compensator. 0 or MILRIG_EPARAMS. */
static int fmu_start(fmu_values *v)
{
    if (milrig_config_init(&v->p, &v->s) != MILRIG_OK) {
        return MILRIG_EPARAMS;
    }
    memset(&v->out, 0, sizeof v->out);
    v->phase = PHASE_STEP;
    return MILRIG_OK;
}

/* A communication step [t, t + h]: h / period compensator samples with the inputs held.
 * Returns 0, or -1 when h is not a whole number of periods. */
static int fmu_do_step(fmu_values *v, double t, double h)
{
    double ratio = h / MILRIG_CONFIG_PERIOD_S, n_samples = floor(ratio + 0.5);
    milrig_obs obs;
    long n, k;
    if (!(n_samples >= 1.0) || fabs(ratio - n_samples) > 1e-6 || n_samples > 1e9) {
        return -1;
    }
    n = (long)n_samples;
    obs = v->obs;
    if (v->use_zx) {
        obs.e2 = obs.z - obs.x;
    }
    for (k = 0; k < n; ++k) {
        milrig_config_step(&v->p, &v->s, &obs, &v->out);
    }
    v->time = t + h;
    return 0;
}

#define FMU_STEP_SIZE_MESSAGE \
    "doStep: the communication step size must be a whole number of compensator periods"

/* A tunable parameter set while stepping keeps its new value only if the params still pass
 * init's checks; otherwise the old value is restored and the call fails. (Every tunable
 * parameter is a double or an int32, both exact in a double.) The FMI 2 and 3 setters use it
 * with their own value array; ``m`` and ``fail`` are the caller's. */
#define FMU_SET_CASE(vr, lvalue, role, new_value)                                                    \
    case vr:                                                                          \
        if (!fmu_settable(&m->v, role)) {                                             \
            return fail(m, "variable " #vr " cannot be set now");                     \
        }                                                                             \
        if (fmu_retuned(&m->v, role)) {                                               \
            const double old_value = (double)(lvalue);                                \
            (lvalue) = (new_value);                                                        \
            if (!fmu_params_ok(&m->v)) {                                              \
                (lvalue) = old_value;                                                 \
                return fail(m, "tunable parameter " #vr ": the value is out of range"); \
            }                                                                         \
        } else {                                                                      \
            (lvalue) = (new_value);                                                        \
        }                                                                             \
        break;

#endif /* MILRIG_FMU_COMMON_H */
