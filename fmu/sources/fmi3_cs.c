/* FMI 3.0 co-simulation interface of the fomuav-link plant: a thin layer over the FMI 2.0 one.
 *
 * Every fmi3 call is translated into the fmi2 call of fmi2_cs.c (compiled into the same
 * binary with its fmi2 symbols hidden, -DFOMUAV_FMI3 in fmu/build.py), so the FMI 3.0 FMU runs
 * exactly the code of the FMI 2.0 one: same states, same arithmetic, bit-identical outputs.
 *
 * Value references: FMI 3.0 needs them unique over all variables, FMI 2.0 numbers each type
 * from 0. Here Float64 k is vr k, Int32 k is VR_INT32_BASE + k, Boolean k is VR_BOOL_BASE + k
 * (fmu/variables.py renders the modelDescription with the same rule).
 * Memory: malloc/free (FMI 3.0 has no memory callbacks); the log goes to logMessage.
 * Not provided (fmi3Error with a logged reason): model exchange, scheduled execution, event
 * mode, clocks, intermediate updates, derivatives, types other than Float64/Int32/Boolean.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"
#include "variables.h"

#define VR_INT32_BASE 1000u
#define VR_BOOL_BASE 2000u
#define VR_TIME 3000u /* the independent variable "time": j * h, read only */
#define MAX_BATCH 512

typedef struct {
    fmi2Component inner;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Wrap;

static void *alloc2(size_t n, size_t size) { return calloc(n, size); }

static void log_from_fmi2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                 fmi2String message, ...) {
    Wrap *w = (Wrap *)env;
    (void)name;
    if (w && w->log) w->log(w->env, (fmi3Status)status, category, message);
}

static fmi3Status fail(fmi3Instance instance, const char *what) {
    Wrap *w = (Wrap *)instance;
    if (w && w->log) w->log(w->env, fmi3Error, "logStatusError", what);
    return fmi3Error;
}

/* ------------------------------------------------------------------ lifecycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    Wrap *w = (Wrap *)instance;
    if (!w) return fmi3Error;
    return (fmi3Status)fmi2SetDebugLogging(w->inner, loggingOn ? fmi2True : fmi2False, nCategories, categories);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    (void)earlyReturnAllowed;
    Wrap *w = (Wrap *)calloc(1, sizeof(Wrap));
    if (!w) return NULL;
    w->env = instanceEnvironment;
    w->log = logMessage;
    if (eventModeUsed) {
        fail(w, "fmi3InstantiateCoSimulation: event mode is not supported (hasEventMode=false)");
        free(w);
        return NULL;
    }
    fmi2CallbackFunctions cb = {log_from_fmi2, alloc2, free, NULL, w};
    w->inner = fmi2Instantiate(instanceName, fmi2CoSimulation, instantiationToken, resourcePath, &cb,
                               visible ? fmi2True : fmi2False, loggingOn ? fmi2True : fmi2False);
    if (!w->inner) {
        free(w);
        return NULL;
    }
    return w;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "this FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "this FMU supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Wrap *w = (Wrap *)instance;
    if (!w) return;
    fmi2FreeInstance(w->inner);
    free(w);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Wrap *w = (Wrap *)instance;
    if (!w) return fmi3Error;
    fmi2Status st = fmi2SetupExperiment(w->inner, toleranceDefined ? fmi2True : fmi2False, tolerance, startTime,
                                        stopTimeDefined ? fmi2True : fmi2False, stopTime);
    if (st > fmi2Warning) return (fmi3Status)st;
    return (fmi3Status)fmi2EnterInitializationMode(w->inner);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2ExitInitializationMode(w->inner) : fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2Terminate(w->inner) : fmi3Error;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2Reset(w->inner) : fmi3Error;
}

/* ------------------------------------------------------------------ getters and setters */

