/* FMI 3.0, Model Exchange and co-simulation, each function a call of core.h, as fmi2.c
 * and fmi2_me.c are for FMI 2.0: one instance, one calling sequence and one set of
 * argument checks for both standards, and messages that name the fmi3 function. What
 * FMI 3.0 adds is mapped here:
 *  - the log callback takes a plain message (no format);
 *  - time is the independent variable (TIME_VALUE_REFERENCE), which only fmi3GetFloat64
 *    reads;
 *  - Float64 and Int32 for FMI 2.0's Real and Integer; the models have no other types;
 *  - co-simulation without event mode or early return, so fmi3DoStep never reports either.
 */
#include <stddef.h>

/* fmi3FunctionTypes.h declares the preemption callbacks as `void f()`, which clang flags */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#endif
#include "fmi3Functions.h"
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#include "core.h"

#define STATUS(call) ((fmi3Status)(call))

typedef char value_references_are_unsigned_int[sizeof(fmi3ValueReference) == sizeof(ValueReference) ? 1 : -1];
typedef char int32_is_int[sizeof(fmi3Int32) == sizeof(int) ? 1 : -1];

static void log_fmi3(const ModelInstance *comp, Status status, const char *category, const char *message) {
    ((fmi3LogMessageCallback)comp->logger)(comp->environment, (fmi3Status)status, category, message);
}

