/* The model hooks (fmu.h) of a model made of LINEAR_SYSTEMS independent 4-state linear
 * systems, one per input: system k holds the interface's states 4k..4k+3 and takes its
 * input k, and the model data is the array of systems. A linear model's file defines
 * LINEAR_SYSTEMS and model_initialize, then includes this file once; the SLFM has one
 * system, the decoupled TLFM two. */
#ifndef FLEXLINK_LINEAR_MODEL_H
#define FLEXLINK_LINEAR_MODEL_H

#ifndef LINEAR_SYSTEMS
#error "define LINEAR_SYSTEMS before including linear_model.h"
#endif

#include <string.h>

#include "fmu.h"
#include "linear.h"

const size_t model_data_size = sizeof(LinearSystem) * LINEAR_SYSTEMS;
const size_t model_state_capacity = LINEAR_STATES * LINEAR_SYSTEMS;

void model_publish(const void *data, double *values) {
    const LinearSystem *systems = data;
    int i, k;
    for (k = 0; k < LINEAR_SYSTEMS; k++)
        for (i = 0; i < LINEAR_STATES; i++) values[state_value[LINEAR_STATES * k + i]] = systems[k].x[i];
}

Status model_step(ModelInstance *comp, double h) {
    LinearSystem *systems = comp->data;
    double next[LINEAR_SYSTEMS][LINEAR_STATES];
    int k;
    for (k = 0; k < LINEAR_SYSTEMS; k++)
        if (linear_advance(comp, &systems[k], comp->s.values[input_index[k]], h, next[k]) != STATUS_OK)
            return STATUS_ERROR;
    for (k = 0; k < LINEAR_SYSTEMS; k++) memcpy(systems[k].x, next[k], sizeof next[k]);
    return STATUS_OK;
}

size_t model_state_length(const void *data) {
    (void)data;
    return model_state_capacity;
}

void model_save(const void *data, double *state) { linear_save(data, LINEAR_SYSTEMS, state); }

const char *model_load(void *data, const double *state, size_t *entry) {
    return linear_load(data, LINEAR_SYSTEMS, state, entry);
}

void model_state_name(const void *data, size_t entry, char field[MODEL_FIELD_SIZE]) {
    (void)data;
    linear_state_name(entry, field);
}

/* Model Exchange: the state vector is the saved state, system after system. */
void model_get_states(const void *data, double *x) { linear_save(data, LINEAR_SYSTEMS, x); }

void model_set_states(void *data, const double *x) {
    size_t entry;
    (void)linear_load(data, LINEAR_SYSTEMS, x, &entry); /* the framework has checked x finite */
}

Status model_derivatives(const ModelInstance *comp, const void *data, double *dx) {
    const LinearSystem *systems = data;
    int k;
    for (k = 0; k < LINEAR_SYSTEMS; k++)
        linear_derivative(&systems[k], comp->s.values[input_index[k]], dx + k * LINEAR_STATES);
    return STATUS_OK;
}

#endif
