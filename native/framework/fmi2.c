/* FMI 2.0: the functions both interfaces share and co-simulation, each a call of core.h.
 * fmi2_me.c has Model Exchange's own functions. */
#include "fmi2Functions.h"
#include "core.h"

#define STATUS(call) ((fmi2Status)(call))

typedef char value_references_are_unsigned_int[sizeof(fmi2ValueReference) == sizeof(ValueReference) ? 1 : -1];
typedef char integers_are_int[sizeof(fmi2Integer) == sizeof(int) ? 1 : -1];

/* flexlink logs every message as ("%s", text): the FMI 2.0 logger is printf-like. */
static void log_fmi2(const ModelInstance *comp, Status status, const char *category, const char *message) {
    ((fmi2CallbackLogger)comp->logger)(comp->environment, comp->name, (fmi2Status)status, category, "%s", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    ModelInstance *comp;
    (void)fmuResourceLocation, (void)visible;
    if (functions == NULL) return NULL;
    comp = core_instantiate(instanceName, STANDARD_FMI2,
                            fmuType == fmi2ModelExchange ? INTERFACE_MODEL_EXCHANGE : INTERFACE_CO_SIMULATION, fmuGUID,
                            loggingOn != fmi2False, log_fmi2, (Callback)functions->logger,
                            functions->componentEnvironment, "fmi2Instantiate");
    if (comp != NULL && fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        log_message(comp, STATUS_ERROR, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
        core_free(comp);
        return NULL;
    }
    return comp;
}

void fmi2FreeInstance(fmi2Component c) { core_free(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return STATUS(core_set_debug_logging(c, loggingOn != fmi2False, nCategories, categories, "fmi2SetDebugLogging"));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)stopTimeDefined, (void)stopTime;
    return STATUS(core_setup(c, toleranceDefined != fmi2False, tolerance, startTime, "fmi2SetupExperiment"));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return STATUS(core_enter_initialization(c, "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return STATUS(core_exit_initialization(c, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) { return STATUS(core_terminate(c, "fmi2Terminate")); }

fmi2Status fmi2Reset(fmi2Component c) { return STATUS(core_reset(c, "fmi2Reset")); }

/* --- get and set ---------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return STATUS(core_get_real(c, vr, nvr, value, "fmi2GetReal"));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return STATUS(core_get_integer(c, vr, nvr, value, "fmi2GetInteger"));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return STATUS(core_set_real(c, vr, nvr, value, "fmi2SetReal"));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return STATUS(core_set_integer(c, vr, nvr, value, "fmi2SetInteger"));
}

/* The models have no Boolean or String variables. */
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return STATUS(core_no_such_type(c, OP_GET, vr, nvr, "fmi2GetBoolean"));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    return STATUS(core_no_such_type(c, OP_GET, vr, nvr, "fmi2GetString"));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)value;
    return STATUS(core_no_such_type(c, OP_SET, vr, nvr, "fmi2SetBoolean"));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    return STATUS(core_no_such_type(c, OP_SET, vr, nvr, "fmi2SetString"));
}

/* --- co-simulation -------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return STATUS(core_do_step(c, currentCommunicationPoint, communicationStepSize, "fmi2DoStep"));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return STATUS(core_not_offered(c, "fmi2CancelStep", "doStep runs synchronously; there is nothing to cancel"));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return STATUS(core_not_offered(c, "fmi2SetRealInputDerivatives",
                                   "inputs are held over a step (canInterpolateInputs is false)"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return STATUS(core_not_offered(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0"));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return STATUS(core_not_offered(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false"));
}

/* doStep is synchronous, so only the last successful time and "not terminated" exist;
 * FMI 2.0 answers any other status with fmi2Discard. */
static fmi2Status no_status(fmi2Component c, const char *function) {
    ModelInstance *comp = core_checked(c, OP_ANY, function);
    if (comp == NULL) return fmi2Error;
    log_message(comp, STATUS_ERROR, "%s: no such status of a synchronous doStep", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ModelInstance *comp = core_checked(c, OP_ANY, "fmi2GetRealStatus");
    if (comp == NULL || !non_null(comp, value, "value", "fmi2GetRealStatus")) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return no_status(c, "fmi2GetRealStatus");
    *value = comp->s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ModelInstance *comp = core_checked(c, OP_ANY, "fmi2GetBooleanStatus");
    if (comp == NULL || !non_null(comp, value, "value", "fmi2GetBooleanStatus")) return fmi2Error;
    if (s != fmi2Terminated) return no_status(c, "fmi2GetBooleanStatus");
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

/* --- FMU state ------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return STATUS(core_get_fmu_state(c, FMUstate, "fmi2GetFMUstate"));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return STATUS(core_set_fmu_state(c, FMUstate, "fmi2SetFMUstate"));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return STATUS(core_free_fmu_state(c, FMUstate, "fmi2FreeFMUstate"));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return STATUS(core_serialized_size(c, FMUstate, size, "fmi2SerializedFMUstateSize"));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    return STATUS(core_serialize(c, FMUstate, (unsigned char *)serializedState, size, "fmi2SerializeFMUstate"));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return STATUS(core_deserialize(c, (const unsigned char *)serializedState, size, FMUstate,
                                   "fmi2DeSerializeFMUstate"));
}
