/* An FMI 3.0 binary's co-simulation behind the FMI 2.0 Api (host.h), for the fmi3 mode. */
#include <stdio.h>
#include <string.h>

#include "host.h"
/* The host is built by gcc or zig's clang only; clang refuses the header's two callback
 * types declared without a prototype. */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wstrict-prototypes"
#include "fmi3FunctionTypes.h"
#pragma GCC diagnostic pop

/* run() is written against the FMI 2.0 calls; these adapters give it an FMI 3.0 binary's
 * co-simulation instead, one call to one call, so the same rollback, deserialise and reset
 * replays check the fmi3 layer. FMI 3.0 takes the experiment's tolerance and start time at
 * fmi3EnterInitializationMode; fmi2SetupExperiment's adapter keeps them until then. */
static struct {
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter_initialization;
    fmi3ExitInitializationModeTYPE *exit_initialization;
    fmi3TerminateTYPE *terminate;
    fmi3ResetTYPE *reset;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetFloat64TYPE *set_float64;
    fmi3SetInt32TYPE *set_int32;
    fmi3DoStepTYPE *do_step;
    fmi3GetFMUStateTYPE *get_state;
    fmi3SetFMUStateTYPE *set_state;
    fmi3FreeFMUStateTYPE *free_state;
    fmi3SerializedFMUStateSizeTYPE *serialized_size;
    fmi3SerializeFMUStateTYPE *serialize;
    fmi3DeserializeFMUStateTYPE *deserialize;
    fmi3Boolean tolerance_defined;
    fmi3Float64 tolerance, start_time;
} fmi3;

static void fmi3_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    log_count++;
    fprintf(stderr, "[host %d %s] %s\n", (int)status, category, message);
}

static fmi2Component fmi3_adapt_instantiate(fmi2String name, fmi2Type type, fmi2String token, fmi2String resources,
                                            const fmi2CallbackFunctions *callbacks, fmi2Boolean visible,
                                            fmi2Boolean logging) {
    (void)type, (void)resources, (void)callbacks;
    return fmi3.instantiate(name, token, NULL, visible, logging, fmi3False, fmi3False, NULL, 0, NULL, fmi3_logger,
                            NULL);
}

static void fmi3_adapt_free_instance(fmi2Component c) { fmi3.free_instance(c); }

static fmi2Status fmi3_adapt_setup_experiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                                              fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    (void)c, (void)stop_defined, (void)stop;
    fmi3.tolerance_defined = tolerance_defined != fmi2False;
    fmi3.tolerance = tolerance;
    fmi3.start_time = start;
    return fmi2OK;
}

static fmi2Status fmi3_adapt_enter_initialization(fmi2Component c) {
    return (fmi2Status)fmi3.enter_initialization(c, fmi3.tolerance_defined, fmi3.tolerance, fmi3.start_time,
                                                 fmi3False, 0.0);
}

static fmi2Status fmi3_adapt_exit_initialization(fmi2Component c) { return (fmi2Status)fmi3.exit_initialization(c); }
static fmi2Status fmi3_adapt_terminate(fmi2Component c) { return (fmi2Status)fmi3.terminate(c); }
static fmi2Status fmi3_adapt_reset(fmi2Component c) { return (fmi2Status)fmi3.reset(c); }

static fmi2Status fmi3_adapt_get_real(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real values[]) {
    return (fmi2Status)fmi3.get_float64(c, vr, n, values, n);
}

static fmi2Status fmi3_adapt_set_real(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Real values[]) {
    return (fmi2Status)fmi3.set_float64(c, vr, n, values, n);
}

static fmi2Status fmi3_adapt_set_integer(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                         const fmi2Integer values[]) {
    return (fmi2Status)fmi3.set_int32(c, vr, n, values, n);
}

