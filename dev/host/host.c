/* A minimal FMI 2.0 host, co-simulation and Model Exchange, that also drives FMI 3.0
 * co-simulation: proof that the native FMUs serve tools without Python, and the harness of
 * their C-level tests and benchmark.
 *
 *   host SCENARIO run     steps the scenario, prints time and outputs as CSV, then checks
 *                         that a rollback (get/set FMU state), a serialised state and a reset
 *                         replay the same outputs bit for bit
 *   host SCENARIO misuse  calls the FMU wrongly in every way FMI lets it check and prints
 *                         one line per case: name, status, log messages received
 *   host SCENARIO bench   prints the median cost of a doStep and of a full cycle
 *                         (set inputs, doStep, get outputs) in nanoseconds
 *   host SCENARIO me      as run, but as Model Exchange: classic RK4 at the fixed step,
 *                         inputs held over each step and changed in event mode
 *   host SCENARIO me_misuse  the Model Exchange calls made wrongly, reported as by misuse
 *   host SCENARIO me_bench   prints the median cost of one fmi2GetDerivatives in nanoseconds
 *   host SCENARIO fmi3    as run, through an FMI 3.0 binary's fmi3 functions (co-simulation)
 *
 * SCENARIO is a text file of lines `key values...`:
 *   library PATH.so | guid GUID | resources URI | step H | steps N | tolerance TOL
 *   states NX         the number of continuous states (Model Exchange)
 *   param VR VALUE    set before initialisation
 *   iparam VR VALUE   an Integer parameter, set before initialisation
 *   output VR         recorded after every step
 *   input VR          an input; `at K VR VALUE` sets it from step K on (default 0)
 *   invalid VR VALUE  (misuse) a non-physical parameter value
 *   fixed VR          (misuse) a fixed parameter
 *   foreign PATH.so GUID  (misuse) another model, whose state must be refused
 */
#define _POSIX_C_SOURCE 200809L

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
/* The host is built by gcc or zig's clang only; clang refuses the header's two callback
 * types declared without a prototype. */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#include "fmi3FunctionTypes.h"
#pragma GCC diagnostic pop

#define MAX_ITEMS 64

typedef struct {
    void *library;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2SetIntegerTYPE *set_integer;
    fmi2DoStepTYPE *do_step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *serialized_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    /* Model Exchange */
    fmi2EnterEventModeTYPE *enter_event_mode;
    fmi2NewDiscreteStatesTYPE *new_discrete_states;
    fmi2EnterContinuousTimeModeTYPE *enter_continuous_time_mode;
    fmi2CompletedIntegratorStepTYPE *completed_integrator_step;
    fmi2SetTimeTYPE *set_time;
    fmi2SetContinuousStatesTYPE *set_states;
    fmi2GetContinuousStatesTYPE *get_states;
    fmi2GetDerivativesTYPE *get_derivatives;
    fmi2GetNominalsOfContinuousStatesTYPE *get_nominals;
    fmi2GetEventIndicatorsTYPE *get_event_indicators;
} Api;

typedef struct {
    char library[1024], guid[128], resources[1024], foreign_library[1024], foreign_guid[128];
    double step, tolerance;
    long steps, states;
    size_t n_params, n_iparams, n_outputs, n_inputs, n_events, n_invalid, n_fixed;
    fmi2ValueReference param_vr[MAX_ITEMS], iparam_vr[MAX_ITEMS], output_vr[MAX_ITEMS], input_vr[MAX_ITEMS];
    double param_value[MAX_ITEMS];
    fmi2Integer iparam_value[MAX_ITEMS];
    long event_step[MAX_ITEMS];
    fmi2ValueReference event_vr[MAX_ITEMS];
    double event_value[MAX_ITEMS];
    fmi2ValueReference invalid_vr[MAX_ITEMS], fixed_vr[MAX_ITEMS];
    double invalid_value[MAX_ITEMS];
} Scenario;

static int log_count;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    log_count++;
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static const fmi2CallbackFunctions CALLBACKS = {logger, NULL, NULL, NULL, NULL};
/* FMI 2.0 lets the logger be NULL: the FMU must then stay silent, not call through it. */
static const fmi2CallbackFunctions SILENT_CALLBACKS = {NULL, NULL, NULL, NULL, NULL};

static void fail(const char *format, ...) {
    va_list args;
    va_start(args, format);
    vfprintf(stderr, format, args);
    va_end(args);
    fputc('\n', stderr);
    exit(1);
}

/* --- loading -------------------------------------------------------------------------- */

#ifdef _WIN32
/* The same four calls on Windows (the tests run this build under Wine). */
static void *dlopen(const char *path, int flags) {
    (void)flags;
    return (void *)LoadLibraryA(path);
}

static void *dlsym(void *library, const char *name) {
    FARPROC address = GetProcAddress((HMODULE)library, name);
    void *pointer;
    memcpy(&pointer, &address, sizeof pointer); /* a function pointer, stored as dlsym's */
    return pointer;
}

static const char *dlerror(void) {
    static char text[32];
    snprintf(text, sizeof text, "error %lu", (unsigned long)GetLastError());
    return text;
}

static void dlclose(void *library) { FreeLibrary((HMODULE)library); }

#define RTLD_NOW 0
#define RTLD_LOCAL 0
#endif

static void *symbol(void *library, const char *name) {
    void *address = dlsym(library, name);
    if (address == NULL) fail("missing symbol %s", name);
    return address;
}

