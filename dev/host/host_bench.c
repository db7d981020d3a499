/* The bench modes: median costs of a doStep, a master's cycle and a fmi2GetDerivatives
 * (host.h). */
#define _POSIX_C_SOURCE 200809L

#ifdef _WIN32
#include <windows.h>
#endif
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "host.h"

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
int bench(const Api *api, const Scenario *s) {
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

/* The median cost of one fmi2GetDerivatives at the state after initialisation. */
int me_bench(const Api *api, const Scenario *s) {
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
