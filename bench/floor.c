/* The floor of a sweep run: the same FMU stepped through the FMI 2.0 API from C, nothing
 * else. One instance, fmi2Reset between runs; per run fmi2SetupExperiment, the varied
 * parameter set, initialisation, then at every communication point the inputs set, one
 * fmi2DoStep and the outputs read. bench_sweep.py compiles it the way the C test host is
 * compiled (flexlink.toolchain, warnings as errors) and reports every sweep rate against it.
 *
 *   floor SCENARIO    prints `run_ns X` (the median over REPEATS passes of the mean cost of
 *                     a run) and `step_ns X` (that divided by the steps of a run)
 *
 * SCENARIO holds lines `key values...` (the C test host's format, and two more):
 *   library PATH | guid GUID | step H | steps N | input VR | output VR
 *   at K VR VALUE     input VR holds VALUE from step K on (default 0)
 *   runs R            runs per pass
 *   vary VR LOW HIGH  a Real parameter, LOW to HIGH evenly over the runs of a pass
 */
#define _POSIX_C_SOURCE 200809L

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAX_ITEMS 64
#define REPEATS 5

typedef struct {
    char library[1024], guid[128];
    double step, low, high;
    long steps, runs, event_step[MAX_ITEMS];
    size_t n_inputs, n_outputs, n_events;
    fmi2ValueReference input_vr[MAX_ITEMS], output_vr[MAX_ITEMS], event_vr[MAX_ITEMS], varied;
    double event_value[MAX_ITEMS];
} Scenario;

static void fail(const char *what) {
    fprintf(stderr, "floor: %s\n", what);
    exit(1);
}

static size_t add(size_t count, const char *what) {
    if (count >= MAX_ITEMS) fail(what);
    return count + 1;
}

static void read_scenario(const char *path, Scenario *s) {
    char line[2048];
    FILE *file = fopen(path, "r");
    unsigned vr;
    if (file == NULL) fail("cannot open the scenario");
    memset(s, 0, sizeof *s);
    while (fgets(line, sizeof line, file)) {
        if (sscanf(line, "library %1023s", s->library) == 1 || sscanf(line, "guid %127s", s->guid) == 1
            || sscanf(line, "step %lf", &s->step) == 1 || sscanf(line, "steps %ld", &s->steps) == 1
            || sscanf(line, "runs %ld", &s->runs) == 1)
            continue;
        if (sscanf(line, "vary %u %lf %lf", &vr, &s->low, &s->high) == 3) {
            s->varied = vr;
        } else if (sscanf(line, "input %u", &vr) == 1) {
            s->input_vr[s->n_inputs] = vr;
            s->n_inputs = add(s->n_inputs, "too many inputs");
        } else if (sscanf(line, "output %u", &vr) == 1) {
            s->output_vr[s->n_outputs] = vr;
            s->n_outputs = add(s->n_outputs, "too many outputs");
        } else if (sscanf(line, "at %ld %u %lf", &s->event_step[s->n_events], &vr, &s->event_value[s->n_events]) == 3) {
            s->event_vr[s->n_events] = vr;
            s->n_events = add(s->n_events, "too many input events");
        }
    }
    fclose(file);
    if (s->steps < 1 || s->runs < 1 || s->step <= 0) fail("the scenario needs step, steps and runs");
}

/* Each input's value at step k: that of its last event at or before k. */
static void inputs_at(const Scenario *s, long k, double *values) {
    size_t i, e;
    for (i = 0; i < s->n_inputs; i++) {
        long latest = -1;
        values[i] = 0.0;
        for (e = 0; e < s->n_events; e++)
            if (s->event_vr[e] == s->input_vr[i] && s->event_step[e] <= k && s->event_step[e] >= latest) {
                latest = s->event_step[e];
                values[i] = s->event_value[e];
            }
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env, (void)name, (void)status, (void)category, (void)message;
}

static void *symbol(void *library, const char *name) {
    void *address = dlsym(library, name);
    if (address == NULL) fail(name);
    return address;
}

#define FUNCTION(type, name) type *name; *(void **)&name = symbol(library, #name)

static double now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}

static int compare_doubles(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    double *table; /* every step's inputs, looked up before the clock starts */
    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    Scenario s;
    double outputs[MAX_ITEMS], per_run[REPEATS];
    void *library;
    fmi2Component c;
    long k, run;
    int r;
    if (argc != 2) fail("usage: floor SCENARIO");
    read_scenario(argv[1], &s);
    table = malloc(sizeof(double) * (size_t)s.steps * MAX_ITEMS);
    if (table == NULL) fail("out of memory");
    for (k = 0; k < s.steps; k++) inputs_at(&s, k, table + k * MAX_ITEMS);
    library = dlopen(s.library, RTLD_NOW | RTLD_LOCAL);
    if (library == NULL) fail(dlerror());
    {
        FUNCTION(fmi2InstantiateTYPE, fmi2Instantiate);
        FUNCTION(fmi2ResetTYPE, fmi2Reset);
        FUNCTION(fmi2SetupExperimentTYPE, fmi2SetupExperiment);
        FUNCTION(fmi2SetRealTYPE, fmi2SetReal);
        FUNCTION(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode);
        FUNCTION(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode);
        FUNCTION(fmi2DoStepTYPE, fmi2DoStep);
        FUNCTION(fmi2GetRealTYPE, fmi2GetReal);
        FUNCTION(fmi2FreeInstanceTYPE, fmi2FreeInstance);
        c = fmi2Instantiate("floor", fmi2CoSimulation, s.guid, NULL, &callbacks, fmi2False, fmi2False);
        if (c == NULL) fail("fmi2Instantiate failed");
        for (r = 0; r < REPEATS; r++) {
            double start = now_ns();
            for (run = 0; run < s.runs; run++) {
                double value = s.runs > 1 ? s.low + (s.high - s.low) * run / (s.runs - 1) : s.low;
                if (fmi2Reset(c) > fmi2Warning || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning
                    || fmi2SetReal(c, &s.varied, 1, &value) > fmi2Warning
                    || fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning
                    || fmi2GetReal(c, s.output_vr, s.n_outputs, outputs) > fmi2Warning)
                    fail("initialising a run failed");
                for (k = 0; k < s.steps; k++)
                    if (fmi2SetReal(c, s.input_vr, s.n_inputs, table + k * MAX_ITEMS) > fmi2Warning
                        || fmi2DoStep(c, k * s.step, s.step, fmi2True) > fmi2Warning
                        || fmi2GetReal(c, s.output_vr, s.n_outputs, outputs) > fmi2Warning)
                        fail("a step failed");
            }
            per_run[r] = (now_ns() - start) / s.runs;
        }
        qsort(per_run, REPEATS, sizeof(double), compare_doubles);
        printf("run_ns %.1f\nstep_ns %.2f\n", per_run[REPEATS / 2], per_run[REPEATS / 2] / s.steps);
        fmi2FreeInstance(c);
    }
    free(table);
    return 0;
}
