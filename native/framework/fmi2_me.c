/* FMI 2.0 Model Exchange, once for every flexlink model, beside fmi2.c's co-simulation.
 *
 * The importer's solver integrates dx/dt = f(x, u): the model files supply the state vector
 * (model_get_states / model_set_states) and f (model_derivatives); this file enforces the
 * calling sequence and checks every argument. There are no events and no event indicators,
 * so event mode only passes through. As in co-simulation, a rejected call logs why, returns
 * fmi2Error and changes nothing.
 */
#include <math.h>
#include <stddef.h>

#include "fmu.h"

/* What the state-vector functions may read in initialisation mode: the state that
 * exitInitializationMode will start from, prepared aside from the parameters set so far
 * (comp->data still holds the defaults then). NULL after logging when they are invalid. */
static void *current_data(ModelInstance *comp) {
    if (comp->s.phase != PHASE_INITIALIZATION) return comp->data;
    return prepare_model(comp, comp->scratch) == fmi2OK ? comp->scratch : NULL;
}

/* A Model Exchange instance in one of `phases`, with a vector of N_STATES at `vector`. */
static ModelInstance *me_checked(fmi2Component c, int phases, const void *vector, size_t n, const char *what,
                                 const char *function) {
    ModelInstance *comp = checked(c, phases, function);
    if (comp == NULL) return NULL;
    if (comp->type != fmi2ModelExchange) {
        log_message(comp, fmi2Error, "%s: this instance was instantiated for co-simulation", function);
        return NULL;
    }
    if (n != N_STATES) {
        log_message(comp, fmi2Error, "%s: nx = %lu, but the model has %d continuous states", function,
                    (unsigned long)n, N_STATES);
        return NULL;
    }
    return non_null(comp, vector, what, function) ? comp : NULL;
}

static fmi2Status derivatives_of(ModelInstance *comp, void *data, double *dx, const char *function) {
    int i;
    if (model_derivatives(comp, data, dx) != fmi2OK) return fmi2Error;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(dx[i])) {
            log_message(comp, fmi2Error, "%s: the derivative of %s is not finite at t = %.17g", function,
                        model_variables[state_value[i]].name, comp->s.time);
            return fmi2Error;
        }
    return fmi2OK;
}

fmi2Status publish_derivatives(ModelInstance *comp, const char *function) {
    double dx[N_STATES + 1]; /* + 1: a model without states still has an array */
    void *data = current_data(comp);
    int i;
    if (data == NULL || derivatives_of(comp, data, dx, function) != fmi2OK) return fmi2Error;
    for (i = 0; i < N_STATES; i++) comp->s.values[state_derivative[i]] = dx[i];
    return fmi2OK;
}

/* --- modes ------------------------------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ModelInstance *comp = checked(c, PHASE_EVENT | PHASE_CONTINUOUS, "fmi2EnterEventMode");
    if (comp == NULL) return fmi2Error;
    comp->s.phase = PHASE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    ModelInstance *comp = checked(c, PHASE_EVENT, "fmi2NewDiscreteStates");
    if (comp == NULL || !non_null(comp, info, "fmi2EventInfo", "fmi2NewDiscreteStates")) return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ModelInstance *comp = checked(c, PHASE_EVENT, "fmi2EnterContinuousTimeMode");
    if (comp == NULL) return fmi2Error;
    comp->s.phase = PHASE_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ModelInstance *comp = checked(c, PHASE_CONTINUOUS, "fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (comp == NULL || !non_null(comp, enterEventMode, "enterEventMode", "fmi2CompletedIntegratorStep") ||
        !non_null(comp, terminateSimulation, "terminateSimulation", "fmi2CompletedIntegratorStep"))
        return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

/* --- time and states -------------------------------------------------------------------- */

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ModelInstance *comp = checked(c, PHASE_EVENT | PHASE_CONTINUOUS, "fmi2SetTime");
    if (comp == NULL) return fmi2Error;
    if (!isfinite(time)) {
        log_message(comp, fmi2Error, "fmi2SetTime: time %g is not finite; it stays %.17g", time, comp->s.time);
        return fmi2Error;
    }
    comp->s.time = time; /* the models are autonomous: time only labels the state */
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    ModelInstance *comp = me_checked(c, PHASE_CONTINUOUS, x, nx, "x", "fmi2SetContinuousStates");
    size_t i;
    if (comp == NULL) return fmi2Error;
    for (i = 0; i < nx; i++)
        if (!isfinite(x[i])) {
            log_message(comp, fmi2Error, "fmi2SetContinuousStates: %s = %g is not finite; the state is kept",
                        model_variables[state_value[i]].name, x[i]);
            return fmi2Error;
        }
    model_set_states(comp->data, x);
    model_publish(comp->data, comp->s.values);
    return fmi2OK;
}

#define READABLE_PHASES (PHASE_INITIALIZATION | PHASE_EVENT | PHASE_CONTINUOUS | PHASE_TERMINATED)

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    ModelInstance *comp = me_checked(c, READABLE_PHASES, x, nx, "x", "fmi2GetContinuousStates");
    void *data;
    if (comp == NULL || (data = current_data(comp)) == NULL) return fmi2Error;
    model_get_states(data, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    ModelInstance *comp = me_checked(c, READABLE_PHASES, derivatives, nx, "derivatives", "fmi2GetDerivatives");
    void *data;
    if (comp == NULL || (data = current_data(comp)) == NULL) return fmi2Error;
    return derivatives_of(comp, data, derivatives, "fmi2GetDerivatives");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    ModelInstance *comp = me_checked(c, PHASE_INSTANTIATED | READABLE_PHASES, x_nominal, nx, "x_nominal",
                                     "fmi2GetNominalsOfContinuousStates");
    size_t i;
    if (comp == NULL) return fmi2Error;
    for (i = 0; i < nx; i++) x_nominal[i] = state_nominal[i];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    ModelInstance *comp = checked(c, READABLE_PHASES, "fmi2GetEventIndicators");
    (void)eventIndicators;
    if (comp == NULL) return fmi2Error;
    if (ni != 0) {
        log_message(comp, fmi2Error, "fmi2GetEventIndicators: ni = %lu, but the model has no event indicators",
                    (unsigned long)ni);
        return fmi2Error;
    }
    return fmi2OK;
}
