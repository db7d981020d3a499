/* SLFM: a single flexible link on a geared DC motor (flexlink.runtime.slfm in C).
 * States (theta, alpha, theta_dot, alpha_dot), input V_m; thesis eqs. 2.19-2.21. */
#define LINEAR_SYSTEMS 1
#include "linear_model.h"

Status model_initialize(const ModelInstance *comp, void *data, const char **unusable) {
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
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}