static fmi2Status fmi3_adapt_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior_state) {
    fmi3Boolean event = fmi3False, terminate = fmi3False, early_return = fmi3False;
    fmi3Float64 reached = t;
    fmi3Status status = fmi3.do_step(c, t, h, no_prior_state != fmi2False, &event, &terminate, &early_return,
                                     &reached);
    /* this FMU has no events and never returns early: anything else is a wrong answer */
    if (status == fmi3OK && (event || terminate || early_return || reached != t + h))
        fail("fmi3DoStep at t = %g: event %d, terminate %d, early return %d, reached %.17g", t, (int)event,
             (int)terminate, (int)early_return, reached);
    return (fmi2Status)status;
}

static fmi2Status fmi3_adapt_get_state(fmi2Component c, fmi2FMUstate *state) { return (fmi2Status)fmi3.get_state(c, state); }
static fmi2Status fmi3_adapt_set_state(fmi2Component c, fmi2FMUstate state) { return (fmi2Status)fmi3.set_state(c, state); }
static fmi2Status fmi3_adapt_free_state(fmi2Component c, fmi2FMUstate *state) {
    return (fmi2Status)fmi3.free_state(c, state);
}

static fmi2Status fmi3_adapt_serialized_size(fmi2Component c, fmi2FMUstate state, size_t *size) {
    return (fmi2Status)fmi3.serialized_size(c, state, size);
}

static fmi2Status fmi3_adapt_serialize(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    return (fmi2Status)fmi3.serialize(c, state, (fmi3Byte *)bytes, size);
}

static fmi2Status fmi3_adapt_deserialize(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    return (fmi2Status)fmi3.deserialize(c, (const fmi3Byte *)bytes, size, state);
}

#define LOAD3(field, name) (*(void **)&fmi3.field = symbol(api->library, name))

/* Loads the fmi3 co-simulation functions and points the Api's co-simulation calls at the
 * adapters; the rest of the Api stays unset (only run() uses it). */
void load_fmi3(Api *api, const char *path) {
    memset(api, 0, sizeof *api);
    api->library = library_open(path);
    LOAD3(instantiate, "fmi3InstantiateCoSimulation");
    LOAD3(free_instance, "fmi3FreeInstance");
    LOAD3(enter_initialization, "fmi3EnterInitializationMode");
    LOAD3(exit_initialization, "fmi3ExitInitializationMode");
    LOAD3(terminate, "fmi3Terminate");
    LOAD3(reset, "fmi3Reset");
    LOAD3(get_float64, "fmi3GetFloat64");
    LOAD3(set_float64, "fmi3SetFloat64");
    LOAD3(set_int32, "fmi3SetInt32");
    LOAD3(do_step, "fmi3DoStep");
    LOAD3(get_state, "fmi3GetFMUState");
    LOAD3(set_state, "fmi3SetFMUState");
    LOAD3(free_state, "fmi3FreeFMUState");
    LOAD3(serialized_size, "fmi3SerializedFMUStateSize");
    LOAD3(serialize, "fmi3SerializeFMUState");
    LOAD3(deserialize, "fmi3DeserializeFMUState");
    api->instantiate = fmi3_adapt_instantiate;
    api->free_instance = fmi3_adapt_free_instance;
    api->setup_experiment = fmi3_adapt_setup_experiment;
    api->enter_initialization = fmi3_adapt_enter_initialization;
    api->exit_initialization = fmi3_adapt_exit_initialization;
    api->terminate = fmi3_adapt_terminate;
    api->reset = fmi3_adapt_reset;
    api->get_real = fmi3_adapt_get_real;
    api->set_real = fmi3_adapt_set_real;
    api->set_integer = fmi3_adapt_set_integer;
    api->do_step = fmi3_adapt_do_step;
    api->get_state = fmi3_adapt_get_state;
    api->set_state = fmi3_adapt_set_state;
    api->free_state = fmi3_adapt_free_state;
    api->serialized_size = fmi3_adapt_serialized_size;
    api->serialize = fmi3_adapt_serialize;
    api->deserialize = fmi3_adapt_deserialize;
}
