/* The misuse modes: every wrong call FMI lets the FMU check, one line per case (host.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host.h"

/* One line per case: its name, the status the FMU returned and how many messages it logged. */
static void report(const char *name, fmi2Status status, int logs_before) {
    printf("%s %d %d\n", name, (int)status, log_count - logs_before);
}

#define CASE(name, call)                       \
    do {                                       \
        int before_ = log_count;               \
        report(name, (call), before_);         \
    } while (0)

static void misuse_before_initialisation(const Api *api, const Scenario *s, fmi2Component c) {
    fmi2ValueReference unknown = 999999;
    double value = 0.0;
    CASE("do_step_before_initialisation", api->do_step(c, 0.0, s->step, fmi2True));
    CASE("exit_initialisation_before_enter", api->exit_initialization(c));
    check(api->setup_experiment(c, s->tolerance > 0, s->tolerance, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
    check(api->enter_initialization(c), "fmi2EnterInitializationMode");
    CASE("setup_experiment_in_initialisation", api->setup_experiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CASE("get_unknown_vr", api->get_real(c, &unknown, 1, &value));
    CASE("set_unknown_vr", api->set_real(c, &unknown, 1, &value));
}

static void misuse_parameters(const Api *api, const Scenario *s, fmi2Component c) {
    size_t i;
    char name[64];
    for (i = 0; i < s->n_invalid; i++) {
        snprintf(name, sizeof name, "invalid_parameter_%u", (unsigned)s->invalid_vr[i]);
        check(api->set_real(c, &s->invalid_vr[i], 1, &s->invalid_value[i]), "fmi2SetReal (invalid parameter)");
        CASE(name, api->exit_initialization(c));
        /* put the start value back: a corrected parameter must then be accepted */
        check(api->reset(c), "fmi2Reset");
        check(api->setup_experiment(c, s->tolerance > 0, s->tolerance, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
        check(api->enter_initialization(c), "fmi2EnterInitializationMode");
    }
    check(api->set_real(c, s->param_vr, s->n_params, s->param_value), "fmi2SetReal (parameters)");
    CASE("exit_initialisation_after_correction", api->exit_initialization(c));
}

static void misuse_inputs_and_steps(const Api *api, const Scenario *s, fmi2Component c) {
    double nan = NAN, inf = INFINITY, kept = 0.0, value = 1.0;
    fmi2Integer integer = 0;
    fmi2Boolean boolean = fmi2False;
    CASE("set_nan_input", api->set_real(c, s->input_vr, 1, &nan));
    CASE("set_inf_input", api->set_real(c, s->input_vr, 1, &inf));
    check(api->get_real(c, s->input_vr, 1, &kept), "fmi2GetReal");
    printf("input_after_rejections %.17g\n", kept);
    CASE("set_fixed_parameter_after_initialisation", api->set_real(c, s->fixed_vr, 1, &value));
    CASE("set_output", api->set_real(c, s->output_vr, 1, &value));
    CASE("get_integer_of_real", api->get_integer(c, s->output_vr, 1, &integer));
    CASE("set_boolean", api->set_boolean(c, s->input_vr, 1, &boolean));
    CASE("zero_step", api->do_step(c, 0.0, 0.0, fmi2True));
    CASE("negative_step", api->do_step(c, 0.0, -s->step, fmi2True));
    CASE("nan_step", api->do_step(c, 0.0, nan, fmi2True));
    CASE("time_mismatch", api->do_step(c, 1.0, s->step, fmi2True));
    CASE("null_instance", api->do_step(NULL, 0.0, s->step, fmi2True));
    CASE("null_vr", api->get_real(c, NULL, 1, &value));
    CASE("null_value", api->get_real(c, s->output_vr, 1, NULL));
    CASE("null_state_pointer", api->get_state(c, NULL));
    CASE("set_null_state", api->set_state(c, NULL));
}

static void misuse_states(const Api *api, const Scenario *s, fmi2Component c) {
    fmi2FMUstate state = NULL, restored = NULL, foreign_state = NULL;
    fmi2Byte *bytes, *foreign_bytes;
    size_t size, foreign_size;
    Api foreign;
    fmi2Component other;
    Scenario other_scenario = *s;
    check(api->get_state(c, &state), "fmi2GetFMUstate");
    check(api->serialized_size(c, state, &size), "fmi2SerializedFMUstateSize");
    bytes = malloc(size);
    if (bytes == NULL) fail("out of memory");
    check(api->serialize(c, state, bytes, size), "fmi2SerializeFMUstate");
    CASE("serialize_into_null", api->serialize(c, state, NULL, size));
    CASE("serialize_into_short_buffer", api->serialize(c, state, bytes, size - 1));
    CASE("deserialize_truncated", api->deserialize(c, bytes, size - 8, &restored));
    CASE("deserialize_header_only", api->deserialize(c, bytes, 16, &restored));
    load(&foreign, s->foreign_library);
    strcpy(other_scenario.guid, s->foreign_guid);
    other = instantiate(&foreign, &other_scenario);
    check(foreign.get_state(other, &foreign_state), "fmi2GetFMUstate (foreign)");
    check(foreign.serialized_size(other, foreign_state, &foreign_size), "fmi2SerializedFMUstateSize (foreign)");
    foreign_bytes = malloc(foreign_size);
    if (foreign_bytes == NULL) fail("out of memory");
    check(foreign.serialize(other, foreign_state, foreign_bytes, foreign_size), "fmi2SerializeFMUstate (foreign)");
    CASE("deserialize_foreign", api->deserialize(c, foreign_bytes, foreign_size, &restored));
    CASE("set_foreign_state", api->set_state(c, foreign_state));
    printf("restored_is_null %d\n", restored == NULL);
    check(foreign.free_state(other, &foreign_state), "fmi2FreeFMUstate (foreign)");
    foreign.free_instance(other);
    library_close(foreign.library);
    free(foreign_bytes);
    /* after every refusal the instance still restores its own state and steps */
    CASE("deserialize_own", api->deserialize(c, bytes, size, &restored));
    CASE("set_own_state", api->set_state(c, restored));
    CASE("step_after_misuse", api->do_step(c, 0.0, s->step, fmi2True));
    check(api->free_state(c, &state), "fmi2FreeFMUstate");
    check(api->free_state(c, &restored), "fmi2FreeFMUstate");
    free(bytes);
}

int misuse(const Api *api, const Scenario *s) {
    fmi2Component c;
    int before = log_count;
    report("instantiate_null_callbacks",
           api->instantiate("host", fmi2CoSimulation, s->guid, NULL, NULL, fmi2False, fmi2False) == NULL
               ? fmi2Error : fmi2OK, before);
    before = log_count;
    report("instantiate_wrong_guid",
           api->instantiate("host", fmi2CoSimulation, "{wrong}", NULL, &CALLBACKS, fmi2False, fmi2False) == NULL
               ? fmi2Error : fmi2OK, before);
    before = log_count;
    report("instantiate_unknown_type",
           api->instantiate("host", (fmi2Type)7, s->guid, NULL, &CALLBACKS, fmi2False, fmi2False) == NULL
               ? fmi2Error : fmi2OK, before);
    c = api->instantiate("host", fmi2CoSimulation, s->guid, NULL, &SILENT_CALLBACKS, fmi2False, fmi2True);
    if (c == NULL) fail("fmi2Instantiate without a logger failed");
    CASE("do_step_without_logger", api->do_step(c, 0.0, s->step, fmi2True));
    api->free_instance(c);
    c = instantiate(api, s);
    misuse_before_initialisation(api, s, c);
    misuse_parameters(api, s, c);
    misuse_inputs_and_steps(api, s, c);
    misuse_states(api, s, c);
    api->free_instance(c);
    return 0;
}

/* Whether the continuous states equal `x` (a rejected call must keep them). */
static int states_are(const Api *api, fmi2Component c, const double *x) {
    double now[MAX_STATES];
    check(api->get_states(c, now, state_count), "fmi2GetContinuousStates");
    return memcmp(now, x, state_count * sizeof(double)) == 0;
}

int me_misuse(const Api *api, const Scenario *s) {
    fmi2Component c = me_instantiate(api, s), cs;
    double x[MAX_STATES] = {0}, bad[MAX_STATES], dx[MAX_STATES], z[1];
    fmi2Boolean enter_event, terminate;
    fmi2EventInfo info;
    CASE("me_set_states_before_initialisation", api->set_states(c, x, 1));
    CASE("me_set_time_before_initialisation", api->set_time(c, 0.0));
    me_initialise(api, s, c);
    check(api->get_states(c, x, state_count), "fmi2GetContinuousStates");
    memcpy(bad, x, sizeof x);
    bad[state_count - 1] = NAN;
    CASE("me_set_nan_state", api->set_states(c, bad, state_count));
    CASE("me_set_states_wrong_nx", api->set_states(c, x, state_count + 1));
    CASE("me_get_derivatives_wrong_nx", api->get_derivatives(c, dx, state_count - 1));
    CASE("me_get_derivatives_null", api->get_derivatives(c, NULL, state_count));
    CASE("me_set_nan_time", api->set_time(c, NAN));
    CASE("me_event_indicators", api->get_event_indicators(c, z, 1));
    CASE("me_do_step", api->do_step(c, 0.0, s->step, fmi2True));
    CASE("me_new_discrete_states_in_continuous_time", api->new_discrete_states(c, &info));
    printf("me_states_kept %d\n", states_are(api, c, x));
    check(api->enter_event_mode(c), "fmi2EnterEventMode");
    CASE("me_set_states_in_event_mode", api->set_states(c, x, state_count));
    CASE("me_completed_step_in_event_mode", api->completed_integrator_step(c, fmi2True, &enter_event, &terminate));
    event_update(api, c);
    CASE("me_get_derivatives", api->get_derivatives(c, dx, state_count));
    api->free_instance(c);
    cs = instantiate(api, s);
    initialise(api, s, cs);
    CASE("me_get_states_of_cosimulation", api->get_states(cs, x, state_count));
    api->free_instance(cs);
    return 0;
}
