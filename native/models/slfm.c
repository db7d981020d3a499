/* SLFM: a single flexible link on a geared DC motor (flexlink.runtime.slfm in C).
 * States (theta, alpha, theta_dot, alpha_dot), input V_m; seed equations 2.19-2.21. */
#include <string.h>

#include "fmu.h"
#include "linear.h"

const size_t model_data_size = sizeof(LinearSystem);

static const int STATE_START[LINEAR_STATES] = {IDX_theta_start, IDX_alpha_start, IDX_theta_dot_start,
                                               IDX_alpha_dot_start};
static const int STATE_OUTPUT[LINEAR_STATES] = {IDX_theta, IDX_alpha, IDX_theta_dot, IDX_alpha_dot};

static int parameters_valid(const ModelInstance *comp) {
    static const int positive[] = {IDX_gear_ratio, IDX_torque_constant, IDX_back_emf_constant, IDX_hub_inertia,
                                   IDX_link_inertia, IDX_armature_resistance, IDX_link_stiffness};
    static const int non_negative[] = {IDX_viscous_damping, IDX_rotor_inertia};
    size_t i;
    if (!require_efficiency(comp, IDX_gear_efficiency) || !require_efficiency(comp, IDX_motor_efficiency))
        return 0;
    for (i = 0; i < sizeof positive / sizeof positive[0]; i++)
        if (!require_positive(comp, positive[i])) return 0;
    for (i = 0; i < sizeof non_negative / sizeof non_negative[0]; i++)
        if (!require_non_negative(comp, non_negative[i])) return 0;
    for (i = 0; i < LINEAR_STATES; i++)
        if (!require_finite(comp, STATE_START[i])) return 0;
    return 1;
}

fmi2Status model_initialize(const ModelInstance *comp, void *data) {
    const double *p = comp->s.values;
    double eta_g, k_g, k_s, j_l, j_total, p1, p2, p3, p4, x0[LINEAR_STATES];
    int i;
    if (!parameters_valid(comp)) return fmi2Error;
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
        for (i = 0; i < LINEAR_STATES; i++) x0[i] = p[STATE_START[i]];
        linear_init(data, a, b, x0);
    }
    return fmi2OK;
}

void model_publish(const void *data, double *values) {
    const LinearSystem *link = data;
    int i;
    for (i = 0; i < LINEAR_STATES; i++) values[STATE_OUTPUT[i]] = link->x[i];
}

fmi2Status model_step(ModelInstance *comp, double h) {
    LinearSystem *link = comp->data;
    double next[LINEAR_STATES];
    if (linear_advance(comp, link, comp->s.values[IDX_V_m], h, next) != fmi2OK) return fmi2Error;
    memcpy(link->x, next, sizeof next);
    return fmi2OK;
}

void model_get_states(const void *data, double *x) {
    memcpy(x, ((const LinearSystem *)data)->x, sizeof(double) * LINEAR_STATES);
}

void model_set_states(void *data, const double *x) {
    memcpy(((LinearSystem *)data)->x, x, sizeof(double) * LINEAR_STATES);
}

fmi2Status model_derivatives(const ModelInstance *comp, void *data, double *dx) {
    linear_derivative(data, comp->s.values[IDX_V_m], dx);
    return fmi2OK;
}
