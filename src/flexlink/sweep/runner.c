/* The sweep's fast path: a batch of runs of one FMI 2.0 co-simulation FMU, stepped in C.
 *
 * flexlink.sweep.fast compiles this file for the machine it runs on (the FMUs' own
 * toolchain, flexlink.build.toolchain) and loads it once per worker process through ctypes. For
 * every run of a batch it makes exactly the FMI calls of the general path (the Python loop
 * of flexlink.sweep.batch), in the same order and with the same arguments, so that the two
 * give the same outputs bit for bit:
 *
 *   fmi2Instantiate on the first run of a batch and after a failed run, else fmi2Reset;
 *   fmi2SetupExperiment; one fmi2SetReal of the run's Real settings, one fmi2SetInteger of
 *   its Integer settings; fmi2Enter/ExitInitializationMode; then per communication step k:
 *   fmi2SetReal of every input where an input changes, fmi2DoStep(start + k h, h),
 *   fmi2GetReal of the outputs (also once before the first step).
 *
 * A call that returns more than fmi2Warning ends the run: its outcome names the call, its
 * status, the step and the FMU's last log message of the run, and the instance is freed.
 * Metrics are not computed here: flexlink.sweep.metrics is their one definition.
 */
#define _POSIX_C_SOURCE 200809L

#ifdef _WIN32
#include <windows.h>
#define RUNNER_EXPORT __declspec(dllexport)
#else
#include <dlfcn.h>
#define RUNNER_EXPORT __attribute__((visibility("default")))
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* The same size as fmpy's logger proxy, so a long message is cut where the general path cuts it. */
#define MESSAGE_SIZE 2048

/* Which call ended a run (outcome.call); flexlink.sweep.fast holds the same names in this order. */
enum {
    COMPLETED, CALL_INSTANTIATE, CALL_RESET, CALL_SETUP, CALL_SET_REAL, CALL_SET_INTEGER,
    CALL_ENTER_INITIALIZATION, CALL_EXIT_INITIALIZATION, CALL_DO_STEP, CALL_GET_REAL
};

typedef struct {
    double start, step;
    long steps;
    int tolerance_defined;
    double tolerance;
    size_t n_inputs, n_changes, n_reals, n_integers, n_outputs;
    const fmi2ValueReference *input_vr;
    const long *change_step;        /* ascending step indices where the inputs change */
    const double *change_values;    /* n_changes x n_inputs */
    const fmi2ValueReference *real_vr, *integer_vr, *output_vr;
} Plan;

typedef struct {
    int call;      /* COMPLETED or the CALL_ that failed */
    int status;    /* that call's fmi2Status */
    long step;     /* the step being taken; -1 during set-up */
    int logged;    /* messages logged during the run */
    char message[MESSAGE_SIZE];  /* the last of them */
} Outcome;

typedef struct {
    void *library;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2ResetTYPE *reset;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2CallbackFunctions callbacks;  /* the FMU may keep its address while an instance lives */
    int logged;                       /* messages logged during the current run */
    char message[MESSAGE_SIZE];       /* the last of them */
} Runner;

#ifdef _WIN32
static void *dlopen(const char *path, int flags) {
    (void)flags;
    return (void *)LoadLibraryA(path);
}

static void *dlsym(void *library, const char *name) {
    FARPROC address = GetProcAddress((HMODULE)library, name);
    void *pointer;
    memcpy(&pointer, &address, sizeof pointer);
    return pointer;
}

static void dlclose(void *library) { FreeLibrary((HMODULE)library); }

#define RTLD_NOW 0
#define RTLD_LOCAL 0
#endif

static void logger(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    Runner *runner = (Runner *)environment;
    va_list args;
    (void)name;
    (void)status;
    (void)category;
    if (runner == NULL || message == NULL) return;
    runner->logged++;
    va_start(args, message);
    vsnprintf(runner->message, MESSAGE_SIZE, message, args);
    va_end(args);
}

static void *allocate(size_t count, size_t size) { return calloc(count, size); }

/* dlsym returns void *; POSIX guarantees it converts to a function pointer. */
static int load_symbol(Runner *runner, void *field, const char *name, char *error, size_t error_size) {
    void *address = dlsym(runner->library, name);
    if (address == NULL) {
        snprintf(error, error_size, "the FMU's binary lacks %s", name);
        return 0;
    }
    memcpy(field, &address, sizeof address);
    return 1;
}

/* The FMU's binary loaded with the calls a run makes; NULL with a reason in `error`. */
RUNNER_EXPORT void *runner_load(const char *library, char *error, size_t error_size) {
    Runner *runner = calloc(1, sizeof *runner);
    if (runner == NULL) {
        snprintf(error, error_size, "out of memory");
        return NULL;
    }
    runner->library = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (runner->library == NULL) {
        snprintf(error, error_size, "cannot load %s", library);
        free(runner);
        return NULL;
    }
    if (!(load_symbol(runner, &runner->instantiate, "fmi2Instantiate", error, error_size)
          && load_symbol(runner, &runner->free_instance, "fmi2FreeInstance", error, error_size)
          && load_symbol(runner, &runner->reset, "fmi2Reset", error, error_size)
          && load_symbol(runner, &runner->setup_experiment, "fmi2SetupExperiment", error, error_size)
          && load_symbol(runner, &runner->set_real, "fmi2SetReal", error, error_size)
          && load_symbol(runner, &runner->set_integer, "fmi2SetInteger", error, error_size)
          && load_symbol(runner, &runner->enter_initialization, "fmi2EnterInitializationMode", error, error_size)
          && load_symbol(runner, &runner->exit_initialization, "fmi2ExitInitializationMode", error, error_size)
          && load_symbol(runner, &runner->do_step, "fmi2DoStep", error, error_size)
          && load_symbol(runner, &runner->get_real, "fmi2GetReal", error, error_size))) {
        dlclose(runner->library);
        free(runner);
        return NULL;
    }
    runner->callbacks.logger = logger;
    runner->callbacks.allocateMemory = allocate;
    runner->callbacks.freeMemory = free;
    runner->callbacks.componentEnvironment = runner;
    return runner;
}

