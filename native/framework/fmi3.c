/* FMI 3.0, Model Exchange and co-simulation, as a thin layer over the FMI 2.0 functions of
 * fmi2.c and fmi2_me.c: one instance, one calling sequence and one set of argument checks
 * for both standards. What FMI 3.0 adds is mapped here:
 *  - the log callback (a plain message, no format) through a forwarding FMI 2.0 logger;
 *  - time as the independent variable (TIME_VALUE_REFERENCE), which only fmi3GetFloat64 reads;
 *  - Float64 and Int32 for FMI 2.0's Real and Integer; the models have no other types;
 *  - co-simulation without event mode or early return, so fmi3DoStep never reports either.
 * Log messages name the FMI 2.0 function that did the checking.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

/* fmi3FunctionTypes.h declares the preemption callbacks as `void f()`, which clang flags */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#endif
#include "fmi3Functions.h"
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#include "fmu.h"

#define MESSAGE_SIZE 1024

/* What fmi2Instantiate keeps as the component environment of an FMI 3.0 instance. */
typedef struct {
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment environment;
} Fmi3Logger;

/* flexlink logs every message as ("%s", text); this renders whatever it gets. */
static void forward_log(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String format, ...) {
    const Fmi3Logger *logger = environment;
    char message[MESSAGE_SIZE];
    va_list args;
    (void)name;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    logger->log(logger->environment, (fmi3Status)status, category, message);
}

static fmi3Instance instantiate(fmi3String name, fmi2Type type, fmi3String token, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
    fmi2CallbackFunctions callbacks = {NULL, NULL, NULL, NULL, NULL};
    Fmi3Logger *logger = malloc(sizeof *logger);
    fmi2Component c;
    if (logger == NULL) return NULL;
    logger->log = log;
    logger->environment = environment;
    callbacks.logger = log != NULL ? forward_log : NULL;
    callbacks.componentEnvironment = logger;
    c = fmi2Instantiate(name, type, token, NULL, &callbacks, fmi2False, loggingOn ? fmi2True : fmi2False);
    if (c == NULL) free(logger);
    return c;
}

