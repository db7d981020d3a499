/* The FMI 2.0 co-simulation API and what Model Exchange shares with it (fmi2_me.c has the
 * rest), once for every flexlink model.
 *
 * Every call checks its instance and pointers, then the calling sequence, then its
 * arguments; a rejected call logs why, returns fmi2Error and changes nothing, so the
 * master may go on (FMI would allow the FMU to refuse; refusing helps no one). A doStep
 * whose numerics fail returns fmi2Error too and keeps the state at the start of the step,
 * so the master can restore a saved state or retry with a smaller step.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

/* A master's time may differ from ours by accumulated rounding; more than this is a
 * mismatch (the same bound as the pythonfmu slave). */
#define TIME_TOLERANCE 1e-9
#define MESSAGE_SIZE 1024


/* An FMU state, in memory and serialised alike: this header, then CommonState, then the
 * model data. The identifier and GUID reject a blob of another model or another build. */
typedef struct {
    char identifier[64];
    char guid[48];
    unsigned long size;
} StateHeader;

#define STATE_SIZE (sizeof(StateHeader) + sizeof(CommonState) + model_data_size)

static const char *phase_name(Phase phase) {
    switch (phase) {
    case PHASE_INSTANTIATED: return "instantiated";
    case PHASE_INITIALIZATION: return "initialization mode";
    case PHASE_STEPPING: return "stepping";
    case PHASE_TERMINATED: return "terminated";
    case PHASE_EVENT: return "event mode";
    case PHASE_CONTINUOUS: return "continuous-time mode";
    }
    return "an unknown phase";
}

/* --- logging and checks --------------------------------------------------------------- */

void log_message(const ModelInstance *comp, fmi2Status status, const char *format, ...) {
    char message[MESSAGE_SIZE];
    va_list args;
    if (comp->logger == NULL || (status < fmi2Error && !comp->debug_logging)) return;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    comp->logger(comp->environment, comp->name, status,
                 status >= fmi2Error ? "logStatusError" : "logAll", "%s", message);
}

ModelInstance *checked(fmi2Component c, int phases, const char *function) {
    ModelInstance *comp = (ModelInstance *)c;
    if (comp == NULL) return NULL;
    if (!(comp->s.phase & phases)) {
        log_message(comp, fmi2Error, "%s is not allowed in %s", function, phase_name(comp->s.phase));
        return NULL;
    }
    return comp;
}

int non_null(const ModelInstance *comp, const void *pointer, const char *what, const char *function) {
    if (pointer != NULL) return 1;
    log_message(comp, fmi2Error, "%s: %s is NULL", function, what);
    return 0;
}

/* Index of a value reference in model_variables (sorted by vr), or -1. */
static int variable_index(fmi2ValueReference vr) {
    int low = 0, high = N_VARIABLES - 1;
    while (low <= high) {
        int middle = (low + high) / 2;
        if (model_variables[middle].vr == vr) return middle;
        if (model_variables[middle].vr < vr) low = middle + 1;
        else high = middle - 1;
    }
    return -1;
}

static const char *const TYPE_NAMES[] = {"Real", "Integer"};

/* Index of a variable that may be accessed as `type`, or -1 after logging why not. */
static int typed_index(const ModelInstance *comp, fmi2ValueReference vr, VariableType type,
                       const char *function) {
    int idx = variable_index(vr);
    if (idx < 0) {
        log_message(comp, fmi2Error, "%s: unknown value reference %u", function, (unsigned)vr);
    } else if (model_variables[idx].type != type) {
        log_message(comp, fmi2Error, "%s: %s (value reference %u) is %s, not %s", function,
                    model_variables[idx].name, (unsigned)vr, TYPE_NAMES[model_variables[idx].type],
                    TYPE_NAMES[type]);
        idx = -1;
    }
    return idx;
}

