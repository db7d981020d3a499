/* The model data from the parameters: every parameter's rule (generated from the
 * interface), then the model's own checks, the initial outputs, and for a model that is
 * unusable as a whole, the parameter to name. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu.h"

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

int first_non_finite_output(const double *values) {
    int i;
    for (i = 0; i < N_VARIABLES; i++)
        if ((model_variables[i].causality == CAUSALITY_OUTPUT || model_variables[i].causality == CAUSALITY_LOCAL) &&
            !isfinite(values[i]))
            return i;
    return -1;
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
#define REASON_SIZE 320 /* the longest reason, the AMM's too-stiff one, has about 230 characters */

/* The model from comp's parameters into `data`: NULL, LOGGED or why it is unusable. */
static const char *set_up(const ModelInstance *comp, void *data, char reason[REASON_SIZE]) {
    double values[N_VARIABLES];
    const char *unusable = NULL;
    int i;
    if (model_initialize(comp, data, &unusable) != STATUS_OK) return unusable != NULL ? unusable : LOGGED;
    memcpy(values, comp->s.values, sizeof values);
    model_publish(data, values);
    i = first_non_finite_output(values);
    if (i < 0) return NULL;
    snprintf(reason, REASON_SIZE, "gives a non-finite initial %s", model_variables[i].name);
    return reason;
}

/* The parameter to name for an unusable model: the first (by value reference) whose
 * default alone makes it usable, else the first that differs from its default
 * (flexlink.runtime.model.Model._culprit). Trials run silently in `data`. */
static int culprit(const ModelInstance *comp, void *data) {
    ModelInstance trial = *comp;
    char reason[REASON_SIZE];
    int i, first_changed = -1;
    trial.sink = NULL;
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

Status prepare_model(const ModelInstance *comp, void *data) {
    char text[REASON_SIZE];
    const char *reason;
    if (!parameters_valid(comp)) return STATUS_ERROR;
    reason = set_up(comp, data, text);
    if (reason == NULL) return STATUS_OK;
    if (reason[0] != '\0') {
        /* the culprit's trials overwrite the reason's buffer */
        char kept[REASON_SIZE];
        snprintf(kept, sizeof kept, "%s", reason);
        reject_parameter(comp, culprit(comp, data), kept);
    }
    return STATUS_ERROR;
}