/* dlsym returns void *; POSIX guarantees it converts to a function pointer. */
#define LOAD(api, field, name) (*(void **)&(api)->field = symbol((api)->library, name))

static void load(Api *api, const char *path) {
    api->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (api->library == NULL) fail("dlopen %s: %s", path, dlerror());
    LOAD(api, instantiate, "fmi2Instantiate");
    LOAD(api, free_instance, "fmi2FreeInstance");
    LOAD(api, setup_experiment, "fmi2SetupExperiment");
    LOAD(api, enter_initialization, "fmi2EnterInitializationMode");
    LOAD(api, exit_initialization, "fmi2ExitInitializationMode");
    LOAD(api, terminate, "fmi2Terminate");
    LOAD(api, reset, "fmi2Reset");
    LOAD(api, get_real, "fmi2GetReal");
    LOAD(api, set_real, "fmi2SetReal");
    LOAD(api, get_integer, "fmi2GetInteger");
    LOAD(api, set_boolean, "fmi2SetBoolean");
    LOAD(api, set_integer, "fmi2SetInteger");
    LOAD(api, do_step, "fmi2DoStep");
    LOAD(api, get_state, "fmi2GetFMUstate");
    LOAD(api, set_state, "fmi2SetFMUstate");
    LOAD(api, free_state, "fmi2FreeFMUstate");
    LOAD(api, serialized_size, "fmi2SerializedFMUstateSize");
    LOAD(api, serialize, "fmi2SerializeFMUstate");
    LOAD(api, deserialize, "fmi2DeSerializeFMUstate");
}

/* Only the Model Exchange modes need these: a co-simulation-only FMU (pythonfmu's) lacks them. */
static void load_model_exchange(Api *api) {
    LOAD(api, enter_event_mode, "fmi2EnterEventMode");
    LOAD(api, new_discrete_states, "fmi2NewDiscreteStates");
    LOAD(api, enter_continuous_time_mode, "fmi2EnterContinuousTimeMode");
    LOAD(api, completed_integrator_step, "fmi2CompletedIntegratorStep");
    LOAD(api, set_time, "fmi2SetTime");
    LOAD(api, set_states, "fmi2SetContinuousStates");
    LOAD(api, get_states, "fmi2GetContinuousStates");
    LOAD(api, get_derivatives, "fmi2GetDerivatives");
    LOAD(api, get_nominals, "fmi2GetNominalsOfContinuousStates");
    LOAD(api, get_event_indicators, "fmi2GetEventIndicators");
}

/* --- the scenario file ---------------------------------------------------------------- */

static size_t add(size_t *count, const char *what) {
    if (*count >= MAX_ITEMS) fail("too many %s lines", what);
    return (*count)++;
}

static void parse_line(Scenario *s, const char *line) {
    char key[32];
    unsigned vr;
    double value;
    long k;
    size_t i;
    if (sscanf(line, "%31s", key) != 1 || key[0] == '#') return;
    if (strcmp(key, "library") == 0 && sscanf(line, "%*s %1023s", s->library) == 1) return;
    if (strcmp(key, "guid") == 0 && sscanf(line, "%*s %127s", s->guid) == 1) return;
    if (strcmp(key, "resources") == 0 && sscanf(line, "%*s %1023s", s->resources) == 1) return;
    if (strcmp(key, "step") == 0 && sscanf(line, "%*s %lf", &s->step) == 1) return;
    if (strcmp(key, "steps") == 0 && sscanf(line, "%*s %ld", &s->steps) == 1) return;
    if (strcmp(key, "tolerance") == 0 && sscanf(line, "%*s %lf", &s->tolerance) == 1) return;
    if (strcmp(key, "states") == 0 && sscanf(line, "%*s %ld", &s->states) == 1) return;
    if (strcmp(key, "foreign") == 0 && sscanf(line, "%*s %1023s %127s", s->foreign_library, s->foreign_guid) == 2)
        return;
    if (strcmp(key, "param") == 0 && sscanf(line, "%*s %u %lf", &vr, &value) == 2) {
        i = add(&s->n_params, key);
        s->param_vr[i] = vr, s->param_value[i] = value;
    } else if (strcmp(key, "iparam") == 0 && sscanf(line, "%*s %u %ld", &vr, &k) == 2 && k >= -2147483647L &&
               k <= 2147483647L) {
        i = add(&s->n_iparams, key);
        s->iparam_vr[i] = vr, s->iparam_value[i] = (fmi2Integer)k;
    } else if (strcmp(key, "output") == 0 && sscanf(line, "%*s %u", &vr) == 1) {
        s->output_vr[add(&s->n_outputs, key)] = vr;
    } else if (strcmp(key, "input") == 0 && sscanf(line, "%*s %u", &vr) == 1) {
        s->input_vr[add(&s->n_inputs, key)] = vr;
    } else if (strcmp(key, "at") == 0 && sscanf(line, "%*s %ld %u %lf", &k, &vr, &value) == 3) {
        i = add(&s->n_events, key);
        s->event_step[i] = k, s->event_vr[i] = vr, s->event_value[i] = value;
    } else if (strcmp(key, "invalid") == 0 && sscanf(line, "%*s %u %lf", &vr, &value) == 2) {
        i = add(&s->n_invalid, key);
        s->invalid_vr[i] = vr, s->invalid_value[i] = value;
    } else if (strcmp(key, "fixed") == 0 && sscanf(line, "%*s %u", &vr) == 1) {
        s->fixed_vr[add(&s->n_fixed, key)] = vr;
    } else {
        fail("cannot read scenario line: %s", line);
    }
}