static fmi3Instance instantiate(fmi3String name, Interface interface, fmi3String token, fmi3Boolean loggingOn,
                                fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
                                const char *function) {
    return core_instantiate(name, STANDARD_FMI3, interface, token, loggingOn, log_fmi3, (Callback)log, environment,
                            function);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return STATUS(core_set_debug_logging(instance, loggingOn, nCategories, categories, "fmi3SetDebugLogging"));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
    return instantiate(instanceName, INTERFACE_MODEL_EXCHANGE, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, "fmi3InstantiateModelExchange");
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
    instance = instantiate(instanceName, INTERFACE_CO_SIMULATION, instantiationToken, loggingOn, instanceEnvironment,
                           logMessage, "fmi3InstantiateCoSimulation");
    if (instance != NULL && (eventModeUsed || nRequiredIntermediateVariables > 0)) {
        log_message(instance, STATUS_ERROR, "fmi3InstantiateCoSimulation: hasEventMode and intermediate updates "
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

void fmi3FreeInstance(fmi3Instance instance) { core_free(instance); }

/* FMI 2.0's fmi2SetupExperiment and fmi2EnterInitializationMode in one call. */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Status status = core_setup(instance, toleranceDefined, tolerance, startTime, "fmi3EnterInitializationMode");
    (void)stopTimeDefined, (void)stopTime;
    return STATUS(status == STATUS_OK ? core_enter_initialization(instance, "fmi3EnterInitializationMode") : status);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return STATUS(core_exit_initialization(instance, "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return STATUS(core_enter_event_mode(instance, "fmi3EnterEventMode"));
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return STATUS(core_terminate(instance, "fmi3Terminate")); }

fmi3Status fmi3Reset(fmi3Instance instance) { return STATUS(core_reset(instance, "fmi3Reset")); }

/* --- variables ------------------------------------------------------------------------ */

/* 1 when nValues matches nvr (every variable is a scalar), else logs and returns 0. */
static int scalars(fmi3Instance instance, Operation op, size_t nvr, size_t nValues, const char *function) {
    ModelInstance *comp = core_checked(instance, op, function);
    if (comp == NULL) return 0;
    if (nValues == nvr) return 1;
    log_message(comp, STATUS_ERROR, "%s: %lu values for %lu value references; every variable is a scalar", function,
                (unsigned long)nValues, (unsigned long)nvr);
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    if (!scalars(instance, OP_GET, nvr, nValues, "fmi3GetFloat64")) return fmi3Error;
    return STATUS(core_get_real(instance, vr, nvr, values, "fmi3GetFloat64"));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    if (!scalars(instance, OP_SET, nvr, nValues, "fmi3SetFloat64")) return fmi3Error;
    return STATUS(core_set_real(instance, vr, nvr, values, "fmi3SetFloat64"));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    if (!scalars(instance, OP_GET, nvr, nValues, "fmi3GetInt32")) return fmi3Error;
    return STATUS(core_get_integer(instance, vr, nvr, values, "fmi3GetInt32"));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    if (!scalars(instance, OP_SET, nvr, nValues, "fmi3SetInt32")) return fmi3Error;
    return STATUS(core_set_integer(instance, vr, nvr, values, "fmi3SetInt32"));
}

/* The models have variables of no other type: any value reference is wrong there. */
#define NO_SUCH_TYPE(Type, ValueType)                                                                       \
    fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,              \
                             ValueType values[], size_t nValues) {                                          \
        (void)values, (void)nValues;                                                                        \
        return STATUS(core_no_such_type(instance, OP_GET, vr, nvr, "fmi3Get" #Type));                                            \
    }                                                                                                       \
    fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,              \
                             const ValueType values[], size_t nValues) {                                    \
        (void)values, (void)nValues;                                                                        \
        return STATUS(core_no_such_type(instance, OP_SET, vr, nvr, "fmi3Set" #Type));                                            \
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
    return STATUS(core_no_such_type(instance, OP_GET, vr, nvr, "fmi3GetBinary"));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return STATUS(core_no_such_type(instance, OP_SET, vr, nvr, "fmi3SetBinary"));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)values;
    return STATUS(core_no_such_type(instance, OP_GET, vr, nvr, "fmi3GetClock"));
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)values;
    return STATUS(core_no_such_type(instance, OP_SET, vr, nvr, "fmi3SetClock"));
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    return STATUS(core_not_offered(instance, "fmi3GetNumberOfVariableDependencies", "the dependencies are in the modelDescription"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return STATUS(core_not_offered(instance, "fmi3GetVariableDependencies", "the dependencies are in the modelDescription"));
}

/* --- FMU state ------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return STATUS(core_get_fmu_state(instance, FMUState, "fmi3GetFMUState"));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return STATUS(core_set_fmu_state(instance, FMUState, "fmi3SetFMUState"));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return STATUS(core_free_fmu_state(instance, FMUState, "fmi3FreeFMUState"));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    return STATUS(core_serialized_size(instance, FMUState, size, "fmi3SerializedFMUStateSize"));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return STATUS(core_serialize(instance, FMUState, serializedState, size, "fmi3SerializeFMUState"));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return STATUS(core_deserialize(instance, serializedState, size, FMUState, "fmi3DeserializeFMUState"));
}

/* --- not offered (the modelDescription declares none of it) ---------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return STATUS(core_not_offered(instance, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives is false"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed, (void)sensitivity;
    (void)nSensitivity;
    return STATUS(core_not_offered(instance, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false"));
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return STATUS(core_not_offered(instance, "fmi3EnterConfigurationMode", "the models have no structural parameters"));
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return STATUS(core_not_offered(instance, "fmi3ExitConfigurationMode", "the models have no structural parameters"));
}

#define NO_CLOCKS "the models have no clocks"

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)intervals, (void)qualifiers;
    return STATUS(core_not_offered(instance, "fmi3GetIntervalDecimal", NO_CLOCKS));
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions, (void)qualifiers;
    return STATUS(core_not_offered(instance, "fmi3GetIntervalFraction", NO_CLOCKS));
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return STATUS(core_not_offered(instance, "fmi3GetShiftDecimal", NO_CLOCKS));
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return STATUS(core_not_offered(instance, "fmi3GetShiftFraction", NO_CLOCKS));
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr, (void)nvr, (void)intervals;
    return STATUS(core_not_offered(instance, "fmi3SetIntervalDecimal", NO_CLOCKS));
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return STATUS(core_not_offered(instance, "fmi3SetIntervalFraction", NO_CLOCKS));
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr, (void)nvr, (void)shifts;
    return STATUS(core_not_offered(instance, "fmi3SetShiftDecimal", NO_CLOCKS));
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr, (void)nvr, (void)counters, (void)resolutions;
    return STATUS(core_not_offered(instance, "fmi3SetShiftFraction", NO_CLOCKS));
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return STATUS(core_not_offered(instance, "fmi3EvaluateDiscreteStates", NO_CLOCKS));
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    return STATUS(core_not_offered(instance, "fmi3ActivateModelPartition", "scheduled execution is not offered"));
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return STATUS(core_not_offered(instance, "fmi3EnterStepMode", "hasEventMode is false: the FMU is in step mode after initialisation"));
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr, (void)nvr, (void)orders, (void)values, (void)nValues;
    return STATUS(core_not_offered(instance, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0"));
}

/* --- Model Exchange ------------------------------------------------------------------- */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (core_checked(instance, OP_UPDATE_DISCRETE_STATES, "fmi3UpdateDiscreteStates") == NULL) return fmi3Error;
    /* FMI 3.0 lets the importer pass NULL for what it does not want */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return STATUS(core_enter_continuous_time_mode(instance, "fmi3EnterContinuousTimeMode"));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    ModelInstance *comp = core_checked(instance, OP_COMPLETED_INTEGRATOR_STEP, "fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (comp == NULL || !non_null(comp, enterEventMode, "enterEventMode", "fmi3CompletedIntegratorStep") ||
        !non_null(comp, terminateSimulation, "terminateSimulation", "fmi3CompletedIntegratorStep"))
        return fmi3Error;
    *enterEventMode = *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    return STATUS(core_set_time(instance, time, "fmi3SetTime"));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return STATUS(core_set_continuous_states(instance, continuousStates, nContinuousStates,
                                             "fmi3SetContinuousStates"));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    return STATUS(core_get_derivatives(instance, derivatives, nContinuousStates,
                                       "fmi3GetContinuousStateDerivatives"));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    return STATUS(core_get_event_indicators(instance, nEventIndicators, "fmi3GetEventIndicators"));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return STATUS(core_get_continuous_states(instance, continuousStates, nContinuousStates,
                                             "fmi3GetContinuousStates"));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    return STATUS(core_get_nominals(instance, nominals, nContinuousStates, "fmi3GetNominalsOfContinuousStates"));
}

static fmi3Status count(fmi3Instance instance, size_t *n, size_t value, const char *function) {
    ModelInstance *comp = core_checked(instance, OP_ANY, function);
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
    ModelInstance *comp = instance;
    Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (comp != NULL && (!non_null(comp, eventHandlingNeeded, "eventHandlingNeeded", "fmi3DoStep") ||
                         !non_null(comp, terminateSimulation, "terminateSimulation", "fmi3DoStep") ||
                         !non_null(comp, earlyReturn, "earlyReturn", "fmi3DoStep") ||
                         !non_null(comp, lastSuccessfulTime, "lastSuccessfulTime", "fmi3DoStep")))
        return fmi3Error;
    status = core_do_step(instance, currentCommunicationPoint, communicationStepSize, "fmi3DoStep");
    if (comp != NULL) {
        *eventHandlingNeeded = *terminateSimulation = *earlyReturn = fmi3False;
        *lastSuccessfulTime = comp->s.time;
    }
    return STATUS(status);
}
