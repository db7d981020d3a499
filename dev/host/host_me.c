/* Model Exchange in the host: classic RK4 at the scenario's step, inputs held over each
 * step and changed in event mode (host.h). */
#include <stdio.h>
#include <string.h>

#include "host.h"

size_t state_count;

fmi2Component me_instantiate(const Api *api, const Scenario *s) {
    fmi2Component c = api->instantiate("host", fmi2ModelExchange, s->guid, s->resources[0] ? s->resources : NULL,
                                       &CALLBACKS, fmi2False, fmi2False);
    if (c == NULL) fail("fmi2Instantiate (Model Exchange) failed");
    return c;
}

void event_update(const Api *api, fmi2Component c) {
    fmi2EventInfo info;
    do check(api->new_discrete_states(c, &info), "fmi2NewDiscreteStates");
    while (info.newDiscreteStatesNeeded);
    check(api->enter_continuous_time_mode(c), "fmi2EnterContinuousTimeMode");
}

/* Initialises into continuous-time mode. */
void me_initialise(const Api *api, const Scenario *s, fmi2Component c) {
    double nominals[MAX_STATES];
    if (s->states < 1 || s->states > MAX_STATES) fail("the scenario needs a states line (1 to %d)", MAX_STATES);
    state_count = (size_t)s->states;
    initialise(api, s, c);
    event_update(api, c);
    check(api->get_nominals(c, nominals, state_count), "fmi2GetNominalsOfContinuousStates");
}

/* dx at time t and state x. */
static void derivative_at(const Api *api, fmi2Component c, double t, const double *x, double *dx) {
    check(api->set_time(c, t), "fmi2SetTime");
    check(api->set_states(c, x, state_count), "fmi2SetContinuousStates");
    check(api->get_derivatives(c, dx, state_count), "fmi2GetDerivatives");
}

/* One classic Runge-Kutta step of h from t. */
static void rk4_step(const Api *api, fmi2Component c, double t, double h) {
    double x[MAX_STATES], k1[MAX_STATES], k2[MAX_STATES], k3[MAX_STATES], k4[MAX_STATES], y[MAX_STATES];
    fmi2Boolean enter_event, terminate;
    size_t i;
    check(api->get_states(c, x, state_count), "fmi2GetContinuousStates");
    derivative_at(api, c, t, x, k1);
    for (i = 0; i < state_count; i++) y[i] = x[i] + 0.5 * h * k1[i];
    derivative_at(api, c, t + 0.5 * h, y, k2);
    for (i = 0; i < state_count; i++) y[i] = x[i] + 0.5 * h * k2[i];
    derivative_at(api, c, t + 0.5 * h, y, k3);
    for (i = 0; i < state_count; i++) y[i] = x[i] + h * k3[i];
    derivative_at(api, c, t + h, y, k4);
    for (i = 0; i < state_count; i++) y[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    check(api->set_time(c, t + h), "fmi2SetTime");
    check(api->set_states(c, y, state_count), "fmi2SetContinuousStates");
    check(api->completed_integrator_step(c, fmi2True, &enter_event, &terminate), "fmi2CompletedIntegratorStep");
    if (enter_event || terminate) fail("the FMU asked for an event or termination");
}

/* As run_steps: an input change is an event (event mode, then continuous-time mode). */
void me_run_steps(const Api *api, const Scenario *s, fmi2Component c, long first, long last, double *rows) {
    double inputs[MAX_ITEMS];
    long k;
    for (k = first; k < last; k++) {
        if (has_event(s, k) || k == first) {
            check(api->enter_event_mode(c), "fmi2EnterEventMode");
            inputs_at(s, k, inputs);
            check(api->set_real(c, s->input_vr, s->n_inputs, inputs), "fmi2SetReal (inputs)");
            event_update(api, c);
        }
        rk4_step(api, c, k * s->step, s->step);
        check(api->get_real(c, s->output_vr, s->n_outputs, rows + (k + 1) * s->n_outputs), "fmi2GetReal");
    }
}