/* Whether this variable may take `value` now; logs why not. */
static int settable(const ModelInstance *comp, int idx, double value, const char *function) {
    const VariableInfo *v = &model_variables[idx];
    if (v->causality == CAUSALITY_OUTPUT || v->causality == CAUSALITY_LOCAL) {
        log_message(comp, fmi2Error, "%s: %s is an %s and cannot be set", function, v->name,
                    v->causality == CAUSALITY_OUTPUT ? "output" : "local variable");
        return 0;
    }
    if (v->causality == CAUSALITY_PARAMETER && (comp->s.phase & INITIALIZED_PHASES)) {
        log_message(comp, fmi2Error, "%s: parameter %s is fixed after initialisation; the value %.17g "
                    "was ignored", function, v->name, value);
        return 0;
    }
    if (!isfinite(value)) {
        log_message(comp, fmi2Error, "%s: %s = %g is not finite; it keeps its last good value %.17g",
                    function, v->name, value, comp->s.values[idx]);
        return 0;
    }
    return 1;
}

int reject_parameter(const ModelInstance *comp, int idx, const char *reason) {
    log_message(comp, fmi2Error, "parameter %s = %.17g is invalid: %s", model_variables[idx].name,
                comp->s.values[idx], reason);
    return 0;
}

int require_finite(const ModelInstance *comp, int idx) {
    return isfinite(comp->s.values[idx]) || reject_parameter(comp, idx, "must be a finite number");
}

int require_positive(const ModelInstance *comp, int idx) {
    return require_finite(comp, idx) &&
           (comp->s.values[idx] > 0.0 || reject_parameter(comp, idx, "must be positive"));
}

int require_non_negative(const ModelInstance *comp, int idx) {
    return require_finite(comp, idx) &&
           (comp->s.values[idx] >= 0.0 || reject_parameter(comp, idx, "must not be negative"));
}

int require_efficiency(const ModelInstance *comp, int idx) {
    double value = comp->s.values[idx];
    return require_finite(comp, idx) &&
           ((value > 0.0 && value <= 1.0) || reject_parameter(comp, idx, "an efficiency must lie in (0, 1]"));
}

/* --- lifecycle ------------------------------------------------------------------------ */

/* The state right after instantiation: start values, and the outputs of the default
 * parameters (which are always valid), as the pythonfmu variant publishes them. */
static fmi2Status restart(ModelInstance *comp) {
    int i;
    comp->s.phase = PHASE_INSTANTIATED;
    comp->s.time = 0.0;
    comp->s.tolerance = 0.0;
    for (i = 0; i < N_VARIABLES; i++) comp->s.values[i] = model_variables[i].start;
    if (model_initialize(comp, comp->data) != fmi2OK) return fmi2Error;
    model_publish(comp->data, comp->s.values);
    return fmi2OK;
}

