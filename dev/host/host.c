/* The C test host's main, its run with the replays, and co-simulation stepping; host.h
 * says what each mode does. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host.h"

int log_count;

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

const fmi2CallbackFunctions CALLBACKS = {logger, NULL, NULL, NULL, NULL};
/* FMI 2.0 lets the logger be NULL: the FMU must then stay silent, not call through it. */
const fmi2CallbackFunctions SILENT_CALLBACKS = {NULL, NULL, NULL, NULL, NULL};

void fail(const char *format, ...) {
    va_list args;
    va_start(args, format);
    vfprintf(stderr, format, args);
    va_end(args);
    fputc('\n', stderr);
    exit(1);
}

void check(fmi2Status status, const char *what) {
    if (status != fmi2OK) fail("%s returned status %d", what, (int)status);
}

fmi2Component instantiate(const Api *api, const Scenario *s) {
    fmi2Component c = api->instantiate("host", fmi2CoSimulation, s->guid, s->resources[0] ? s->resources : NULL,
                                       &CALLBACKS, fmi2False, fmi2False);
    if (c == NULL) fail("fmi2Instantiate failed");
    return c;
}

void initialise(const Api *api, const Scenario *s, fmi2Component c) {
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

const Driver CO_SIMULATION = {instantiate, initialise, run_steps};
const Driver MODEL_EXCHANGE = {me_instantiate, me_initialise, me_run_steps};

/* Runs the scenario, prints the outputs, and checks that a rollback to the state saved
 * halfway, its serialised copy and a reset each replay the outputs bit for bit. */
int run(const Api *api, const Scenario *s, const Driver *driver) {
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

int main(int argc, char **argv) {
    Scenario scenario;
    Api api;
    int status = 1; /* every branch sets it or exits; clang cannot see that fail() exits */
    if (argc != 3) fail("usage: host SCENARIO run|misuse|bench|me|me_misuse|me_bench|fmi3");
    read_scenario(&scenario, argv[1]);
    if (strcmp(argv[2], "fmi3") == 0) {
        load_fmi3(&api, scenario.library);
        status = run(&api, &scenario, &CO_SIMULATION);
        library_close(api.library);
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
    library_close(api.library);
    return status;
}
