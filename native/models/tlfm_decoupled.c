/* TLFM, decoupled: shoulder and elbow as two independent 4-state linear systems
 * (flexlink.runtime.tlfm_decoupled in C). The coefficients are parameters; their defaults
 * are the printed A1, b1, A2, b2. */
#include <string.h>

#include "fmu.h"
#include "linear.h"

#define STAGES 2

typedef struct {
    LinearSystem stage[STAGES];
} Data;

const size_t model_data_size = sizeof(Data);

/* The coefficient parameters of one stage: rows 3 and 4 of A (columns 2-4) and of b. Stage
 * k's states are the interface's states 4k..4k+3 and its input the k-th. */
typedef struct {
    int hub_acc[3], deflection_acc[3], hub_per_volt, deflection_per_volt;
} Stage;

static const Stage STAGE[STAGES] = {
    {{IDX_shoulder_hub_acc_per_deflection, IDX_shoulder_hub_acc_per_hub_rate,
      IDX_shoulder_hub_acc_per_deflection_rate},
     {IDX_shoulder_deflection_acc_per_deflection, IDX_shoulder_deflection_acc_per_hub_rate,
      IDX_shoulder_deflection_acc_per_deflection_rate},
     IDX_shoulder_hub_acc_per_volt, IDX_shoulder_deflection_acc_per_volt},
    {{IDX_elbow_hub_acc_per_deflection, IDX_elbow_hub_acc_per_hub_rate, IDX_elbow_hub_acc_per_deflection_rate},
     {IDX_elbow_deflection_acc_per_deflection, IDX_elbow_deflection_acc_per_hub_rate,
      IDX_elbow_deflection_acc_per_deflection_rate},
     IDX_elbow_hub_acc_per_volt, IDX_elbow_deflection_acc_per_volt},
};

static int init_stage(const double *p, int k, LinearSystem *system) {
    const Stage *s = &STAGE[k];
    const double a[LINEAR_STATES * LINEAR_STATES] = {
        0, 0, 1, 0,
        0, 0, 0, 1,
        0, p[s->hub_acc[0]], p[s->hub_acc[1]], p[s->hub_acc[2]],
        0, p[s->deflection_acc[0]], p[s->deflection_acc[1]], p[s->deflection_acc[2]]};
    const double b[LINEAR_STATES] = {0, 0, p[s->hub_per_volt], p[s->deflection_per_volt]};
    double x0[LINEAR_STATES];
    int i;
    for (i = 0; i < LINEAR_STATES; i++) x0[i] = p[state_start[LINEAR_STATES * k + i]];
    return linear_init(system, a, b, x0);
}

fmi2Status model_initialize(const ModelInstance *comp, void *data, const char **unusable) {
    Data *d = data;
    int k;
    for (k = 0; k < STAGES; k++)
        if (!init_stage(comp->s.values, k, &d->stage[k])) {
            *unusable = NOT_FINITE;
            return fmi2Error;
        }
    return fmi2OK;
}

void model_publish(const void *data, double *values) {
    const Data *d = data;
    int i, k;
    for (k = 0; k < STAGES; k++)
        for (i = 0; i < LINEAR_STATES; i++) values[state_value[LINEAR_STATES * k + i]] = d->stage[k].x[i];
}

fmi2Status model_step(ModelInstance *comp, double h) {
    Data *d = comp->data;
    double next[STAGES][LINEAR_STATES];
    int k;
    for (k = 0; k < STAGES; k++)
        if (linear_advance(comp, &d->stage[k], comp->s.values[input_index[k]], h, next[k]) != fmi2OK)
            return fmi2Error;
    for (k = 0; k < STAGES; k++) memcpy(d->stage[k].x, next[k], sizeof next[k]);
    return fmi2OK;
}

const size_t model_state_capacity = LINEAR_STATES * STAGES;

size_t model_state_length(const void *data) {
    (void)data;
    return model_state_capacity;
}

void model_save(const void *data, double *state) { linear_save(((const Data *)data)->stage, STAGES, state); }

const char *model_load(void *data, const double *state, size_t *entry) {
    return linear_load(((Data *)data)->stage, STAGES, state, entry);
}

void model_state_name(const void *data, size_t entry, char field[MODEL_FIELD_SIZE]) {
    (void)data;
    linear_state_name(entry, field);
}

/* Model Exchange: the state vector is the saved state, the shoulder's four, then the elbow's. */
void model_get_states(const void *data, double *x) { linear_save(((const Data *)data)->stage, STAGES, x); }

void model_set_states(void *data, const double *x) {
    size_t entry;
    (void)linear_load(((Data *)data)->stage, STAGES, x, &entry); /* the framework has checked x finite */
}

fmi2Status model_derivatives(const ModelInstance *comp, const void *data, double *dx) {
    const Data *d = data;
    int k;
    for (k = 0; k < STAGES; k++) linear_derivative(&d->stage[k], comp->s.values[input_index[k]], dx + k * LINEAR_STATES);
    return fmi2OK;
}
