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

/* The interface's variables of one stage, by role. */
typedef struct {
    int input;
    int start[LINEAR_STATES];
    int output[LINEAR_STATES];
    /* rows 3 and 4 of A (columns 2-4) and of b */
    int hub_acc[3], deflection_acc[3], hub_per_volt, deflection_per_volt;
} Stage;

static const Stage STAGE[STAGES] = {
    {IDX_V_m1,
     {IDX_theta1_start, IDX_alpha1_start, IDX_theta1_dot_start, IDX_alpha1_dot_start},
     {IDX_theta1, IDX_alpha1, IDX_theta1_dot, IDX_alpha1_dot},
     {IDX_shoulder_hub_acc_per_deflection, IDX_shoulder_hub_acc_per_hub_rate,
      IDX_shoulder_hub_acc_per_deflection_rate},
     {IDX_shoulder_deflection_acc_per_deflection, IDX_shoulder_deflection_acc_per_hub_rate,
      IDX_shoulder_deflection_acc_per_deflection_rate},
     IDX_shoulder_hub_acc_per_volt, IDX_shoulder_deflection_acc_per_volt},
    {IDX_V_m2,
     {IDX_theta2_start, IDX_alpha2_start, IDX_theta2_dot_start, IDX_alpha2_dot_start},
     {IDX_theta2, IDX_alpha2, IDX_theta2_dot, IDX_alpha2_dot},
     {IDX_elbow_hub_acc_per_deflection, IDX_elbow_hub_acc_per_hub_rate, IDX_elbow_hub_acc_per_deflection_rate},
     {IDX_elbow_deflection_acc_per_deflection, IDX_elbow_deflection_acc_per_hub_rate,
      IDX_elbow_deflection_acc_per_deflection_rate},
     IDX_elbow_hub_acc_per_volt, IDX_elbow_deflection_acc_per_volt},
};

static int parameters_valid(const ModelInstance *comp) {
    const double *p = comp->s.values;
    int i, k;
    for (i = 0; i < N_VARIABLES; i++)
        if (model_variables[i].causality == CAUSALITY_PARAMETER && !require_finite(comp, i)) return 0;
    for (k = 0; k < STAGES; k++) {
        const Stage *s = &STAGE[k];
        /* a positive link stiffness pulls the hub towards the tip and the tip back */
        if (p[s->hub_acc[0]] <= 0.0)
            return reject_parameter(comp, s->hub_acc[0], "must be positive (positive link stiffness)");
        if (p[s->deflection_acc[0]] >= 0.0)
            return reject_parameter(comp, s->deflection_acc[0], "must be negative (positive link stiffness)");
        if (p[s->hub_acc[1]] > 0.0)
            return reject_parameter(comp, s->hub_acc[1], "must not be positive (non-negative damping)");
    }
    return 1;
}

static void init_stage(const double *p, const Stage *s, LinearSystem *system) {
    const double a[LINEAR_STATES * LINEAR_STATES] = {
        0, 0, 1, 0,
        0, 0, 0, 1,
        0, p[s->hub_acc[0]], p[s->hub_acc[1]], p[s->hub_acc[2]],
        0, p[s->deflection_acc[0]], p[s->deflection_acc[1]], p[s->deflection_acc[2]]};
    const double b[LINEAR_STATES] = {0, 0, p[s->hub_per_volt], p[s->deflection_per_volt]};
    double x0[LINEAR_STATES];
    int i;
    for (i = 0; i < LINEAR_STATES; i++) x0[i] = p[s->start[i]];
    linear_init(system, a, b, x0);
}

fmi2Status model_initialize(const ModelInstance *comp, void *data) {
    Data *d = data;
    int k;
    if (!parameters_valid(comp)) return fmi2Error;
    for (k = 0; k < STAGES; k++) init_stage(comp->s.values, &STAGE[k], &d->stage[k]);
    return fmi2OK;
}

void model_publish(const void *data, double *values) {
    const Data *d = data;
    int i, k;
    for (k = 0; k < STAGES; k++)
        for (i = 0; i < LINEAR_STATES; i++) values[STAGE[k].output[i]] = d->stage[k].x[i];
}

fmi2Status model_step(ModelInstance *comp, double h) {
    Data *d = comp->data;
    double next[STAGES][LINEAR_STATES];
    int k;
    for (k = 0; k < STAGES; k++)
        if (linear_advance(comp, &d->stage[k], comp->s.values[STAGE[k].input], h, next[k]) != fmi2OK)
            return fmi2Error;
    for (k = 0; k < STAGES; k++) memcpy(d->stage[k].x, next[k], sizeof next[k]);
    return fmi2OK;
}

/* The state vector: the shoulder's four states, then the elbow's. */
void model_get_states(const void *data, double *x) {
    const Data *d = data;
    int k;
    for (k = 0; k < STAGES; k++) memcpy(x + k * LINEAR_STATES, d->stage[k].x, sizeof d->stage[k].x);
}

void model_set_states(void *data, const double *x) {
    Data *d = data;
    int k;
    for (k = 0; k < STAGES; k++) memcpy(d->stage[k].x, x + k * LINEAR_STATES, sizeof d->stage[k].x);
}

fmi2Status model_derivatives(const ModelInstance *comp, void *data, double *dx) {
    const Data *d = data;
    int k;
    for (k = 0; k < STAGES; k++)
        linear_derivative(&d->stage[k], comp->s.values[STAGE[k].input], dx + k * LINEAR_STATES);
    return fmi2OK;
}