static void read_scenario(Scenario *s, const char *path) {
    char line[2048];
    FILE *file = fopen(path, "r");
    if (file == NULL) fail("cannot open %s", path);
    memset(s, 0, sizeof *s);
    while (fgets(line, sizeof line, file)) parse_line(s, line);
    fclose(file);
    if (!s->library[0] || !s->guid[0] || !(s->step > 0) || s->steps <= 0) fail("incomplete scenario %s", path);
}

/* The value of every input at step k: the last `at` line at or before k. */
static void inputs_at(const Scenario *s, long k, double *values) {
    size_t i, e;
    for (i = 0; i < s->n_inputs; i++) {
        values[i] = 0.0;
        for (e = 0; e < s->n_events; e++)
            if (s->event_vr[e] == s->input_vr[i] && s->event_step[e] <= k) values[i] = s->event_value[e];
    }
}

/* --- driving the FMU ------------------------------------------------------------------ */

static void check(fmi2Status status, const char *what) {
    if (status != fmi2OK) fail("%s returned status %d", what, (int)status);
}

static fmi2Component instantiate(const Api *api, const Scenario *s) {
    fmi2Component c = api->instantiate("host", fmi2CoSimulation, s->guid, s->resources[0] ? s->resources : NULL,
                                       &CALLBACKS, fmi2False, fmi2False);
    if (c == NULL) fail("fmi2Instantiate failed");
    return c;
}

