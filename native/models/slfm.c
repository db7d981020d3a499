/* SLFM: a single flexible link on a geared DC motor (flexlink.runtime.slfm in C).
 * States (theta, alpha, theta_dot, alpha_dot), input V_m; thesis eqs. 2.19-2.21. */
#include <string.h>

#include "fmu.h"
#include "linear.h"

const size_t model_data_size = sizeof(LinearSystem);

fmi2Status model_initialize(const ModelInstance *comp, void *data, const char **unusable) {
    const double *p = comp->s.values;
    double eta_g, k_g, k_s, j_l, j_total, p1, p2, p3, p4, x0[LINEAR_STATES];
    int i;
    eta_g = p[IDX_gear_efficiency];
    k_g = p[IDX_gear_ratio];
    k_s = p[IDX_link_stiffness];
    j_l = p[IDX_link_inertia];
    /* the hub inertia seen at the link: J_eq plus the rotor reflected through the gearbox */
    j_total = p[IDX_hub_inertia] + p[IDX_rotor_inertia] * k_g * k_g * eta_g;
    p1 = (eta_g * p[IDX_motor_efficiency] * p[IDX_torque_constant] * p[IDX_back_emf_constant] * k_g * k_g +
          p[IDX_viscous_damping] * p[IDX_armature_resistance]) / (j_total * p[IDX_armature_resistance]);
    p2 = k_s / j_total;
    p3 = eta_g * p[IDX_motor_efficiency] * p[IDX_torque_constant] * k_g / (j_total * p[IDX_armature_resistance]);
    p4 = k_s * (j_l + j_total) / (j_l * j_total);
    {
        const double a[LINEAR_STATES * LINEAR_STATES] = {0, 0, 1, 0, 0, 0, 0, 1, 0, p2, -p1, 0, 0, -p4, p1, 0};
        const double b[LINEAR_STATES] = {0, 0, p3, -p3};
        for (i = 0; i < LINEAR_STATES; i++) x0[i] = p[state_start[i]];
        if (!linear_init(data, a, b, x0)) {
            *unusable = NOT_FINITE;
            return fmi2Error;
        }
    }
    return fmi2OK;
}

void model_publish(const void *data, double *values) {
    const LinearSystem *link = data;
    int i;
    for (i = 0; i < LINEAR_STATES; i++) values[state_value[i]] = link->x[i];
}

fmi2Status model_step(ModelInstance *comp, double h) {
    LinearSystem *link = comp->data;
    double next[LINEAR_STATES];
    if (linear_advance(comp, link, comp->s.values[input_index[0]], h, next) != fmi2OK) return fmi2Error;
    memcpy(link->x, next, sizeof next);
    return fmi2OK;
}

const size_t model_state_capacity = LINEAR_STATES * 1;

size_t model_state_length(const void *data) {
    (void)data;
    return model_state_capacity;
}

void model_save(const void *data, double *state) { linear_save(data, 1, state); }

const char *model_load(void *data, const double *state, size_t *entry) {
    return linear_load(data, 1, state, entry);
}

void model_state_name(const void *data, size_t entry, char field[MODEL_FIELD_SIZE]) {
    (void)data;
    linear_state_name(entry, field);
}

/* Model Exchange: the state vector is the saved state, x = (theta, alpha, theta_dot, alpha_dot). */
void model_get_states(const void *data, double *x) { linear_save(data, 1, x); }

void model_set_states(void *data, const double *x) {
    size_t entry;
    (void)linear_load(data, 1, x, &entry); /* the framework has checked x finite */
}

fmi2Status model_derivatives(const ModelInstance *comp, const void *data, double *dx) {
    linear_derivative(data, comp->s.values[input_index[0]], dx);
    return fmi2OK;
}
