/*
 * fmi3.c - FMI 3.0 co-simulation wrapper around the config's compensator (one of the library's
 * sources, named by milrig_config.h).
 *
 * The FMU's variables and their value references are generated per config by
 * `milrig export fmu` into milrig_fmu.h as X-macro tables (MILRIG_FMU_FLOAT64, _INT32,
 * _BOOLEAN: value reference, the C lvalue it stands for, its role); the defaults of the
 * parameters are the config's derived params (milrig_config.c). The FMI headers come from the
 * importing tool (e.g. FMPy's build tooling).
 *
 * Time: every doStep over h = n * period runs n compensator samples with the inputs held (n = 1
 * when the communication step is the control period, the intended use). The outputs after
 * doStep(t_k, h) are those of the sample computed from the inputs set at t_k: outputs do not
 * depend directly on the inputs of the same communication point (no algebraic loop).
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_common.h"

typedef struct {
    fmu_values v;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int logging;
} instance_t;

static fmi3Status fail(instance_t *m, const char *message)
{
    if (m != NULL && m->log != NULL) {
        m->log(m->env, fmi3Error, "logStatusError", message);
    }
    return fmi3Error;
}

/* ---- common functions ----------------------------------------------------------------- */

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    instance_t *m = (instance_t *)instance;
    (void)nCategories;
    (void)categories;
    if (m == NULL) {
        return fmi3Error;
    }
    m->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU supports co-simulation only");
    }
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    instance_t *m;
    (void)instanceName;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, MILRIG_FMU_TOKEN) != 0) {
        if (logMessage != NULL) {
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "wrong instantiationToken: the binary does not belong to this model description");
        }
        return NULL;
    }
    if (eventModeUsed) {
        if (logMessage != NULL) {
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "event mode is not supported (hasEventMode = false)");
        }
        return NULL;
    }
    m = (instance_t *)calloc(1, sizeof *m);
    if (m == NULL) {
        return NULL;
    }
    m->env = instanceEnvironment;
    m->log = logMessage;
    m->logging = loggingOn ? 1 : 0;
    fmu_defaults(&m->v);
    return m;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU supports co-simulation only");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    instance_t *m = (instance_t *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (m == NULL || m->v.phase != PHASE_INSTANTIATED) {
        return fail(m, "fmi3EnterInitializationMode: not in the instantiated state");
    }
    m->v.time = startTime;
    m->v.phase = PHASE_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    instance_t *m = (instance_t *)instance;
    if (m == NULL || m->v.phase != PHASE_INIT) {
        return fail(m, "fmi3ExitInitializationMode: not in initialization mode");
    }
    if (fmu_start(&m->v) != MILRIG_OK) {
        return fail(m, "parameters out of range: the compensator's init rejected them");
    }
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return fail((instance_t *)instance, "fmi3EnterEventMode: event mode is not supported");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    instance_t *m = (instance_t *)instance;
    if (m == NULL) {
        return fmi3Error;
    }
    m->v.phase = PHASE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    instance_t *m = (instance_t *)instance;
    if (m == NULL) {
        return fmi3Error;
    }
    fmu_defaults(&m->v);
    return fmi3OK;
}

/* ---- getting and setting variables ------------------------------------------------------ */

#define V (&m->v)

#define GET_CASE(vr, lvalue, role) \
    case vr:                       \
        values[i] = (lvalue);      \
        break;

#define GET_BOOL_CASE(vr, lvalue, role) \
    case vr:                            \
        values[i] = (lvalue) != 0;      \
        break;

#define SET_CASE(vr, lvalue, role) FMU_SET_CASE(vr, lvalue, role, values[i])