static void initialise(const Api *api, const Scenario *s, fmi2Component c) {
    check(api->setup_experiment(c, s->tolerance > 0, s->tolerance, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    check(api->enter_initialization(c), "fmi2EnterInitializationMode");
    check(api->set_real(c, s->param_vr, s->n_params, s->param_value), "fmi2SetReal (parameters)");
    check(api->set_integer(c, s->iparam_vr, s->n_iparams, s->iparam_value), "fmi2SetInteger (parameters)");
    check(api->exit_initialization(c), "fmi2ExitInitializationMode");
}

/* Steps first..last-1, writing the outputs after step k into rows[k + 1]. */
static void run_steps(const Api *api, const Scenario *s, fmi2Component c, long first, long last, double *rows) {
    double inputs[MAX_ITEMS];
    long k;
    for (k = first; k < last; k++) {
        inputs_at(s, k, inputs);
        check(api->set_real(c, s->input_vr, s->n_inputs, inputs), "fmi2SetReal (inputs)");
        check(api->do_step(c, k * s->step, s->step, fmi2True), "fmi2DoStep");
        check(api->get_real(c, s->output_vr, s->n_outputs, rows + (k + 1) * s->n_outputs), "fmi2GetReal");
    }
}

/* How the host drives one interface: a co-simulation FMU steps itself; a Model Exchange FMU
 * is integrated here (RK4). */
typedef struct {
    fmi2Component (*instantiate)(const Api *api, const Scenario *s);
    void (*initialise)(const Api *api, const Scenario *s, fmi2Component c);
    void (*run_steps)(const Api *api, const Scenario *s, fmi2Component c, long first, long last, double *rows);
} Driver;

static void replay_matches(const Api *api, const Scenario *s, const Driver *driver, fmi2Component c, long first,
                           long last, const double *rows, const char *what) {
    size_t width = s->n_outputs * sizeof(double);
    double *replay = calloc((size_t)s->steps + 1, width);
    if (replay == NULL) fail("out of memory");
    driver->run_steps(api, s, c, first, last, replay);
    if (memcmp(replay + (first + 1) * s->n_outputs, rows + (first + 1) * s->n_outputs,
               (size_t)(last - first) * width) != 0)
        fail("%s did not replay the outputs bit for bit", what);
    printf("# %s replays bit for bit\n", what);
    free(replay);
}

static void print_rows(const Scenario *s, const double *rows) {
    long k;
    size_t j;
    printf("time");
    for (j = 0; j < s->n_outputs; j++) printf(",%u", (unsigned)s->output_vr[j]);
    printf("\n");
    for (k = 0; k <= s->steps; k++) {
        printf("%.17g", k * s->step);
        for (j = 0; j < s->n_outputs; j++) printf(",%.17g", rows[k * s->n_outputs + j]);
        printf("\n");
    }
}

/* --- misuse --------------------------------------------------------------------------- */

/* One line per case: its name, the status the FMU returned and how many messages it logged. */
static void report(const char *name, fmi2Status status, int logs_before) {
    printf("%s %d %d\n", name, (int)status, log_count - logs_before);
}

#define CASE(name, call)                       \
    do {                                       \
        int before_ = log_count;               \
        report(name, (call), before_);         \
    } while (0)

static void misuse_before_initialisation(const Api *api, const Scenario *s, fmi2Component c) {
    fmi2ValueReference unknown = 999999;
    double value = 0.0;
    CASE("do_step_before_initialisation", api->do_step(c, 0.0, s->step, fmi2True));
    CASE("exit_initialisation_before_enter", api->exit_initialization(c));
    check(api->setup_experiment(c, s->tolerance > 0, s->tolerance, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    check(api->enter_initialization(c), "fmi2EnterInitializationMode");
    CASE("setup_experiment_in_initialisation", api->setup_experiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CASE("get_unknown_vr", api->get_real(c, &unknown, 1, &value));
    CASE("set_unknown_vr", api->set_real(c, &unknown, 1, &value));
}

static void misuse_parameters(const Api *api, const Scenario *s, fmi2Component c) {
    size_t i;
    char name[64];
    for (i = 0; i < s->n_invalid; i++) {
        snprintf(name, sizeof name, "invalid_parameter_%u", (unsigned)s->invalid_vr[i]);
        check(api->set_real(c, &s->invalid_vr[i], 1, &s->invalid_value[i]), "fmi2SetReal (invalid parameter)");
        CASE(name, api->exit_initialization(c));
        /* put the start value back: a corrected parameter must then be accepted */
        check(api->reset(c), "fmi2Reset");
        check(api->setup_experiment(c, s->tolerance > 0, s->tolerance, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
        check(api->enter_initialization(c), "fmi2EnterInitializationMode");
    }
    check(api->set_real(c, s->param_vr, s->n_params, s->param_value), "fmi2SetReal (parameters)");
    CASE("exit_initialisation_after_correction", api->exit_initialization(c));
}

static void misuse_inputs_and_steps(const Api *api, const Scenario *s, fmi2Component c) {
    double nan = NAN, inf = INFINITY, kept = 0.0, value = 1.0;
    fmi2Integer integer = 0;
    fmi2Boolean boolean = fmi2False;
    CASE("set_nan_input", api->set_real(c, s->input_vr, 1, &nan));
    CASE("set_inf_input", api->set_real(c, s->input_vr, 1, &inf));
    check(api->get_real(c, s->input_vr, 1, &kept), "fmi2GetReal");
    printf("input_after_rejections %.17g\n", kept);
    CASE("set_fixed_parameter_after_initialisation", api->set_real(c, s->fixed_vr, 1, &value));
    CASE("set_output", api->set_real(c, s->output_vr, 1, &value));
    CASE("get_integer_of_real", api->get_integer(c, s->output_vr, 1, &integer));
    CASE("set_boolean", api->set_boolean(c, s->input_vr, 1, &boolean));
    CASE("zero_step", api->do_step(c, 0.0, 0.0, fmi2True));
    CASE("negative_step", api->do_step(c, 0.0, -s->step, fmi2True));
    CASE("nan_step", api->do_step(c, 0.0, nan, fmi2True));
    CASE("time_mismatch", api->do_step(c, 1.0, s->step, fmi2True));
    CASE("null_instance", api->do_step(NULL, 0.0, s->step, fmi2True));
    CASE("null_vr", api->get_real(c, NULL, 1, &value));
    CASE("null_value", api->get_real(c, s->output_vr, 1, NULL));
    CASE("null_state_pointer", api->get_state(c, NULL));
    CASE("set_null_state", api->set_state(c, NULL));
}

static void misuse_states(const Api *api, const Scenario *s, fmi2Component c) {
    fmi2FMUstate state = NULL, restored = NULL, foreign_state = NULL;
    fmi2Byte *bytes, *foreign_bytes;
    size_t size, foreign_size;
    Api foreign;
    fmi2Component other;
    Scenario other_scenario = *s;
    check(api->get_state(c, &state), "fmi2GetFMUstate");
    check(api->serialized_size(c, state, &size), "fmi2SerializedFMUstateSize");
    bytes = malloc(size);
    if (bytes == NULL) fail("out of memory");
    check(api->serialize(c, state, bytes, size), "fmi2SerializeFMUstate");
    CASE("serialize_into_null", api->serialize(c, state, NULL, size));
    CASE("serialize_into_short_buffer", api->serialize(c, state, bytes, size - 1));
    CASE("deserialize_truncated", api->deserialize(c, bytes, size - 8, &restored));
    CASE("deserialize_header_only", api->deserialize(c, bytes, 16, &restored));
    load(&foreign, s->foreign_library);
    strcpy(other_scenario.guid, s->foreign_guid);
    other = instantiate(&foreign, &other_scenario);
    check(foreign.get_state(other, &foreign_state), "fmi2GetFMUstate (foreign)");
    check(foreign.serialized_size(other, foreign_state, &foreign_size), "fmi2SerializedFMUstateSize (foreign)");
    foreign_bytes = malloc(foreign_size);
    if (foreign_bytes == NULL) fail("out of memory");
    check(foreign.serialize(other, foreign_state, foreign_bytes, foreign_size), "fmi2SerializeFMUstate (foreign)");
    CASE("deserialize_foreign", api->deserialize(c, foreign_bytes, foreign_size, &restored));
    CASE("set_foreign_state", api->set_state(c, foreign_state));
    printf("restored_is_null %d\n", restored == NULL);
    check(foreign.free_state(other, &foreign_state), "fmi2FreeFMUstate (foreign)");
    foreign.free_instance(other);
    dlclose(foreign.library);
    free(foreign_bytes);
    /* after every refusal the instance still restores its own state and steps */
    CASE("deserialize_own", api->deserialize(c, bytes, size, &restored));
    CASE("set_own_state", api->set_state(c, restored));
    CASE("step_after_misuse", api->do_step(c, 0.0, s->step, fmi2True));
    check(api->free_state(c, &state), "fmi2FreeFMUstate");
    check(api->free_state(c, &restored), "fmi2FreeFMUstate");
    free(bytes);
}

static int misuse(const Api *api, const Scenario *s) {
    fmi2Component c;
    int before = log_count;
    report("instantiate_null_callbacks",
           api->instantiate("host", fmi2CoSimulation, s->guid, NULL, NULL, fmi2False, fmi2False) == NULL
               ? fmi2Error : fmi2OK, before);
    before = log_count;
    report("instantiate_wrong_guid",
           api->instantiate("host", fmi2CoSimulation, "{wrong}", NULL, &CALLBACKS, fmi2False, fmi2False) == NULL
               ? fmi2Error : fmi2OK, before);
    before = log_count;
    report("instantiate_unknown_type",
           api->instantiate("host", (fmi2Type)7, s->guid, NULL, &CALLBACKS, fmi2False, fmi2False) == NULL
               ? fmi2Error : fmi2OK, before);
    c = api->instantiate("host", fmi2CoSimulation, s->guid, NULL, &SILENT_CALLBACKS, fmi2False, fmi2True);
    if (c == NULL) fail("fmi2Instantiate without a logger failed");
    CASE("do_step_without_logger", api->do_step(c, 0.0, s->step, fmi2True));
    api->free_instance(c);
    c = instantiate(api, s);
    misuse_before_initialisation(api, s, c);
    misuse_parameters(api, s, c);
    misuse_inputs_and_steps(api, s, c);
    misuse_states(api, s, c);
    api->free_instance(c);
    return 0;
}

/* --- benchmark ------------------------------------------------------------------------ */

static double now_ns(void) {
#ifdef _WIN32
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return count.QuadPart * (1e9 / frequency.QuadPart);
#else
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
#endif
}

static int compare_doubles(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int has_event(const Scenario *s, long k) {
    size_t e;
    for (e = 0; e < s->n_events; e++)
        if (s->event_step[e] == k) return 1;
    return 0;
}

/* One pass through the scenario from a fresh initialisation; returns nanoseconds per step.
 * A cycle sets the inputs, steps and gets the outputs, as a master does; with cycle false
 * the inputs are set only where they change and the rest is doStep alone (no clock call
 * inside the loop). */
static double timed_pass(const Api *api, const Scenario *s, fmi2Component c, int cycle) {
    double inputs[MAX_ITEMS], outputs[MAX_ITEMS], start;
    long k;
    check(api->reset(c), "fmi2Reset");
    initialise(api, s, c);
    start = now_ns();
    for (k = 0; k < s->steps; k++) {
        if (cycle || has_event(s, k)) {
            inputs_at(s, k, inputs);
            check(api->set_real(c, s->input_vr, s->n_inputs, inputs), "fmi2SetReal");
        }
        check(api->do_step(c, k * s->step, s->step, fmi2True), "fmi2DoStep");
        if (cycle) check(api->get_real(c, s->output_vr, s->n_outputs, outputs), "fmi2GetReal");
    }
    return (now_ns() - start) / s->steps;
}

/* Medians over repeated passes. */
static int bench(const Api *api, const Scenario *s) {
    enum { REPEATS = 15 };
    double step_ns[REPEATS], cycle_ns[REPEATS];
    fmi2Component c = instantiate(api, s);
    int r;
    for (r = 0; r < REPEATS; r++) {
        step_ns[r] = timed_pass(api, s, c, 0);
        cycle_ns[r] = timed_pass(api, s, c, 1);
    }
    qsort(step_ns, REPEATS, sizeof(double), compare_doubles);
    qsort(cycle_ns, REPEATS, sizeof(double), compare_doubles);
    printf("do_step_ns %.1f\ncycle_ns %.1f\n", step_ns[REPEATS / 2], cycle_ns[REPEATS / 2]);
    api->free_instance(c);
    return 0;
}

/* --- Model Exchange -------------------------------------------------------------------- */

#define MAX_STATES 64

static size_t state_count;

static fmi2Component me_instantiate(const Api *api, const Scenario *s) {
    fmi2Component c = api->instantiate("host", fmi2ModelExchange, s->guid, s->resources[0] ? s->resources : NULL,
                                       &CALLBACKS, fmi2False, fmi2False);
    if (c == NULL) fail("fmi2Instantiate (Model Exchange) failed");
    return c;
}

static void event_update(const Api *api, fmi2Component c) {
    fmi2EventInfo info;
    do check(api->new_discrete_states(c, &info), "fmi2NewDiscreteStates");
    while (info.newDiscreteStatesNeeded);
    check(api->enter_continuous_time_mode(c), "fmi2EnterContinuousTimeMode");
}

/* Initialises into continuous-time mode. */
static void me_initialise(const Api *api, const Scenario *s, fmi2Component c) {
    double nominals[MAX_STATES];
    if (s->states < 1 || s->states > MAX_STATES) fail("the scenario needs a states line (1 to %d)", MAX_STATES);
    state_count = (size_t)s->states;
    initialise(api, s, c);
    event_update(api, c);
    check(api->get_nominals(c, nominals, state_count), "fmi2GetNominalsOfContinuousStates");
}

/* dx at time t and state x. */
static void derivative_at(const Api *api, fmi2Component c, double t, const double *x, double *dx) {
    check(api->set_time(c, t), "fmi2SetTime");
    check(api->set_states(c, x, state_count), "fmi2SetContinuousStates");
    check(api->get_derivatives(c, dx, state_count), "fmi2GetDerivatives");
}

/* One classic Runge-Kutta step of h from t. */
static void rk4_step(const Api *api, fmi2Component c, double t, double h) {
    double x[MAX_STATES], k1[MAX_STATES], k2[MAX_STATES], k3[MAX_STATES], k4[MAX_STATES], y[MAX_STATES];
    fmi2Boolean enter_event, terminate;
    size_t i;
    check(api->get_states(c, x, state_count), "fmi2GetContinuousStates");
    derivative_at(api, c, t, x, k1);
    for (i = 0; i < state_count; i++) y[i] = x[i] + 0.5 * h * k1[i];
    derivative_at(api, c, t + 0.5 * h, y, k2);
    for (i = 0; i < state_count; i++) y[i] = x[i] + 0.5 * h * k2[i];
    derivative_at(api, c, t + 0.5 * h, y, k3);
    for (i = 0; i < state_count; i++) y[i] = x[i] + h * k3[i];
    derivative_at(api, c, t + h, y, k4);
    for (i = 0; i < state_count; i++) y[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    check(api->set_time(c, t + h), "fmi2SetTime");
    check(api->set_states(c, y, state_count), "fmi2SetContinuousStates");
    check(api->completed_integrator_step(c, fmi2True, &enter_event, &terminate), "fmi2CompletedIntegratorStep");
    if (enter_event || terminate) fail("the FMU asked for an event or termination");
}

/* As run_steps: an input change is an event (event mode, then continuous-time mode). */
static void me_run_steps(const Api *api, const Scenario *s, fmi2Component c, long first, long last, double *rows) {
    double inputs[MAX_ITEMS];
    long k;
    for (k = first; k < last; k++) {
        if (has_event(s, k) || k == first) {
            check(api->enter_event_mode(c), "fmi2EnterEventMode");
            inputs_at(s, k, inputs);
            check(api->set_real(c, s->input_vr, s->n_inputs, inputs), "fmi2SetReal (inputs)");
            event_update(api, c);
        }
        rk4_step(api, c, k * s->step, s->step);
        check(api->get_real(c, s->output_vr, s->n_outputs, rows + (k + 1) * s->n_outputs), "fmi2GetReal");
    }
}

static const Driver CO_SIMULATION = {instantiate, initialise, run_steps};
static const Driver MODEL_EXCHANGE = {me_instantiate, me_initialise, me_run_steps};

/* Runs the scenario, prints the outputs, and checks that a rollback to the state saved
 * halfway, its serialised copy and a reset each replay the outputs bit for bit. */
static int run(const Api *api, const Scenario *s, const Driver *driver) {
    long middle = s->steps / 2;
    fmi2Component c = driver->instantiate(api, s);
    fmi2FMUstate saved = NULL, restored = NULL;
    fmi2Byte *bytes;
    size_t size;
    double *rows = calloc((size_t)s->steps + 1, s->n_outputs * sizeof(double));
    if (rows == NULL) fail("out of memory");
    driver->initialise(api, s, c);
    check(api->get_real(c, s->output_vr, s->n_outputs, rows), "fmi2GetReal");
    driver->run_steps(api, s, c, 0, middle, rows);
    check(api->get_state(c, &saved), "fmi2GetFMUstate");
    driver->run_steps(api, s, c, middle, s->steps, rows);
    print_rows(s, rows);

    check(api->set_state(c, saved), "fmi2SetFMUstate");
    replay_matches(api, s, driver, c, middle, s->steps, rows, "rollback to the saved state");

    check(api->serialized_size(c, saved, &size), "fmi2SerializedFMUstateSize");
    bytes = malloc(size);
    if (bytes == NULL) fail("out of memory");
    check(api->serialize(c, saved, bytes, size), "fmi2SerializeFMUstate");
    check(api->deserialize(c, bytes, size, &restored), "fmi2DeSerializeFMUstate");
    check(api->set_state(c, restored), "fmi2SetFMUstate (deserialised)");
    replay_matches(api, s, driver, c, middle, s->steps, rows, "the deserialised state");

    check(api->reset(c), "fmi2Reset");
    driver->initialise(api, s, c);
    replay_matches(api, s, driver, c, 0, middle, rows, "a reset");

    free(bytes);
    check(api->free_state(c, &saved), "fmi2FreeFMUstate");
    check(api->free_state(c, &restored), "fmi2FreeFMUstate");
    check(api->terminate(c), "fmi2Terminate");
    api->free_instance(c);
    free(rows);
    return 0;
}

/* Whether the continuous states equal `x` (a rejected call must keep them). */
static int states_are(const Api *api, fmi2Component c, const double *x) {
    double now[MAX_STATES];
    check(api->get_states(c, now, state_count), "fmi2GetContinuousStates");
    return memcmp(now, x, state_count * sizeof(double)) == 0;
}

static int me_misuse(const Api *api, const Scenario *s) {
    fmi2Component c = me_instantiate(api, s), cs;
    double x[MAX_STATES] = {0}, bad[MAX_STATES], dx[MAX_STATES], z[1];
    fmi2Boolean enter_event, terminate;
    fmi2EventInfo info;
    CASE("me_set_states_before_initialisation", api->set_states(c, x, 1));
    CASE("me_set_time_before_initialisation", api->set_time(c, 0.0));
    me_initialise(api, s, c);
    check(api->get_states(c, x, state_count), "fmi2GetContinuousStates");
    memcpy(bad, x, sizeof x);
    bad[state_count - 1] = NAN;
    CASE("me_set_nan_state", api->set_states(c, bad, state_count));
    CASE("me_set_states_wrong_nx", api->set_states(c, x, state_count + 1));
    CASE("me_get_derivatives_wrong_nx", api->get_derivatives(c, dx, state_count - 1));
    CASE("me_get_derivatives_null", api->get_derivatives(c, NULL, state_count));
    CASE("me_set_nan_time", api->set_time(c, NAN));
    CASE("me_event_indicators", api->get_event_indicators(c, z, 1));
    CASE("me_do_step", api->do_step(c, 0.0, s->step, fmi2True));
    CASE("me_new_discrete_states_in_continuous_time", api->new_discrete_states(c, &info));
    printf("me_states_kept %d\n", states_are(api, c, x));
    check(api->enter_event_mode(c), "fmi2EnterEventMode");
    CASE("me_set_states_in_event_mode", api->set_states(c, x, state_count));
    CASE("me_completed_step_in_event_mode", api->completed_integrator_step(c, fmi2True, &enter_event, &terminate));
    event_update(api, c);
    CASE("me_get_derivatives", api->get_derivatives(c, dx, state_count));
    api->free_instance(c);
    cs = instantiate(api, s);
    initialise(api, s, cs);
    CASE("me_get_states_of_cosimulation", api->get_states(cs, x, state_count));
    api->free_instance(cs);
    return 0;
}

/* The median cost of one fmi2GetDerivatives at the state after initialisation. */
static int me_bench(const Api *api, const Scenario *s) {
    enum { REPEATS = 15, CALLS = 20000 };
    double dx[MAX_STATES], ns[REPEATS], start;
    fmi2Component c = me_instantiate(api, s);
    int r, k;
    me_initialise(api, s, c);
    for (r = 0; r < REPEATS; r++) {
        start = now_ns();
        for (k = 0; k < CALLS; k++) check(api->get_derivatives(c, dx, state_count), "fmi2GetDerivatives");
        ns[r] = (now_ns() - start) / CALLS;
    }
    qsort(ns, REPEATS, sizeof(double), compare_doubles);
    printf("get_derivatives_ns %.1f\n", ns[REPEATS / 2]);
    api->free_instance(c);
    return 0;
}

/* --- FMI 3.0 co-simulation behind the same Api ---------------------------------------- */

/* run() is written against the FMI 2.0 calls; these adapters give it an FMI 3.0 binary's
 * co-simulation instead, one call to one call, so the same rollback, deserialise and reset
 * replays check the fmi3 layer. FMI 3.0 takes the experiment's tolerance and start time at
 * fmi3EnterInitializationMode; fmi2SetupExperiment's adapter keeps them until then. */
static struct {
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter_initialization;
    fmi3ExitInitializationModeTYPE *exit_initialization;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetFloat64TYPE *set_float64;
    fmi3SetInt32TYPE *set_int32;
    fmi3DoStepTYPE *do_step;
    fmi3GetFMUStateTYPE *get_state;
    fmi3SetFMUStateTYPE *set_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3SerializedFMUStateSizeTYPE *serialized_size;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
    fmi3Boolean tolerance_defined;
    fmi3Float64 tolerance, start_time;
} fmi3;

static void fmi3_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    log_count++;
    fprintf(stderr, "[host %d %s] %s\n", (int)status, category, message);
}

static fmi2Component fmi3_adapt_instantiate(fmi2String name, fmi2Type type, fmi2String token, fmi2String resources,
                                            const fmi2CallbackFunctions *callbacks, fmi2Boolean visible,
                                            fmi2Boolean logging) {
    (void)type, (void)resources, (void)callbacks;
    return fmi3.instantiate(name, token, NULL, visible, logging, fmi3False, fmi3False, NULL, 0, NULL, fmi3_logger,
                            NULL);
}

static void fmi3_adapt_free_instance(fmi2Component c) { fmi3.free_instance(c); }

static fmi2Status fmi3_adapt_setup_experiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                                              fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    (void)c, (void)stop_defined, (void)stop;
    fmi3.tolerance_defined = tolerance_defined != fmi2False;
    fmi3.tolerance = tolerance;
    fmi3.start_time = start;
    return fmi2OK;
}

static fmi2Status fmi3_adapt_enter_initialization(fmi2Component c) {
    return (fmi2Status)fmi3.enter_initialization(c, fmi3.tolerance_defined, fmi3.tolerance, fmi3.start_time,
                                                 fmi3False, 0.0);
}

static fmi2Status fmi3_adapt_exit_initialization(fmi2Component c) { return (fmi2Status)fmi3.exit_initialization(c); }
static fmi2Status fmi3_adapt_terminate(fmi2Component c) { return (fmi2Status)fmi3.terminate(c); }
static fmi2Status fmi3_adapt_reset(fmi2Component c) { return (fmi2Status)fmi3.reset(c); }

static fmi2Status fmi3_adapt_get_real(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real values[]) {
    return (fmi2Status)fmi3.get_float64(c, vr, n, values, n);
}

static fmi2Status fmi3_adapt_set_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Real values[]) {
    return (fmi2Status)fmi3.set_float64(c, vr, n, values, n);
}

static fmi2Status fmi3_adapt_set_integer(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                         const fmi2Integer values[]) {
    return (fmi2Status)fmi3.set_int32(c, vr, n, values, n);
}

static fmi2Status fmi3_adapt_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior_state) {
    fmi3Boolean event = fmi3False, terminate = fmi3False, early_return = fmi3False;
    fmi3Float64 reached = t;
    fmi3Status status = fmi3.do_step(c, t, h, no_prior_state != fmi2False, &event, &terminate, &early_return,
                                     &reached);
    /* this FMU has no events and never returns early: anything else is a wrong answer */
    if (status == fmi3OK && (event || terminate || early_return || reached != t + h))
        fail("fmi3DoStep at t = %g: event %d, terminate %d, early return %d, reached %.17g", t, (int)event,
             (int)terminate, (int)early_return, reached);
    return (fmi2Status)status;
}

static fmi2Status fmi3_adapt_get_state(fmi2Component c, fmi2FMUstate *state) { return (fmi2Status)fmi3.get_state(c, state); }
static fmi2Status fmi3_adapt_set_state(fmi2Component c, fmi2FMUstate state) { return (fmi2Status)fmi3.set_state(c, state); }
static fmi2Status fmi3_adapt_free_state(fmi2Component c, fmi2FMUstate *state) {
    return (fmi2Status)fmi3.free_state(c, state);
}

static fmi2Status fmi3_adapt_serialized_size(fmi2Component c, fmi2FMUstate state, size_t *size) {
    return (fmi2Status)fmi3.serialized_size(c, state, size);
}

static fmi2Status fmi3_adapt_serialize(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    return (fmi2Status)fmi3.serialize(c, state, (fmi3Byte *)bytes, size);
}

static fmi2Status fmi3_adapt_deserialize(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    return (fmi2Status)fmi3.deserialize(c, (const fmi3Byte *)bytes, size, state);
}

#define LOAD3(field, name) (*(void **)&fmi3.field = symbol(api->library, name))

/* Loads the fmi3 co-simulation functions and points the Api's co-simulation calls at the
 * adapters; the rest of the Api stays unset (only run() uses it). */
static void load_fmi3(Api *api, const char *path) {
    memset(api, 0, sizeof *api);
    api->library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (api->library == NULL) fail("dlopen %s: %s", path, dlerror());
    LOAD3(instantiate, "fmi3InstantiateCoSimulation");
    LOAD3(free_instance, "fmi3FreeInstance");
    LOAD3(enter_initialization, "fmi3EnterInitializationMode");
    LOAD3(exit_initialization, "fmi3ExitInitializationMode");
    LOAD3(terminate, "fmi3Terminate");
    LOAD3(reset, "fmi3Reset");
    LOAD3(get_float64, "fmi3GetFloat64");
    LOAD3(set_float64, "fmi3SetFloat64");
    LOAD3(set_int32, "fmi3SetInt32");
    LOAD3(do_step, "fmi3DoStep");
    LOAD3(get_state, "fmi3GetFMUState");
    LOAD3(set_state, "fmi3SetFMUState");
    LOAD3(free_state, "fmi3FreeFMUState");
    LOAD3(serialized_size, "fmi3SerializedFMUStateSize");
    LOAD3(serialize, "fmi3SerializeFMUState");
    LOAD3(deserialize, "fmi3DeserializeFMUState");
    api->instantiate = fmi3_adapt_instantiate;
    api->free_instance = fmi3_adapt_free_instance;
    api->setup_experiment = fmi3_adapt_setup_experiment;
    api->enter_initialization = fmi3_adapt_enter_initialization;
    api->exit_initialization = fmi3_adapt_exit_initialization;
    api->terminate = fmi3_adapt_terminate;
    api->reset = fmi3_adapt_reset;
    api->get_real = fmi3_adapt_get_real;
    api->set_real = fmi3_adapt_set_real;
    api->set_integer = fmi3_adapt_set_integer;
    api->do_step = fmi3_adapt_do_step;
    api->get_state = fmi3_adapt_get_state;
    api->set_state = fmi3_adapt_set_state;
    api->free_state = fmi3_adapt_free_state;
    api->serialized_size = fmi3_adapt_serialized_size;
    api->serialize = fmi3_adapt_serialize;
    api->deserialize = fmi3_adapt_deserialize;
}

int main(int argc, char **argv) {
    Scenario scenario;
    Api api;
    int status = 1; /* every branch sets it or exits; clang cannot see that fail() exits */
    if (argc != 3) fail("usage: host SCENARIO run|misuse|bench|me|me_misuse|me_bench|fmi3");
    read_scenario(&scenario, argv[1]);
    if (strcmp(argv[2], "fmi3") == 0) {
        load_fmi3(&api, scenario.library);
        status = run(&api, &scenario, &CO_SIMULATION);
        dlclose(api.library);
        return status;
    }
    load(&api, scenario.library);
    if (strncmp(argv[2], "me", 2) == 0) load_model_exchange(&api);
    if (strcmp(argv[2], "run") == 0) status = run(&api, &scenario, &CO_SIMULATION);
    else if (strcmp(argv[2], "misuse") == 0) status = misuse(&api, &scenario);
    else if (strcmp(argv[2], "bench") == 0) status = bench(&api, &scenario);
    else if (strcmp(argv[2], "me") == 0) status = run(&api, &scenario, &MODEL_EXCHANGE);
    else if (strcmp(argv[2], "me_misuse") == 0) status = me_misuse(&api, &scenario);
    else if (strcmp(argv[2], "me_bench") == 0) status = me_bench(&api, &scenario);
    else fail("unknown mode %s", argv[2]);
    dlclose(api.library);
    return status;
}