/* Logs that `function` is not offered (when the instance is valid and the phase allows it). */
static fmi3Status refuse(fmi3Instance instance, const char *function, const char *why) {
    ModelInstance *comp = checked(instance, ALL_PHASES, function);
    if (comp != NULL) log_message(comp, fmi2Error, "%s: %s", function, why);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return (fmi3Status)fmi2SetDebugLogging(instance, loggingOn ? fmi2True : fmi2False, nCategories, categories);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
    return instantiate(instanceName, fmi2ModelExchange, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    fmi3Instance instance;
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    instance = instantiate(instanceName, fmi2CoSimulation, instantiationToken, loggingOn, instanceEnvironment,
                           logMessage);
    if (instance != NULL && (eventModeUsed || nRequiredIntermediateVariables > 0)) {
        log_message(instance, fmi2Error, "fmi3InstantiateCoSimulation: hasEventMode and intermediate updates "
                    "are not offered");
        fmi3FreeInstance(instance);
        return NULL;
    }
    return instance;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)instanceEnvironment, (void)logMessage, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    return NULL; /* not declared in the modelDescription */
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (instance == NULL) return;
    free(((ModelInstance *)instance)->environment);
    fmi2FreeInstance(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    fmi2Status status = fmi2SetupExperiment(instance, toleranceDefined ? fmi2True : fmi2False, tolerance, startTime,
                                            stopTimeDefined ? fmi2True : fmi2False, stopTime);
    return (fmi3Status)(status == fmi2OK ? fmi2EnterInitializationMode(instance) : status);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return (fmi3Status)fmi2ExitInitializationMode(instance);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return (fmi3Status)fmi2EnterEventMode(instance); }

fmi3Status fmi3Terminate(fmi3Instance instance) { return (fmi3Status)fmi2Terminate(instance); }

fmi3Status fmi3Reset(fmi3Instance instance) { return (fmi3Status)fmi2Reset(instance); }

/* --- variables ------------------------------------------------------------------------ */

/* 1 when nValues matches nvr (every variable is a scalar), else logs and returns 0. */
static int scalars(fmi3Instance instance, size_t nvr, size_t nValues, const char *function) {
    ModelInstance *comp = checked(instance, ALL_PHASES, function);
    if (comp == NULL) return 0;
    if (nValues == nvr) return 1;
    log_message(comp, fmi2Error, "%s: %lu values for %lu value references; every variable is a scalar", function,
                (unsigned long)nValues, (unsigned long)nvr);
    return 0;
}

static int mentions_time(const fmi3ValueReference vr[], size_t nvr) {
    size_t i;
    for (i = 0; vr != NULL && i < nvr; i++)
        if (vr[i] == TIME_VALUE_REFERENCE) return 1;
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    size_t i;
    if (!scalars(instance, nvr, nValues, "fmi3GetFloat64")) return fmi3Error;
    if (!mentions_time(vr, nvr)) return (fmi3Status)fmi2GetReal(instance, vr, nvr, values);
    if (values == NULL) return (fmi3Status)fmi2GetReal(instance, vr, nvr, values); /* logs the NULL */
    for (i = 0; i < nvr; i++) {
        if (vr[i] == TIME_VALUE_REFERENCE) values[i] = ((ModelInstance *)instance)->s.time;
        else if (fmi2GetReal(instance, &vr[i], 1, &values[i]) != fmi2OK) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    if (!scalars(instance, nvr, nValues, "fmi3SetFloat64")) return fmi3Error;
    if (mentions_time(vr, nvr)) {
        log_message(instance, fmi2Error, "fmi3SetFloat64: time is the independent variable; fmi3SetTime sets it");
        return fmi3Error;
    }
    return (fmi3Status)fmi2SetReal(instance, vr, nvr, values);
}

/* fmi3Int32 is fmi2Integer on every platform flexlink targets. */
typedef char int32_is_fmi2_integer[sizeof(fmi3Int32) == sizeof(fmi2Integer) ? 1 : -1];

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    if (!scalars(instance, nvr, nValues, "fmi3GetInt32")) return fmi3Error;
    return (fmi3Status)fmi2GetInteger(instance, vr, nvr, (fmi2Integer *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    if (!scalars(instance, nvr, nValues, "fmi3SetInt32")) return fmi3Error;
    return (fmi3Status)fmi2SetInteger(instance, vr, nvr, (const fmi2Integer *)values);
}

/* The models have variables of no other type: any value reference is wrong there. */
static fmi3Status no_such_type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const char *function) {
    ModelInstance *comp = checked(instance, ALL_PHASES, function);
    if (comp == NULL) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (!non_null(comp, vr, "valueReferences", function)) return fmi3Error;
    log_message(comp, fmi2Error, "%s: value reference %u is not a variable of this type", function, (unsigned)vr[0]);
    return fmi3Error;
}

#define NO_SUCH_TYPE(Type, ValueType)                                                                       \
    fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,              \
                             ValueType values[], size_t nValues) {                                          \
        (void)values, (void)nValues;                                                                        \
        return no_such_type(instance, vr, nvr, "fmi3Get" #Type);                                            \
    }                                                                                                       \
    fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,              \
                             const ValueType values[], size_t nValues) {                                    \
        (void)values, (void)nValues;                                                                        \
        return no_such_type(instance, vr, nvr, "fmi3Set" #Type);                                            \
    }

NO_SUCH_TYPE(Float32, fmi3Float32)
NO_SUCH_TYPE(Int8, fmi3Int8)
NO_SUCH_TYPE(UInt8, fmi3UInt8)
NO_SUCH_TYPE(Int16, fmi3Int16)
NO_SUCH_TYPE(UInt16, fmi3UInt16)
NO_SUCH_TYPE(UInt32, fmi3UInt32)
NO_SUCH_TYPE(Int64, fmi3Int64)
NO_SUCH_TYPE(UInt64, fmi3UInt64)
NO_SUCH_TYPE(Boolean, fmi3Boolean)
NO_SUCH_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(instance, vr, nvr, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_type(instance, vr, nvr, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)values;
    return no_such_type(instance, vr, nvr, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)values;
    return no_such_type(instance, vr, nvr, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return refuse(instance, "fmi3GetNumberOfVariableDependencies", "the dependencies are in the modelDescription");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return refuse(instance, "fmi3GetVariableDependencies", "the dependencies are in the modelDescription");
}

/* --- FMU state ------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)fmi2GetFMUstate(instance, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return (fmi3Status)fmi2SetFMUstate(instance, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return (fmi3Status)fmi2FreeFMUstate(instance, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    return (fmi3Status)fmi2SerializedFMUstateSize(instance, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return (fmi3Status)fmi2SerializeFMUstate(instance, FMUState, (fmi2Byte *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return (fmi3Status)fmi2DeSerializeFMUstate(instance, (const fmi2Byte *)serializedState, size, FMUState);
}

/* --- not offered (the modelDescription declares none of it) ---------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return refuse(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return refuse(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return refuse(instance, "fmi3EnterConfigurationMode", "the models have no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return refuse(instance, "fmi3ExitConfigurationMode", "the models have no structural parameters");
}

#define NO_CLOCKS "the models have no clocks"

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return refuse(instance, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return refuse(instance, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return refuse(instance, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return refuse(instance, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return refuse(instance, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return refuse(instance, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return refuse(instance, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return refuse(instance, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return refuse(instance, "fmi3EvaluateDiscreteStates", NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return refuse(instance, "fmi3ActivateModelPartition", "scheduled execution is not offered");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return refuse(instance, "fmi3EnterStepMode", "hasEventMode is false: the FMU is in step mode after initialisation");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return refuse(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

/* --- Model Exchange ------------------------------------------------------------------- */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    fmi2EventInfo info;
    fmi2Status status = fmi2NewDiscreteStates(instance, &info);
    if (status != fmi2OK) return (fmi3Status)status;
    /* FMI 3.0 lets the importer pass NULL for what it does not want */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = info.newDiscreteStatesNeeded != fmi2False;
    if (terminateSimulation) *terminateSimulation = info.terminateSimulation != fmi2False;
    if (nominalsOfContinuousStatesChanged)
        *nominalsOfContinuousStatesChanged = info.nominalsOfContinuousStatesChanged != fmi2False;
    if (valuesOfContinuousStatesChanged)
        *valuesOfContinuousStatesChanged = info.valuesOfContinuousStatesChanged != fmi2False;
    if (nextEventTimeDefined) *nextEventTimeDefined = info.nextEventTimeDefined != fmi2False;
    if (nextEventTime) *nextEventTime = info.nextEventTime;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return (fmi3Status)fmi2EnterContinuousTimeMode(instance);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    fmi2Boolean enter = fmi2False, terminate = fmi2False;
    fmi2Status status;
    if (instance != NULL && (!non_null(instance, enterEventMode, "enterEventMode", "fmi3CompletedIntegratorStep") ||
                             !non_null(instance, terminateSimulation, "terminateSimulation",
                                       "fmi3CompletedIntegratorStep")))
        return fmi3Error;
    status = fmi2CompletedIntegratorStep(instance, noSetFMUStatePriorToCurrentPoint, &enter, &terminate);
    if (status != fmi2OK) return (fmi3Status)status;
    *enterEventMode = enter != fmi2False;
    *terminateSimulation = terminate != fmi2False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { return (fmi3Status)fmi2SetTime(instance, time); }

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return (fmi3Status)fmi2SetContinuousStates(instance, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    return (fmi3Status)fmi2GetDerivatives(instance, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    return (fmi3Status)fmi2GetEventIndicators(instance, eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return (fmi3Status)fmi2GetContinuousStates(instance, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    return (fmi3Status)fmi2GetNominalsOfContinuousStates(instance, nominals, nContinuousStates);
}

static fmi3Status count(fmi3Instance instance, size_t *n, size_t value, const char *function) {
    ModelInstance *comp = checked(instance, ALL_PHASES, function);
    if (comp == NULL || !non_null(comp, n, "count", function)) return fmi3Error;
    *n = value;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    return count(instance, nEventIndicators, 0, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    return count(instance, nContinuousStates, N_STATES, "fmi3GetNumberOfContinuousStates");
}

/* --- co-simulation -------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi2Status status;
    if (instance != NULL &&
        (!non_null(instance, eventHandlingNeeded, "eventHandlingNeeded", "fmi3DoStep") ||
         !non_null(instance, terminateSimulation, "terminateSimulation", "fmi3DoStep") ||
         !non_null(instance, earlyReturn, "earlyReturn", "fmi3DoStep") ||
         !non_null(instance, lastSuccessfulTime, "lastSuccessfulTime", "fmi3DoStep")))
        return fmi3Error;
    status = fmi2DoStep(instance, currentCommunicationPoint, communicationStepSize,
                        noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    if (instance != NULL) {
        *eventHandlingNeeded = *terminateSimulation = *earlyReturn = false;
        *lastSuccessfulTime = ((ModelInstance *)instance)->s.time;
    }
    return (fmi3Status)status;
}
