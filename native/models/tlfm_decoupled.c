/* TLFM, decoupled: shoulder and elbow as two independent 4-state linear systems
 * (flexlink.runtime.tlfm_decoupled in C). The coefficients are parameters; their defaults
 * are the printed A1, b1, A2, b2. */
#define STAGES 2
#define LINEAR_SYSTEMS STAGES
#include "linear_model.h"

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

Status model_initialize(const ModelInstance *comp, void *data, const char **unusable) {
    LinearSystem *systems = data;
    int k;
    for (k = 0; k < STAGES; k++)
        if (!init_stage(comp->s.values, k, &systems[k])) {
            *unusable = NOT_FINITE;
            return STATUS_ERROR;
        }
    return STATUS_OK;
}
