/* Test probe of the native AMM: its right-hand side amm_derivative called directly, for the
 * comparison with the sympy Lagrangian (tests/test_amm_model.py). Compiled with the FMU's
 * sources into a shared library of its own; not part of any FMU. */
#include <stdlib.h>
#include <string.h>

#include "fmu.h"

int amm_derivative(const void *model_data, const double *x, const double *u, double *xdot);

#define EXPORT __attribute__((visibility("default")))

/* The model data for `values` (every variable, in value-reference order), or NULL when
 * model_initialize refuses them. */
EXPORT void *probe_create(const double *values, int count) {
    ModelInstance comp;
    void *data;
    const char *unusable = NULL;
    if (count != N_VARIABLES) return NULL;
    memset(&comp, 0, sizeof comp);
    memcpy(comp.s.values, values, sizeof comp.s.values);
    data = calloc(1, model_data_size);
    if (data != NULL && model_initialize(&comp, data, &unusable) != STATUS_OK) {
        free(data);
        return NULL;
    }
    return data;
}

EXPORT int probe_derivative(const void *data, const double *x, const double *u, double *xdot) {
    return amm_derivative(data, x, u, xdot);
}

EXPORT void probe_free(void *data) { free(data); }