/* 0 if every vr is in [base, base + count) (then idx[] holds vr - base), else logs why not */
static int local_refs(Wrap *w, const char *fn, const fmi3ValueReference vr[], size_t nvr, size_t nValues,
                      unsigned base, unsigned count, fmi2ValueReference idx[]) {
    if (nvr > MAX_BATCH) return fail(w, "too many value references in one call (at most 512)"), 1;
    if (nValues != nvr) return fail(w, "nValues must equal nValueReferences (no arrays in this FMU)"), 1;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < base || vr[k] >= base + count) {
            char text[160];
            snprintf(text, sizeof text, "%s: value reference %u is not a variable of this type", fn, (unsigned)vr[k]);
            fail(w, text);
            return 1;
        }
        idx[k] = (fmi2ValueReference)(vr[k] - base);
    }
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    Wrap *w = (Wrap *)instance;
    fmi2ValueReference idx[MAX_BATCH];
    if (!w) return fmi3Error;
    for (size_t k = 0; k < nvr; k++)
        if (vr[k] == VR_TIME) { /* rare: one at a time */
            if (nValues != nvr) return fail(w, "nValues must equal nValueReferences (no arrays in this FMU)");
            for (size_t m = 0; m < nvr; m++) {
                fmi3Status st = vr[m] == VR_TIME
                                    ? (fmi3Status)fmi2GetRealStatus(w->inner, fmi2LastSuccessfulTime, &values[m])
                                    : fmi3GetFloat64(instance, &vr[m], 1, &values[m], 1);
                if (st > fmi3Warning) return st;
            }
            return fmi3OK;
        }
    if (local_refs(w, "fmi3GetFloat64", vr, nvr, nValues, 0u, N_REAL, idx)) return fmi3Error;
    return (fmi3Status)fmi2GetReal(w->inner, idx, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Wrap *w = (Wrap *)instance;
    fmi2ValueReference idx[MAX_BATCH];
    if (!w || local_refs(w, "fmi3SetFloat64", vr, nvr, nValues, 0u, N_REAL, idx)) return fmi3Error;
    return (fmi3Status)fmi2SetReal(w->inner, idx, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    Wrap *w = (Wrap *)instance;
    fmi2ValueReference idx[MAX_BATCH];
    fmi2Integer tmp[MAX_BATCH];
    if (!w || local_refs(w, "fmi3GetInt32", vr, nvr, nValues, VR_INT32_BASE, N_INTEGER, idx)) return fmi3Error;
    fmi2Status st = fmi2GetInteger(w->inner, idx, nvr, tmp);
    for (size_t k = 0; k < nvr && st <= fmi2Warning; k++) values[k] = (fmi3Int32)tmp[k];
    return (fmi3Status)st;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    Wrap *w = (Wrap *)instance;
    fmi2ValueReference idx[MAX_BATCH];
    fmi2Integer tmp[MAX_BATCH];
    if (!w || local_refs(w, "fmi3SetInt32", vr, nvr, nValues, VR_INT32_BASE, N_INTEGER, idx)) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) tmp[k] = (fmi2Integer)values[k];
    return (fmi3Status)fmi2SetInteger(w->inner, idx, nvr, tmp);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    Wrap *w = (Wrap *)instance;
    fmi2ValueReference idx[MAX_BATCH];
    fmi2Boolean tmp[MAX_BATCH];
    if (!w || local_refs(w, "fmi3GetBoolean", vr, nvr, nValues, VR_BOOL_BASE, N_BOOLEAN, idx)) return fmi3Error;
    fmi2Status st = fmi2GetBoolean(w->inner, idx, nvr, tmp);
    for (size_t k = 0; k < nvr && st <= fmi2Warning; k++) values[k] = tmp[k] ? fmi3True : fmi3False;
    return (fmi3Status)st;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    Wrap *w = (Wrap *)instance;
    fmi2ValueReference idx[MAX_BATCH];
    fmi2Boolean tmp[MAX_BATCH];
    if (!w || local_refs(w, "fmi3SetBoolean", vr, nvr, nValues, VR_BOOL_BASE, N_BOOLEAN, idx)) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) tmp[k] = values[k] ? fmi2True : fmi2False;
    return (fmi3Status)fmi2SetBoolean(w->inner, idx, nvr, tmp);
}

/* types this FMU has no variables of: any value reference is an error */
#define NO_VARIABLES(NAME, TYPE)                                                                                 \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, TYPE values[],             \
                    size_t nValues) {                                                                            \
        (void)vr, (void)values, (void)nValues;                                                                   \
        return nvr ? fail(instance, #NAME ": this FMU has no variables of this type") : fmi3OK;                  \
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

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    return nvr ? fail(instance, "fmi3GetBinary: this FMU has no binary variables") : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    return nvr ? fail(instance, "fmi3SetBinary: this FMU has no binary variables") : fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)values;
    return nvr ? fail(instance, "fmi3GetClock: this FMU has no clocks") : fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr, (void)values;
    return nvr ? fail(instance, "fmi3SetClock: this FMU has no clocks") : fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return fail(instance, "fmi3GetNumberOfVariableDependencies: not provided");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return fail(instance, "fmi3GetVariableDependencies: not provided");
}

