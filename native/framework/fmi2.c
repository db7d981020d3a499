/* The FMI 2.0 co-simulation API and what Model Exchange shares with it (fmi2_me.c has the
 * rest), once for every flexlink model.
 *
 * Every call checks its instance and pointers, then the calling sequence, then its
 * arguments; a rejected call logs why, returns fmi2Error and changes nothing, so the
 * master may go on (FMI would allow the FMU to refuse; refusing helps no one). A doStep
 * whose numerics fail returns fmi2Error too and keeps the state at the start of the step,
 * so the master can restore a saved state or retry with a smaller step.
 */
/* mingw-w64's own printf, C99's %g: number_text must print as on every other platform */
#define __USE_MINGW_ANSI_STDIO 1
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu.h"
#include "state.h"

/* A master's time may differ from ours by accumulated rounding; more than this is a
 * mismatch (the same bound as the pythonfmu slave). */
#define TIME_TOLERANCE 1e-9
#define MESSAGE_SIZE 1024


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

const char *number_text(double value, char buffer[NUMBER_TEXT_SIZE]) {
    int digits;
    for (digits = 15; digits < 17; digits++) {
        snprintf(buffer, NUMBER_TEXT_SIZE, "%.*g", digits, value);
        if (!isfinite(value) || strtod(buffer, NULL) == value) return buffer;
    }
    snprintf(buffer, NUMBER_TEXT_SIZE, "%.17g", value);
    return buffer;
}

int reject_parameter(const ModelInstance *comp, int idx, const char *reason) {
    char text[NUMBER_TEXT_SIZE];
    log_message(comp, fmi2Error, "parameter %s = %s is invalid: %s", model_variables[idx].name,
                number_text(comp->s.values[idx], text), reason);
    return 0;
}

/* The generated rule of one parameter (flexlink.runtime.interface.Variable.problem). */
const char *parameter_problem(int idx, double value) {
    int i;
    for (i = 0; i < N_PARAMETERS; i++) {
        const ParameterRule *rule = &parameter_rules[i];
        if (rule->idx != idx) continue;
        if (!isfinite(value)) return "must be a finite number";
        if ((rule->integer && value != floor(value)) || value < rule->low || (rule->low_open && value == rule->low) ||
            value > rule->high || (rule->high_open && value == rule->high))
            return rule->requirement;
        return NULL;
    }
    return NULL;
}

int integer_value(double value) {
    return isfinite(value) && value == floor(value) && value >= -2147483648.0 && value <= 2147483647.0;
}

/* Every parameter against its rule, in value-reference order as the Python check goes. */
static int parameters_valid(const ModelInstance *comp) {
    int i;
    for (i = 0; i < N_PARAMETERS; i++) {
        int idx = parameter_rules[i].idx;
        const char *problem = parameter_problem(idx, comp->s.values[idx]);
        if (problem != NULL) return reject_parameter(comp, idx, problem);
    }
    return 1;
}

#define LOGGED "" /* the model refused and logged why itself */
#define REASON_SIZE 160

/* The model from comp's parameters into `data`: NULL, LOGGED or why it is unusable. */
static const char *set_up(const ModelInstance *comp, void *data, char reason[REASON_SIZE]) {
    double values[N_VARIABLES];
    const char *unusable = NULL;
    int i;
    if (model_initialize(comp, data, &unusable) != fmi2OK) return unusable != NULL ? unusable : LOGGED;
    memcpy(values, comp->s.values, sizeof values);
    model_publish(data, values);
    for (i = 0; i < N_VARIABLES; i++)
        if ((model_variables[i].causality == CAUSALITY_OUTPUT || model_variables[i].causality == CAUSALITY_LOCAL) &&
            !isfinite(values[i])) {
            snprintf(reason, REASON_SIZE, "gives a non-finite initial %s", model_variables[i].name);
            return reason;
        }
    return NULL;
}

/* The parameter to name for an unusable model: the first (by value reference) whose
 * default alone makes it usable, else the first that differs from its default
 * (flexlink.runtime.model.Model._culprit). Trials run silently in `data`. */
static int culprit(const ModelInstance *comp, void *data) {
    ModelInstance trial = *comp;
    char reason[REASON_SIZE];
    int i, first_changed = -1;
    trial.logger = NULL;
    for (i = 0; i < N_PARAMETERS; i++) {
        int idx = parameter_rules[i].idx;
        if (comp->s.values[idx] == model_variables[idx].start) continue;
        if (first_changed < 0) first_changed = idx;
        trial.s = comp->s;
        trial.s.values[idx] = model_variables[idx].start;
        if (parameters_valid(&trial) && set_up(&trial, data, reason) == NULL) return idx;
    }
    return first_changed >= 0 ? first_changed : parameter_rules[0].idx;
}

