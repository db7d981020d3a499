#include <math.h>
#include <stdio.h>
#include <string.h>

#include "linalg.h"
#include "linear.h"

#define N LINEAR_STATES
#define AUGMENTED (LINEAR_STATES + 1)


void linear_save(const LinearSystem *systems, int count, double *state) {
    int k;
    for (k = 0; k < count; k++) memcpy(state + N * k, systems[k].x, sizeof systems[k].x);
}

const char *linear_load(LinearSystem *systems, int count, const double *state, size_t *entry) {
    int k, i;
    for (k = 0; k < count; k++)
        for (i = 0; i < N; i++) {
            *entry = (size_t)(N * k + i);
            if (!isfinite(state[*entry])) return "must be a finite number";
            systems[k].x[i] = state[*entry];
        }
    return NULL;
}

void linear_state_name(size_t entry, char field[MODEL_FIELD_SIZE]) {
    snprintf(field, MODEL_FIELD_SIZE, "%s", entry < N_STATES ? model_variables[state_value[entry]].name : "?");
}

/* Phi(h) and Gamma(h) from the exponential of the augmented matrix [[A, B], [0, 0]] h. */
static int discretise(const LinearSystem *system, double h, Transition *transition) {
    double augmented[AUGMENTED * AUGMENTED] = {0}, exponential[AUGMENTED * AUGMENTED];
    int i, j;
    for (i = 0; i < N; i++) {
        for (j = 0; j < N; j++) augmented[i * AUGMENTED + j] = system->a[i * N + j] * h;
        augmented[i * AUGMENTED + N] = system->b[i] * h;
    }
    if (!expm(AUGMENTED, augmented, exponential)) return 0;
    for (i = 0; i < N; i++) {
        for (j = 0; j < N; j++) transition->phi[i * N + j] = exponential[i * AUGMENTED + j];
        transition->gamma[i] = exponential[i * AUGMENTED + N];
    }
    transition->h = h;
    return 1;
}

int linear_init(LinearSystem *system, const double *a, const double *b, const double *x0) {
    int i;
    memset(system, 0, sizeof *system);
    memcpy(system->a, a, sizeof system->a);
    memcpy(system->b, b, sizeof system->b);
    memcpy(system->x, x0, sizeof system->x);
    for (i = 0; i < N * N; i++)
        if (!isfinite(a[i])) return 0;
    for (i = 0; i < N; i++)
        if (!isfinite(b[i])) return 0;
    if (!discretise(system, DEFAULT_STEP_SIZE, &system->cache[0])) return 0;
    system->next_slot = 1;
    return 1;
}

static const Transition *transition_for(const ModelInstance *comp, LinearSystem *system, double h) {
    Transition *slot;
    char text[NUMBER_TEXT_SIZE];
    int i;
    for (i = 0; i < LINEAR_CACHE; i++)
        if (system->cache[i].h == h) return &system->cache[i];
    slot = &system->cache[system->next_slot];
    if (!discretise(system, h, slot)) {
        slot->h = 0.0;
        log_message(comp, STATUS_ERROR, "the transition matrix for step size %s is not finite", number_text(h, text));
        return NULL;
    }
    system->next_slot = (system->next_slot + 1) % LINEAR_CACHE;
    return slot;
}

Status linear_advance(const ModelInstance *comp, LinearSystem *system, double u, double h,
                          double next[LINEAR_STATES]) {
    const Transition *transition = transition_for(comp, system, h);
    int i, j;
    if (transition == NULL) return STATUS_ERROR;
    for (i = 0; i < N; i++) {
        double sum = transition->gamma[i] * u;
        for (j = 0; j < N; j++) sum += transition->phi[i * N + j] * system->x[j];
        if (!isfinite(sum)) {
            log_message(comp, STATUS_ERROR, "the step with h = %g gave a non-finite state; kept the last good one", h);
            return STATUS_ERROR;
        }
        next[i] = sum;
    }
    return STATUS_OK;
}

void linear_derivative(const LinearSystem *system, double u, double dx[LINEAR_STATES]) {
    int i, j;
    for (i = 0; i < N; i++) {
        dx[i] = system->b[i] * u;
        for (j = 0; j < N; j++) dx[i] += system->a[i * N + j] * system->x[j];
    }
}