#define SET_BOOL_CASE(vr, lvalue, role)                                 \
    case vr:                                                            \
        if (!fmu_settable(&m->v, role)) {                                       \
            return fail(m, "variable " #vr " cannot be set now");       \
        }                                                               \
        (lvalue) = values[i] ? 1 : 0;                                   \
        break;

#define ACCESSOR(Name, Type, TABLE, CASE)                                                    \
    fmi3Status Name(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                    size_t nValueReferences, Type values[], size_t nValues)                \
    {                                                                                      \
        instance_t *m = (instance_t *)instance;                                            \
        size_t i;                                                                          \
        if (m == NULL) {                                                                   \
            return fmi3Error;                                                              \
        }                                                                                  \
        if (nValues != nValueReferences) {                                                 \
            return fail(m, #Name ": nValues must equal nValueReferences (all scalars)");  \
        }                                                                                  \
        for (i = 0; i < nValueReferences; ++i) {                                           \
            switch (valueReferences[i]) {                                                  \
                TABLE(CASE)                                                                \
            default:                                                                       \
                return fail(m, #Name ": unknown value reference");                         \
            }                                                                              \
        }                                                                                  \
        return fmi3OK;                                                                     \
    }

ACCESSOR(fmi3GetFloat64, fmi3Float64, MILRIG_FMU_FLOAT64, GET_CASE)
ACCESSOR(fmi3SetFloat64, const fmi3Float64, MILRIG_FMU_FLOAT64, SET_CASE)
ACCESSOR(fmi3GetInt32, fmi3Int32, MILRIG_FMU_INT32, GET_CASE)
ACCESSOR(fmi3SetInt32, const fmi3Int32, MILRIG_FMU_INT32, SET_CASE)
ACCESSOR(fmi3GetBoolean, fmi3Boolean, MILRIG_FMU_BOOLEAN, GET_BOOL_CASE)
ACCESSOR(fmi3SetBoolean, const fmi3Boolean, MILRIG_FMU_BOOLEAN, SET_BOOL_CASE)

#undef V

/* Types this FMU has no variables of. */
#define NO_VARIABLES(Name, Type)                                                           \
    fmi3Status Name(fmi3Instance instance, const fmi3ValueReference valueReferences[],     \
                    size_t nValueReferences, Type values[], size_t nValues)                \
    {                                                                                      \
        (void)valueReferences;                                                             \
        (void)values;                                                                      \
        (void)nValues;                                                                     \
        if (nValueReferences == 0) {                                                       \
            return fmi3OK;                                                                 \
        }                                                                                  \
        return fail((instance_t *)instance, #Name ": this FMU has no such variables");    \
    }

NO_VARIABLES(fmi3GetFloat32, fmi3Float32)
NO_VARIABLES(fmi3GetInt8, fmi3Int8)
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8)
NO_VARIABLES(fmi3GetInt16, fmi3Int16)
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16)
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32)
NO_VARIABLES(fmi3GetInt64, fmi3Int64)
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64)
NO_VARIABLES(fmi3GetString, fmi3String)
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32)
NO_VARIABLES(fmi3SetInt8, const fmi3Int8)
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8)
NO_VARIABLES(fmi3SetInt16, const fmi3Int16)
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16)
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32)
NO_VARIABLES(fmi3SetInt64, const fmi3Int64)
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64)
NO_VARIABLES(fmi3SetString, const fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nValueReferences == 0 ? fmi3OK : fail((instance_t *)instance, "no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nValueReferences == 0 ? fmi3OK : fail((instance_t *)instance, "no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return nValueReferences == 0 ? fmi3OK : fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return nValueReferences == 0 ? fmi3OK : fail((instance_t *)instance, "no clocks");
}

/* ---- variable dependencies, FMU state, derivatives ------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return fail((instance_t *)instance, "variable dependencies are in the model description only");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return fail((instance_t *)instance, "variable dependencies are in the model description only");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    instance_t *m = (instance_t *)instance;
    fmu_values *snap;
    if (m == NULL || FMUState == NULL) {
        return fmi3Error;
    }
    snap = (fmu_values *)(*FMUState != NULL ? *FMUState : malloc(sizeof *snap));
    if (snap == NULL) {
        return fail(m, "fmi3GetFMUState: out of memory");
    }
    *snap = m->v;
    *FMUState = snap;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    instance_t *m = (instance_t *)instance;
    if (m == NULL || FMUState == NULL) {
        return fail(m, "fmi3SetFMUState: no state");
    }
    m->v = *(const fmu_values *)FMUState;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)instance;
    if (FMUState != NULL) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)instance;
    (void)FMUState;
    *size = sizeof(fmu_values);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    if (FMUState == NULL || size != sizeof(fmu_values)) {
        return fail((instance_t *)instance, "fmi3SerializeFMUState: wrong size");
    }
    memcpy(serializedState, FMUState, sizeof(fmu_values));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    instance_t *m = (instance_t *)instance;
    fmu_values *snap;
    if (size != sizeof(fmu_values) || FMUState == NULL) {
        return fail(m, "fmi3DeserializeFMUState: wrong size");
    }
    snap = (fmu_values *)(*FMUState != NULL ? *FMUState : malloc(sizeof *snap));
    if (snap == NULL) {
        return fail(m, "fmi3DeserializeFMUState: out of memory");
    }
    memcpy(snap, serializedState, sizeof *snap);
    *FMUState = snap;
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fail((instance_t *)instance, "directional derivatives are not provided");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fail((instance_t *)instance, "adjoint derivatives are not provided");
}

/* ---- configuration mode, clocks, event mode: not supported ------------------------------ */

#define UNSUPPORTED(Name)                                         \
    fmi3Status Name(fmi3Instance instance)                        \
    {                                                             \
        return fail((instance_t *)instance, #Name ": not supported"); \
    }

UNSUPPORTED(fmi3EnterConfigurationMode)
UNSUPPORTED(fmi3ExitConfigurationMode)
UNSUPPORTED(fmi3EvaluateDiscreteStates)
UNSUPPORTED(fmi3EnterContinuousTimeMode)

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return fail((instance_t *)instance, "no clocks");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return fail((instance_t *)instance, "fmi3UpdateDiscreteStates: event mode is not supported");
}

/* ---- model exchange: not supported ------------------------------------------------------ */

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return fail((instance_t *)instance, "model exchange is not supported");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return fail((instance_t *)instance, "model exchange is not supported");
}