/* ------------------------------------------------------------------ FMU states (the fmi2 ones) */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2GetFMUstate(w->inner, (fmi2FMUstate *)FMUState) : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2SetFMUstate(w->inner, (fmi2FMUstate)FMUState) : fmi3Error;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2FreeFMUstate(w->inner, (fmi2FMUstate *)FMUState) : fmi3Error;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2SerializedFMUstateSize(w->inner, (fmi2FMUstate)FMUState, size) : fmi3Error;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2SerializeFMUstate(w->inner, (fmi2FMUstate)FMUState, (fmi2Byte *)serializedState, size)
             : fmi3Error;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    Wrap *w = (Wrap *)instance;
    return w ? (fmi3Status)fmi2DeSerializeFMUstate(w->inner, (const fmi2Byte *)serializedState, size,
                                                   (fmi2FMUstate *)FMUState)
             : fmi3Error;
}

/* ------------------------------------------------------------------ not provided */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return fail(instance, "fmi3GetDirectionalDerivative: not provided");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return fail(instance, "fmi3GetAdjointDerivative: not provided");
}

#define NOT_PROVIDED(NAME)                                                                                       \
    fmi3Status NAME(fmi3Instance instance) { return fail(instance, #NAME ": not provided (co-simulation only)"); }
NOT_PROVIDED(fmi3EnterEventMode)
NOT_PROVIDED(fmi3EnterConfigurationMode)
NOT_PROVIDED(fmi3ExitConfigurationMode)
NOT_PROVIDED(fmi3EvaluateDiscreteStates)
NOT_PROVIDED(fmi3EnterContinuousTimeMode)
NOT_PROVIDED(fmi3EnterStepMode)

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return fail(instance, "fmi3GetIntervalDecimal: this FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return fail(instance, "fmi3GetIntervalFraction: this FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return fail(instance, "fmi3GetShiftDecimal: this FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return fail(instance, "fmi3GetShiftFraction: this FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return fail(instance, "fmi3SetIntervalDecimal: this FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return fail(instance, "fmi3SetIntervalFraction: this FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return fail(instance, "fmi3SetShiftDecimal: this FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return fail(instance, "fmi3SetShiftFraction: this FMU has no clocks");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    return fail(instance, "fmi3UpdateDiscreteStates: not provided (co-simulation only)");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return fail(instance, "fmi3CompletedIntegratorStep: model exchange only");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return fail(instance, "fmi3SetTime: model exchange only");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t n) {
    (void)continuousStates, (void)n;
    return fail(instance, "fmi3SetContinuousStates: model exchange only");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t n) {
    (void)derivatives, (void)n;
    return fail(instance, "fmi3GetContinuousStateDerivatives: model exchange only");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t n) {
    (void)eventIndicators, (void)n;
    return fail(instance, "fmi3GetEventIndicators: model exchange only");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t n) {
    (void)continuousStates, (void)n;
    return fail(instance, "fmi3GetContinuousStates: model exchange only");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t n) {
    (void)nominals, (void)n;
    return fail(instance, "fmi3GetNominalsOfContinuousStates: model exchange only");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return fail(instance, "fmi3GetNumberOfEventIndicators: model exchange only");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return fail(instance, "fmi3GetNumberOfContinuousStates: model exchange only");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return fail(instance, "fmi3GetOutputDerivatives: not provided");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return fail(instance, "fmi3ActivateModelPartition: scheduled execution only");
}

/* ------------------------------------------------------------------ co-simulation */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Wrap *w = (Wrap *)instance;
    if (!w) return fmi3Error;
    fmi2Status st = fmi2DoStep(w->inner, currentCommunicationPoint, communicationStepSize,
                               noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) {
        fmi2Real t = currentCommunicationPoint;
        fmi2GetRealStatus(w->inner, fmi2LastSuccessfulTime, &t);
        *lastSuccessfulTime = t;
    }
    return (fmi3Status)st;
}