static void free_instance(ModelInstance *comp) {
    free(comp->name);
    free(comp->data);
    free(comp->scratch);
    free(comp);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    ModelInstance *comp;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || instanceName == NULL) return NULL;
    comp = calloc(1, sizeof *comp);
    if (comp == NULL) return NULL;
    comp->logger = functions->logger;
    comp->environment = functions->componentEnvironment;
    comp->debug_logging = loggingOn;
    comp->name = malloc(strlen(instanceName) + 1);
    comp->data = calloc(1, model_data_size);
    comp->scratch = calloc(1, model_data_size);
    if (comp->name == NULL || comp->data == NULL || comp->scratch == NULL) {
        free_instance(comp);
        return NULL;
    }
    strcpy(comp->name, instanceName);
    comp->type = fmuType;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        log_message(comp, fmi2Error, "fmi2Instantiate: unknown fmuType %d", (int)fmuType);
    } else if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_message(comp, fmi2Error, "fmi2Instantiate: GUID %s does not match this binary's %s",
                    fmuGUID ? fmuGUID : "(NULL)", MODEL_GUID);
    } else if (restart(comp) == fmi2OK) {
        return comp;
    }
    free_instance(comp);
    return NULL;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c != NULL) free_instance((ModelInstance *)c);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2SetDebugLogging");
    size_t i;
    if (comp == NULL) return fmi2Error;
    if (nCategories > 0 && !non_null(comp, categories, "categories", "fmi2SetDebugLogging")) return fmi2Error;
    for (i = 0; i < nCategories; i++) {
        if (categories[i] == NULL ||
            (strcmp(categories[i], "logAll") != 0 && strcmp(categories[i], "logStatusError") != 0)) {
            log_message(comp, fmi2Error, "fmi2SetDebugLogging: unknown log category %s",
                        categories[i] ? categories[i] : "(NULL)");
            return fmi2Error;
        }
    }
    comp->debug_logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ModelInstance *comp = checked(c, PHASE_INSTANTIATED, "fmi2SetupExperiment");
    (void)stopTimeDefined;
    (void)stopTime;
    if (comp == NULL) return fmi2Error;
    if (!isfinite(startTime) || (toleranceDefined && !(isfinite(tolerance) && tolerance > 0.0))) {
        log_message(comp, fmi2Error, "fmi2SetupExperiment: start time %g and tolerance %g must be finite, "
                    "the tolerance positive", startTime, tolerance);
        return fmi2Error;
    }
    comp->s.time = startTime;
    comp->s.tolerance = toleranceDefined ? tolerance : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ModelInstance *comp = checked(c, PHASE_INSTANTIATED, "fmi2EnterInitializationMode");
    if (comp == NULL) return fmi2Error;
    comp->s.phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ModelInstance *comp = checked(c, PHASE_INITIALIZATION, "fmi2ExitInitializationMode");
    void *prepared;
    if (comp == NULL) return fmi2Error;
    /* Prepared aside, so rejected parameters leave the instance as it was: the master can
     * correct them and call again. */
    if (model_initialize(comp, comp->scratch) != fmi2OK) return fmi2Error;
    prepared = comp->scratch;
    comp->scratch = comp->data;
    comp->data = prepared;
    model_publish(comp->data, comp->s.values);
    comp->s.phase = comp->type == fmi2ModelExchange ? PHASE_EVENT : PHASE_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ModelInstance *comp = checked(c, INITIALIZED_PHASES, "fmi2Terminate");
    if (comp == NULL) return fmi2Error;
    comp->s.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2Reset");
    if (comp == NULL) return fmi2Error;
    return restart(comp);
}

/* --- get and set ---------------------------------------------------------------------- */

static fmi2Status get_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, VariableType type,
                             fmi2Real *reals, fmi2Integer *integers, const char *function) {
    ModelInstance *comp = checked(c, ALL_PHASES, function);
    size_t i;
    int accelerations_fresh = 0; /* computed on demand, once per call */
    if (comp == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!non_null(comp, vr, "vr", function) ||
        !non_null(comp, type == TYPE_REAL ? (void *)reals : (void *)integers, "value", function))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        int idx = typed_index(comp, vr[i], type, function);
        if (idx < 0) return fmi2Error;
        if (IS_ACCELERATION(idx) && !accelerations_fresh) {
            if (publish_derivatives(comp, function) != fmi2OK) return fmi2Error;
            accelerations_fresh = 1;
        }
        if (type == TYPE_REAL) reals[i] = comp->s.values[idx];
        else integers[i] = (fmi2Integer)comp->s.values[idx];
    }
    return fmi2OK;
}