#define ME_ARRAY(Name, Type)                                           \
    fmi3Status Name(fmi3Instance instance, Type values[], size_t n)    \
    {                                                                  \
        (void)values;                                                  \
        (void)n;                                                       \
        return fail((instance_t *)instance, "model exchange is not supported"); \
    }

ME_ARRAY(fmi3SetContinuousStates, const fmi3Float64)
ME_ARRAY(fmi3GetContinuousStateDerivatives, fmi3Float64)
ME_ARRAY(fmi3GetEventIndicators, fmi3Float64)
ME_ARRAY(fmi3GetContinuousStates, fmi3Float64)
ME_ARRAY(fmi3GetNominalsOfContinuousStates, fmi3Float64)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)instance;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)instance;
    *nContinuousStates = 0;
    return fmi3OK;
}

/* ---- co-simulation ---------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    return fail((instance_t *)instance, "fmi3EnterStepMode: event mode is not supported");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return fail((instance_t *)instance, "output derivatives are not provided");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    instance_t *m = (instance_t *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m == NULL || m->v.phase != PHASE_STEP) {
        return fail(m, "fmi3DoStep: not in step mode");
    }
    if (fmu_do_step(&m->v, currentCommunicationPoint, communicationStepSize) != 0) {
        return fail(m, FMU_STEP_SIZE_MESSAGE);
    }
    if (eventHandlingNeeded != NULL) {
        *eventHandlingNeeded = fmi3False;
    }
    if (terminateSimulation != NULL) {
        *terminateSimulation = fmi3False;
    }
    if (earlyReturn != NULL) {
        *earlyReturn = fmi3False;
    }
    if (lastSuccessfulTime != NULL) {
        *lastSuccessfulTime = m->v.time;
    }
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return fail((instance_t *)instance, "scheduled execution is not supported");
}
