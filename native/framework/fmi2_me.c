/* FMI 2.0 Model Exchange's own functions, each a call of core.h (fmi2.c has the ones it
 * shares with co-simulation). The importer's solver integrates dx/dt = f(x, u); there are
 * no events and no event indicators, so event mode only passes through. */
#include "fmi2Functions.h"
#include "core.h"

#define STATUS(call) ((fmi2Status)(call))

fmi2Status fmi2EnterEventMode(fmi2Component c) { return STATUS(core_enter_event_mode(c, "fmi2EnterEventMode")); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    ModelInstance *comp = core_checked(c, OP_UPDATE_DISCRETE_STATES, "fmi2NewDiscreteStates");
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
    return STATUS(core_enter_continuous_time_mode(c, "fmi2EnterContinuousTimeMode"));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ModelInstance *comp = core_checked(c, OP_COMPLETED_INTEGRATOR_STEP, "fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (comp == NULL || !non_null(comp, enterEventMode, "enterEventMode", "fmi2CompletedIntegratorStep") ||
        !non_null(comp, terminateSimulation, "terminateSimulation", "fmi2CompletedIntegratorStep"))
        return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { return STATUS(core_set_time(c, time, "fmi2SetTime")); }

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return STATUS(core_set_continuous_states(c, x, nx, "fmi2SetContinuousStates"));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return STATUS(core_get_continuous_states(c, x, nx, "fmi2GetContinuousStates"));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return STATUS(core_get_derivatives(c, derivatives, nx, "fmi2GetDerivatives"));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return STATUS(core_get_nominals(c, x_nominal, nx, "fmi2GetNominalsOfContinuousStates"));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    return STATUS(core_get_event_indicators(c, ni, "fmi2GetEventIndicators"));
}
