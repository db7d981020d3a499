/* The model hooks (fmu.h) of every controller FMU, the set-point profile and the
 * saturation (controller.h). The model data is what the FMU publishes: each joint's held
 * control, the set-point at the FMU's time and the sliding variable, and the limit. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "controller.h"

#define HELD 3 /* control, reference, surface: the saved entries of a joint */
#define TIME_ROUNDING 1e-9
/* the largest |r_dot| T/D and |r_ddot| T^2/D of the quintic move: at tau = 1/2 and at
 * tau = (3 - sqrt 3)/6 */
#define QUINTIC_PEAK_RATE 1.875
#define QUINTIC_PEAK_ACCELERATION 5.773502691896258

typedef struct {
    double control, reference, surface;
} Held;

typedef struct {
    Held joint[JOINTS];
    double limit;
} ControllerData;

const size_t model_data_size = sizeof(ControllerData);
const size_t model_state_capacity = HELD * JOINTS;

static const int HELD_ROLE[HELD] = {ROLE_control, ROLE_reference, ROLE_surface};

Reference setpoint_at(const double *values, int joint, double t) {
    double initial = joint_value(values, joint, ROLE_setpoint_initial);
    double final = joint_value(values, joint, ROLE_setpoint_final);
    double t0 = joint_value(values, joint, ROLE_setpoint_time);
    double duration = joint_value(values, joint, ROLE_move_duration), tau, d;
    Reference ref = {0.0, 0.0, 0.0};
    if (duration == 0.0) {
        ref.r = t >= t0 - TIME_ROUNDING * fmax(1.0, fabs(t0)) ? final : initial;
        return ref;
    }
    tau = clamp((t - t0) / duration, 0.0, 1.0);
    d = final - initial;
    ref.r = initial + d * tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    ref.r_dot = d / duration * tau * tau * (30.0 - 60.0 * tau + 30.0 * tau * tau);
    ref.r_ddot = d / (duration * duration) * tau * (60.0 - 180.0 * tau + 120.0 * tau * tau);
    return ref;
}

/* A move too short for its size has a rate or acceleration past the double range. */
static int move_finite(const double *values, int joint) {
    double duration = joint_value(values, joint, ROLE_move_duration);
    double size = fabs(joint_value(values, joint, ROLE_setpoint_final) - joint_value(values, joint, ROLE_setpoint_initial));
    if (duration == 0.0) return 1;
    return isfinite(QUINTIC_PEAK_RATE * size / duration) &&
           isfinite(QUINTIC_PEAK_ACCELERATION * size / (duration * duration));
}

Status model_initialize(const ModelInstance *comp, void *data, const char **unusable) {
    ControllerData *c = data;
    const double *values = comp->s.values;
    int j;
    for (j = 0; j < JOINTS; j++) {
        *unusable = move_finite(values, j) ? law_unusable(values, j)
                                           : "gives a set-point move whose rate or acceleration is not finite";
        if (*unusable != NULL) return STATUS_ERROR;
        c->joint[j].control = 0.0; /* nothing measured yet */
        c->joint[j].surface = 0.0;
        c->joint[j].reference = setpoint_at(values, j, comp->s.time).r;
    }
    c->limit = joint_value(values, 0, ROLE_limit);
    return STATUS_OK;
}

void model_publish(const void *data, double *values) {
    const ControllerData *c = data;
    int j;
    for (j = 0; j < JOINTS; j++) {
        values[joint_variable[j][ROLE_control]] = c->joint[j].control;
        values[joint_variable[j][ROLE_reference]] = c->joint[j].reference;
        if (joint_variable[j][ROLE_surface] >= 0) values[joint_variable[j][ROLE_surface]] = c->joint[j].surface;
    }
}

/* The control for [t+h, t+2h] from the measurements and the set-point at t = comp->s.time,
 * saturated; the reference published is the set-point at t + h. */
Status model_step(ModelInstance *comp, double h) {
    ControllerData *c = comp->data;
    const double *values = comp->s.values;
    Held next[JOINTS];
    int j;
    for (j = 0; j < JOINTS; j++) {
        Reference ref = setpoint_at(values, j, comp->s.time);
        double surface = 0.0, control = law_control(values, j, &ref, &surface);
        if (!isfinite(control) || !isfinite(surface)) {
            log_message(comp, STATUS_ERROR, "the law gives a non-finite %s (%g) at t = %.17g; the state is kept",
                        isfinite(control) ? "sliding variable" : "control", isfinite(control) ? surface : control,
                        comp->s.time);
            return STATUS_ERROR;
        }
        next[j].control = clamp(control, -c->limit, c->limit);
        next[j].surface = surface;
        next[j].reference = setpoint_at(values, j, comp->s.time + h).r;
    }
    memcpy(c->joint, next, sizeof next);
    return STATUS_OK;
}

size_t model_state_length(const void *data) {
    (void)data;
    return model_state_capacity;
}

void model_save(const void *data, double *state) {
    const ControllerData *c = data;
    int j;
    for (j = 0; j < JOINTS; j++) {
        state[HELD * j] = c->joint[j].control;
        state[HELD * j + 1] = c->joint[j].reference;
        state[HELD * j + 2] = c->joint[j].surface;
    }
}

/* A held control beyond the limit (of the saved parameters) is no state this FMU can be in. */
const char *model_load(void *data, const double *state, size_t *entry) {
    ControllerData *c = data;
    Held loaded[JOINTS];
    int j;
    for (*entry = 0; *entry < model_state_capacity; (*entry)++)
        if (!isfinite(state[*entry])) return "must be a finite number";
    for (j = 0; j < JOINTS; j++) {
        *entry = (size_t)(HELD * j);
        if (fabs(state[*entry]) > c->limit) return "must lie within the saturation limit";
        loaded[j].control = state[HELD * j];
        loaded[j].reference = state[HELD * j + 1];
        loaded[j].surface = joint_variable[j][ROLE_surface] >= 0 ? state[HELD * j + 2] : 0.0;
    }
    memcpy(c->joint, loaded, sizeof loaded);
    return NULL;
}

void model_state_name(const void *data, size_t entry, char field[MODEL_FIELD_SIZE]) {
    int joint = (int)(entry / HELD), role = HELD_ROLE[entry % HELD];
    (void)data;
    if (joint >= JOINTS || joint_variable[joint][role] < 0)
        snprintf(field, MODEL_FIELD_SIZE, "entry %lu", (unsigned long)entry);
    else
        snprintf(field, MODEL_FIELD_SIZE, "%s", model_variables[joint_variable[joint][role]].name);
}

/* No continuous state: the Model Exchange hooks have nothing to do (and the FMU offers
 * co-simulation only). */
void model_get_states(const void *data, double *x) { (void)data, (void)x; }

void model_set_states(void *data, const double *x) { (void)data, (void)x; }

Status model_derivatives(const ModelInstance *comp, const void *data, double *dx) {
    (void)comp, (void)data, (void)dx;
    return STATUS_OK;
}