fmi2Status prepare_model(const ModelInstance *comp, void *data) {
    char text[REASON_SIZE];
    const char *reason;
    if (!parameters_valid(comp)) return fmi2Error;
    reason = set_up(comp, data, text);
    if (reason == NULL) return fmi2OK;
    if (reason[0] != '\0') {
        /* the culprit's trials overwrite the reason's buffer */
        char kept[REASON_SIZE];
        snprintf(kept, sizeof kept, "%s", reason);
        reject_parameter(comp, culprit(comp, data), kept);
    }
    return fmi2Error;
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
    if (prepare_model(comp, comp->data) != fmi2OK) return fmi2Error;
    comp->built_from = comp->s;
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
    if (prepare_model(comp, comp->scratch) != fmi2OK) return fmi2Error;
    prepared = comp->scratch;
    comp->scratch = comp->data;
    comp->data = prepared;
    comp->built_from = comp->s;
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
        if (type == TYPE_INTEGER && !integer_value(comp->s.values[idx])) {
            char text[NUMBER_TEXT_SIZE];
            log_message(comp, fmi2Error, "%s: %s holds %s, not a 32-bit whole number", function,
                        model_variables[idx].name, number_text(comp->s.values[idx], text));
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) {
        int idx = variable_index(vr[i]);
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

/* An in-memory FMUstate is the serialised state itself (state.c), in a buffer of
 * state_capacity() bytes so that it can be overwritten by any later state. */

/* Whether a state handed in by the master is one of ours; logs why not. */
static int own_state(const ModelInstance *comp, const unsigned char *blob, const char *function) {
    if (!state_header_fits(comp, blob, state_capacity(), function)) return 0;
    if (state_length(blob) > state_capacity()) {
        log_message(comp, fmi2Error, "%s: the FMU state says it has %lu bytes, more than a state of this model",
                    function, (unsigned long)state_length(blob));
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2GetFMUstate");
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2GetFMUstate")) return fmi2Error;
    /* FMI: a non-NULL *FMUstate is a state of ours to overwrite. */
    if (*FMUstate != NULL && !own_state(comp, *FMUstate, "fmi2GetFMUstate")) return fmi2Error;
    if (*FMUstate == NULL) *FMUstate = malloc(state_capacity());
    if (*FMUstate == NULL) {
        log_message(comp, fmi2Error, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    state_encode(comp, *FMUstate);
    return fmi2OK;
}

/* Takes over a state after checking every field; on any failure nothing changes. */
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2SetFMUstate");
    CommonState s, built_from;
    void *restored;
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2SetFMUstate") ||
        !own_state(comp, FMUstate, "fmi2SetFMUstate") ||
        !state_decode(comp, FMUstate, state_length(FMUstate), "fmi2SetFMUstate", &s, &built_from, comp->scratch))
        return fmi2Error;
    restored = comp->scratch;
    comp->scratch = comp->data;
    comp->data = restored;
    comp->s = s;
    comp->built_from = built_from;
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
        !non_null(comp, size, "size", "fmi2SerializedFMUstateSize") ||
        !own_state(comp, FMUstate, "fmi2SerializedFMUstateSize"))
        return fmi2Error;
    *size = state_length(FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2SerializeFMUstate");
    if (comp == NULL || !non_null(comp, FMUstate, "FMUstate", "fmi2SerializeFMUstate") ||
        !non_null(comp, serializedState, "serializedState", "fmi2SerializeFMUstate") ||
        !own_state(comp, FMUstate, "fmi2SerializeFMUstate"))
        return fmi2Error;
    if (size != state_length(FMUstate)) {
        log_message(comp, fmi2Error, "fmi2SerializeFMUstate: the buffer has %lu bytes, the state %lu",
                    (unsigned long)size, (unsigned long)state_length(FMUstate));
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, size);
    return fmi2OK;
}

/* A serialised state is checked as fully as one being set: a bad one is refused here. */
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    ModelInstance *comp = checked(c, ALL_PHASES, "fmi2DeSerializeFMUstate");
    CommonState s, built_from;
    if (comp == NULL || !non_null(comp, serializedState, "serializedState", "fmi2DeSerializeFMUstate") ||
        !non_null(comp, FMUstate, "FMUstate", "fmi2DeSerializeFMUstate") ||
        !state_decode(comp, (const unsigned char *)serializedState, size, "fmi2DeSerializeFMUstate", &s,
                      &built_from, comp->scratch))
        return fmi2Error;
    if (*FMUstate != NULL && !own_state(comp, *FMUstate, "fmi2DeSerializeFMUstate")) return fmi2Error;
    if (*FMUstate == NULL) *FMUstate = malloc(state_capacity());
    if (*FMUstate == NULL) {
        log_message(comp, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(*FMUstate, serializedState, size);
    return fmi2OK;
}
