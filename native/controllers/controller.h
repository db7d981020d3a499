/* The controller FMUs' framework over native/framework: co-simulation only, no continuous
 * state. controller.c implements the model hooks of fmu.h for every controller: the held
 * outputs are the model state, doStep computes them from the measurements and the
 * set-point at the step's start (docs/controllers.md, "Timing"). A law file (lqr.c, smc.c)
 * supplies law_unusable and law_control; the generated interface files give each joint's
 * variables by role (joint_variable, ROLE_*). */
#ifndef FLEXLINK_CONTROLLER_H
#define FLEXLINK_CONTROLLER_H

#include "fmu.h"

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

/* Index in model_variables of each joint's variable of each role, -1 where it has none. */
extern const int joint_variable[JOINTS][ROLES];

/* The value of joint `joint`'s variable of `role` (the role must exist). Inline, as is
 * clamp, so that a law file calls nothing of controller.c, which calls the law. */
static inline double joint_value(const double *values, int joint, int role) {
    return values[joint_variable[joint][role]];
}

/* The set-point and its first two derivatives at time t. */
typedef struct {
    double r, r_dot, r_ddot;
} Reference;

/* Joint `joint`'s set-point profile at t: a step at setpoint_time when move_duration is 0
 * (the step counts as taken within 1e-9 relative of setpoint_time, the rounding of a
 * master's time), else the quintic move from setpoint_initial to setpoint_final. */
Reference setpoint_at(const double *values, int joint, double t);

static inline double clamp(double x, double low, double high) { return x < low ? low : x > high ? high : x; }

/* --- implemented by the law file ------------------------------------------------------ */

/* Why the joint's parameters (each within its rule) give no usable law, or NULL. */
const char *law_unusable(const double *values, int joint);

/* The unsaturated control of joint `joint` from the measurements in `values` and the
 * set-point `ref`; *surface receives the sliding variable (0 for a law without one). */
double law_control(const double *values, int joint, const Reference *ref, double *surface);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