/* The library stays loaded until the process ends, as in the general path. */
RUNNER_EXPORT void runner_free(void *runner) { free(runner); }

/* fmi2Warning and better go on; anything worse ends the run. */
#define CALL(which, expression)                                  \
    do {                                                         \
        fmi2Status status_ = (expression);                       \
        if (status_ > fmi2Warning) return fail(outcome, which, status_, k); \
    } while (0)

static int fail(Outcome *outcome, int call, fmi2Status status, long step) {
    outcome->call = call;
    outcome->status = (int)status;
    outcome->step = step;
    return 0;
}

#define MAX_OUTPUTS 256

/* The outputs at communication point k, into y[j (steps + 1) + k]. */
static fmi2Status get_outputs(Runner *r, fmi2Component c, const Plan *p, double *y, size_t k) {
    double values[MAX_OUTPUTS];
    size_t j, points = (size_t)p->steps + 1;
    fmi2Status status = r->get_real(c, p->output_vr, p->n_outputs, values);
    for (j = 0; j < p->n_outputs; j++) y[j * points + k] = values[j];
    return status;
}

/* One run on instance c (fresh or reset); 1 when it completed. */
static int simulate(Runner *r, fmi2Component c, const Plan *p, const double *reals, const fmi2Integer *integers,
                    double *y, Outcome *outcome) {
    size_t change = 0;
    long k = -1;
    CALL(CALL_SETUP, r->setup_experiment(c, p->tolerance_defined ? fmi2True : fmi2False, p->tolerance, p->start,
                                         fmi2False, 0.0));
    if (p->n_reals) CALL(CALL_SET_REAL, r->set_real(c, p->real_vr, p->n_reals, reals));
    if (p->n_integers) CALL(CALL_SET_INTEGER, r->set_integer(c, p->integer_vr, p->n_integers, integers));
    CALL(CALL_ENTER_INITIALIZATION, r->enter_initialization(c));
    CALL(CALL_EXIT_INITIALIZATION, r->exit_initialization(c));
    CALL(CALL_GET_REAL, get_outputs(r, c, p, y, 0));
    for (k = 0; k < p->steps; k++) {
        if (change < p->n_changes && p->change_step[change] == k) {
            CALL(CALL_SET_REAL, r->set_real(c, p->input_vr, p->n_inputs, p->change_values + change * p->n_inputs));
            change++;
        }
        CALL(CALL_DO_STEP, r->do_step(c, p->start + k * p->step, p->step, fmi2True));
        CALL(CALL_GET_REAL, get_outputs(r, c, p, y, (size_t)k + 1));
    }
    outcome->call = COMPLETED;
    return 1;
}

/* `runs` runs: row i of `reals` (runs x n_reals) and `integers` (runs x n_integers) are run
 * i's settings; output j at communication point k goes to
 * outputs[(i n_outputs + j) (steps + 1) + k] (each output's trajectory contiguous, as the
 * metrics read it), the run's outcome to outcomes[i]. Returns the number of runs that completed. */
RUNNER_EXPORT long runner_batch(void *handle, const char *guid, const char *resources, const Plan *p,
                                size_t runs, const double *reals, const fmi2Integer *integers, double *outputs,
                                Outcome *outcomes) {
    Runner *r = (Runner *)handle;
    fmi2Component c = NULL;
    if (p->n_outputs > MAX_OUTPUTS || p->steps < 0) return -1;
    long completed = 0;
    size_t i, points = (size_t)p->steps + 1;
    for (i = 0; i < runs; i++) {
        Outcome *outcome = &outcomes[i];
        fmi2Status reset;
        r->message[0] = '\0';
        r->logged = 0;
        reset = c == NULL ? fmi2OK : r->reset(c);
        if (c == NULL)
            c = r->instantiate("sweep", fmi2CoSimulation, guid, resources, &r->callbacks, fmi2False, fmi2False);
        if (c == NULL)
            fail(outcome, CALL_INSTANTIATE, fmi2Error, -1);
        else if (reset > fmi2Warning)
            fail(outcome, CALL_RESET, reset, -1);
        else if (simulate(r, c, p, reals + i * p->n_reals, integers + i * p->n_integers,
                          outputs + i * points * p->n_outputs, outcome))
            completed++;
        outcome->logged = r->logged;
        memcpy(outcome->message, r->message, MESSAGE_SIZE);
        if (outcome->call != COMPLETED && c != NULL) {
            r->free_instance(c);  /* a failed run cannot leak into the next one */
            c = NULL;
        }
    }
    if (c != NULL) r->free_instance(c);
    return completed;
}