/* All values are checked before any is stored: a rejected call changes nothing. */
static fmi2Status set_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, VariableType type,
                             const fmi2Real *reals, const fmi2Integer *integers, const char *function) {
    ModelInstance *comp = checked(c, SETTABLE_PHASES, function);
    size_t i;
    if (comp == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!non_null(comp, vr, "vr", function) ||
        !non_null(comp, type == TYPE_REAL ? (const void *)reals : (const void *)integers, "value", function))
        return fmi2Error;
    for (i = 0; i < nvr; i++) {
        int idx = typed_index(comp, vr[i], type, function);
        if (idx < 0 || !settable(comp, idx, type == TYPE_REAL ? reals[i] : integers[i], function))
            return fmi2Error;
    }
    for (i = 0; i < nvr; i++)
        comp->s.values[variable_index(vr[i])] = type == TYPE_REAL ? reals[i] : integers[i];
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values(c, vr, nvr, TYPE_REAL, value, NULL, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return get_values(c, vr, nvr, TYPE_INTEGER, NULL, value, "fmi2GetInteger");
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return set_values(c, vr, nvr, TYPE_REAL, value, NULL, "fmi2SetReal");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return set_values(c, vr, nvr, TYPE_INTEGER, NULL, value, "fmi2SetInteger");
}

/* The models have no Boolean or String variables: any value reference is wrong here. */
static fmi2Status no_such_type(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, int phases,
                               const char *function) {
    ModelInstance *comp = checked(c, phases, function);
    if (comp == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (!non_null(comp, vr, "vr", function)) return fmi2Error;
    log_message(comp, fmi2Error, "%s: value reference %u is not a variable of this type", function,
                (unsigned)vr[0]);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return no_such_type(c, vr, nvr, ALL_PHASES, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    return no_such_type(c, vr, nvr, ALL_PHASES, "fmi2GetString");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)value;
    return no_such_type(c, vr, nvr, SETTABLE_PHASES, "fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    return no_such_type(c, vr, nvr, SETTABLE_PHASES, "fmi2SetString");
}

/* --- stepping ------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ModelInstance *comp = checked(c, PHASE_STEPPING, "fmi2DoStep");
    double t = currentCommunicationPoint, h = communicationStepSize;
    fmi2Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (comp == NULL) return fmi2Error;
    if (!(isfinite(h) && h > 0.0)) {
        log_message(comp, fmi2Error, "fmi2DoStep: communication step size %g must be positive and finite", h);
        return fmi2Error;
    }
    if (!isfinite(t) || fabs(t - comp->s.time) > TIME_TOLERANCE * fmax(1.0, fabs(comp->s.time))) {
        log_message(comp, fmi2Error, "fmi2DoStep: currentCommunicationPoint %.17g does not match the FMU "
                    "time %.17g", t, comp->s.time);
        return fmi2Error;
    }
    status = model_step(comp, h);
    if (status != fmi2OK) return status;
    comp->s.time = t + h;
    model_publish(comp->data, comp->s.values);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2CancelStep");
    if (comp == NULL) return fmi2Error;
    log_message(comp, fmi2Error, "fmi2CancelStep: doStep runs synchronously; there is nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2SetRealInputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    if (comp == NULL) return fmi2Error;
    log_message(comp, fmi2Error, "fmi2SetRealInputDerivatives: inputs are held over a step "
                "(canInterpolateInputs is false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2GetRealOutputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    if (comp == NULL) return fmi2Error;
    log_message(comp, fmi2Error, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2GetDirectionalDerivative");
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    if (comp == NULL) return fmi2Error;
    log_message(comp, fmi2Error, "fmi2GetDirectionalDerivative: providesDirectionalDerivative is false");
    return fmi2Error;
}

/* doStep is synchronous, so only the last successful time and "not terminated" exist. */
static fmi2Status no_status(fmi2Component c, const char *function) {
    ModelInstance *comp = checked(c, ALL_PHASES, function);
    if (comp == NULL) return fmi2Error;
    log_message(comp, fmi2Error, "%s: no such status of a synchronous doStep", function);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2GetRealStatus");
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
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2GetBooleanStatus");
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

static void write_header(StateHeader *header) {
    memset(header, 0, sizeof *header);
    strncpy(header->identifier, MODEL_IDENTIFIER, sizeof header->identifier - 1);
    strncpy(header->guid, MODEL_GUID, sizeof header->guid - 1);
    header->size = (unsigned long)STATE_SIZE;
}

/* A phase of this instance's interface: a co-simulation state does not fit a Model Exchange
 * instance, nor the reverse. */
static int known_phase(const ModelInstance *comp, Phase phase) {
    if (phase == PHASE_INSTANTIATED || phase == PHASE_INITIALIZATION || phase == PHASE_TERMINATED) return 1;
    if (comp->type == fmi2ModelExchange) return phase == PHASE_EVENT || phase == PHASE_CONTINUOUS;
    return phase == PHASE_STEPPING;
}

/* Whether `size` bytes at `blob` are a state of this very model and build; logs why not.
 * Both the length given and the header's must be this build's STATE_SIZE: a blob whose
 * header merely agrees with a short length would otherwise be copied past its end. The
 * phase is checked because it selects the functions allowed; the rest of the content is trusted. */
static int state_fits(const ModelInstance *comp, const void *blob, size_t size, const char *function) {
    StateHeader header, expected;
    Phase phase;
    if (size < sizeof header) {
        log_message(comp, fmi2Error, "%s: %lu bytes are too few for an FMU state", function, (unsigned long)size);
        return 0;
    }
    memcpy(&header, blob, sizeof header);
    write_header(&expected);
    if (memcmp(header.identifier, expected.identifier, sizeof header.identifier) != 0 ||
        memcmp(header.guid, expected.guid, sizeof header.guid) != 0) {
        header.identifier[sizeof header.identifier - 1] = '\0';
        log_message(comp, fmi2Error, "%s: the FMU state belongs to %s, not to %s %s", function,
                    header.identifier, MODEL_IDENTIFIER, MODEL_GUID);
        return 0;
    }
    if (size != STATE_SIZE || header.size != STATE_SIZE) {
        log_message(comp, fmi2Error, "%s: the FMU state has %lu bytes and its header says %lu; this build's "
                    "state has %lu", function, (unsigned long)size, header.size, (unsigned long)STATE_SIZE);
        return 0;
    }
    memcpy(&phase, (const unsigned char *)blob + sizeof header + offsetof(CommonState, phase), sizeof phase);
    if (!known_phase(comp, phase)) {
        log_message(comp, fmi2Error, "%s: the FMU state is corrupt or of the other interface (phase %d)",
                    function, (int)phase);
        return 0;
    }
    return 1;
}

static void save(const ModelInstance *comp, unsigned char *blob) {
    StateHeader header;
    write_header(&header);
    memcpy(blob, &header, sizeof header);
    memcpy(blob + sizeof header, &comp->s, sizeof comp->s);
    memcpy(blob + sizeof header + sizeof comp->s, comp->data, model_data_size);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2GetFMUstate");
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2GetFMUstate")) return fmi2Error;
    /* FMI: a non-NULL *FMUstate is a state of ours to overwrite. */
    if (*FMUstate != NULL && !state_fits(comp, *FMUstate, STATE_SIZE, "fmi2GetFMUstate")) return fmi2Error;
    if (*FMUstate == NULL) *FMUstate = malloc(STATE_SIZE);
    if (*FMUstate == NULL) {
        log_message(comp, fmi2Error, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    save(comp, *FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2SetFMUstate");
    const unsigned char *blob = FMUstate;
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2SetFMUstate") ||
        !state_fits(comp, FMUstate, STATE_SIZE, "fmi2SetFMUstate"))
        return fmi2Error;
    memcpy(&comp->s, blob + sizeof(StateHeader), sizeof comp->s);
    memcpy(comp->data, blob + sizeof(StateHeader) + sizeof comp->s, model_data_size);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2FreeFMUstate");
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2FreeFMUstate")) return fmi2Error;
    free(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2SerializedFMUstateSize");
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2SerializedFMUstateSize") ||
        !non_null(comp, size, "size", "fmi2SerializedFMUstateSize"))
        return fmi2Error;
    *size = STATE_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2SerializeFMUstate");
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2SerializeFMUstate") ||
        !non_null(comp, serializedState, "serializedState", "fmi2SerializeFMUstate") ||
        !state_fits(comp, FMUstate, STATE_SIZE, "fmi2SerializeFMUstate"))
        return fmi2Error;
    if (size != STATE_SIZE) {
        log_message(comp, fmi2Error, "fmi2SerializeFMUstate: the buffer has %lu bytes, the state %lu",
                    (unsigned long)size, (unsigned long)STATE_SIZE);
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, STATE_SIZE);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2DeSerializeFMUstate");
    if (comp == NULL || !non_null(comp, serializedState, "serializedState", "fmi2DeSerializeFMUstate") ||
        !non_null(comp, FMUstate, "FMUstate", "fmi2DeSerializeFMUstate") ||
        !state_fits(comp, serializedState, size, "fmi2DeSerializeFMUstate"))
        return fmi2Error;
    if (*FMUstate != NULL && !state_fits(comp, *FMUstate, STATE_SIZE, "fmi2DeSerializeFMUstate"))
        return fmi2Error;
    if (*FMUstate == NULL) *FMUstate = malloc(STATE_SIZE);
    if (*FMUstate == NULL) {
        log_message(comp, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(*FMUstate, serializedState, STATE_SIZE);
    return fmi2OK;
}
