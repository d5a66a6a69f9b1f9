/*
 * fmi2.c - FMI 2.0 co-simulation wrapper around the config's compensator (one of the library's
 * sources, named by milrig_config.h).
 *
 * The same variables, value references, parameters and step as the FMI 3.0 wrapper (fmi3.c;
 * shared in fmu_common.h, tables generated into milrig_fmu.h). Outputs after
 * fmi2DoStep(t_k, h) are those computed from the inputs set at t_k (no direct feedthrough).
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_common.h"

typedef struct {
    fmu_values v;
    fmi2CallbackFunctions cb;
    char name[64];
    int logging;
} instance_t;

static fmi2Status fail(instance_t *m, const char *message)
{
    if (m != NULL && m->cb.logger != NULL) {
        m->cb.logger(m->cb.componentEnvironment, m->name, fmi2Error, "logStatusError", "%s",
                     message);
    }
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    instance_t *m = (instance_t *)c;
    (void)nCategories;
    (void)categories;
    if (m == NULL) {
        return fmi2Error;
    }
    m->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    instance_t *m;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, MILRIG_FMU_TOKEN) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "%s",
                              "co-simulation only, and the GUID must match the model description");
        }
        return NULL;
    }
    m = (instance_t *)calloc(1, sizeof *m);
    if (m == NULL) {
        return NULL;
    }
    m->cb = *functions;
    if (instanceName != NULL) {
        strncpy(m->name, instanceName, sizeof m->name - 1);
    }
    m->logging = loggingOn ? 1 : 0;
    fmu_defaults(&m->v);
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    instance_t *m = (instance_t *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (m == NULL || m->v.phase != PHASE_INSTANTIATED) {
        return fail(m, "fmi2SetupExperiment: not in the instantiated state");
    }
    m->v.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (m == NULL || m->v.phase != PHASE_INSTANTIATED) {
        return fail(m, "fmi2EnterInitializationMode: not in the instantiated state");
    }
    m->v.phase = PHASE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (m == NULL || m->v.phase != PHASE_INIT) {
        return fail(m, "fmi2ExitInitializationMode: not in initialization mode");
    }
    if (fmu_start(&m->v) != MILRIG_OK) {
        return fail(m, "parameters out of range: the compensator's init rejected them");
    }
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (m == NULL) {
        return fmi2Error;
    }
    m->v.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (m == NULL) {
        return fmi2Error;
    }
    fmu_defaults(&m->v);
    return fmi2OK;
}

/* ---- getting and setting variables ------------------------------------------------------ */

#define V (&m->v)

#define GET_CASE(vr, lvalue, role) \
    case vr:                       \
        value[i] = (lvalue);       \
        break;

#define GET_BOOL_CASE(vr, lvalue, role) \
    case vr:                            \
        value[i] = (lvalue) != 0;       \
        break;

#define SET_CASE(vr, lvalue, role) FMU_SET_CASE(vr, lvalue, role, value[i])

#define SET_BOOL_CASE(vr, lvalue, role)                           \
    case vr:                                                      \
        if (!fmu_settable(&m->v, role)) {                         \
            return fail(m, "variable " #vr " cannot be set now"); \
        }                                                         \
        (lvalue) = value[i] ? 1 : 0;                              \
        break;

#define ACCESSOR(Name, Type, TABLE, CASE)                                                 \
    fmi2Status Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,          \
                    Type value[])                                                         \
    {                                                                                     \
        instance_t *m = (instance_t *)c;                                                  \
        size_t i;                                                                         \
        if (m == NULL) {                                                                  \
            return fmi2Error;                                                             \
        }                                                                                 \
        for (i = 0; i < nvr; ++i) {                                                       \
            switch (vr[i]) {                                                              \
                TABLE(CASE)                                                               \
            default:                                                                      \
                return fail(m, #Name ": unknown value reference");                        \
            }                                                                             \
        }                                                                                 \
        return fmi2OK;                                                                    \
    }

ACCESSOR(fmi2GetReal, fmi2Real, MILRIG_FMU_FLOAT64, GET_CASE)
ACCESSOR(fmi2SetReal, const fmi2Real, MILRIG_FMU_FLOAT64, SET_CASE)
ACCESSOR(fmi2GetInteger, fmi2Integer, MILRIG_FMU_INT32, GET_CASE)
ACCESSOR(fmi2SetInteger, const fmi2Integer, MILRIG_FMU_INT32, SET_CASE)
ACCESSOR(fmi2GetBoolean, fmi2Boolean, MILRIG_FMU_BOOLEAN, GET_BOOL_CASE)
ACCESSOR(fmi2SetBoolean, const fmi2Boolean, MILRIG_FMU_BOOLEAN, SET_BOOL_CASE)

#undef V

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : fail((instance_t *)c, "this FMU has no String variables");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : fail((instance_t *)c, "this FMU has no String variables");
}

/* ---- FMU state ------------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    instance_t *m = (instance_t *)c;
    fmu_values *snap;
    if (m == NULL || FMUstate == NULL) {
        return fmi2Error;
    }
    snap = (fmu_values *)(*FMUstate != NULL ? *FMUstate : malloc(sizeof *snap));
    if (snap == NULL) {
        return fail(m, "fmi2GetFMUstate: out of memory");
    }
    *snap = m->v;
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    instance_t *m = (instance_t *)c;
    if (m == NULL || FMUstate == NULL) {
        return fail(m, "fmi2SetFMUstate: no state");
    }
    m->v = *(const fmu_values *)FMUstate;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)c;
    if (FMUstate != NULL) {
        free(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)c;
    (void)FMUstate;
    *size = sizeof(fmu_values);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    if (FMUstate == NULL || size != sizeof(fmu_values)) {
        return fail((instance_t *)c, "fmi2SerializeFMUstate: wrong size");
    }
    memcpy(serializedState, FMUstate, sizeof(fmu_values));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    instance_t *m = (instance_t *)c;
    fmu_values *snap;
    if (size != sizeof(fmu_values) || FMUstate == NULL) {
        return fail(m, "fmi2DeSerializeFMUstate: wrong size");
    }
    snap = (fmu_values *)(*FMUstate != NULL ? *FMUstate : malloc(sizeof *snap));
    if (snap == NULL) {
        return fail(m, "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(snap, serializedState, sizeof *snap);
    *FMUstate = snap;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fail((instance_t *)c, "directional derivatives are not provided");
}

/* ---- co-simulation ---------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((instance_t *)c, "input derivatives are not used (canInterpolateInputs = false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail((instance_t *)c, "output derivatives are not provided");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    instance_t *m = (instance_t *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m == NULL || m->v.phase != PHASE_STEP) {
        return fail(m, "fmi2DoStep: not in step mode");
    }
    if (fmu_do_step(&m->v, currentCommunicationPoint, communicationStepSize) != 0) {
        return fail(m, FMU_STEP_SIZE_MESSAGE);
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return fail((instance_t *)c, "fmi2CancelStep: steps complete synchronously");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return fail((instance_t *)c, "fmi2GetStatus: steps complete synchronously");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    instance_t *m = (instance_t *)c;
    if (m != NULL && s == fmi2LastSuccessfulTime) {
        *value = m->v.time;
        return fmi2OK;
    }
    return fail(m, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return fail((instance_t *)c, "fmi2GetIntegerStatus: no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    instance_t *m = (instance_t *)c;
    if (m != NULL && s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fail(m, "fmi2GetBooleanStatus: only fmi2Terminated");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return fail((instance_t *)c, "fmi2GetStringStatus: no string status");
}
