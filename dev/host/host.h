/* A minimal FMI 2.0 host, co-simulation and Model Exchange, that also drives FMI 3.0
 * co-simulation: proof that the native FMUs serve tools without Python, and the harness of
 * their C-level tests and benchmark.
 *
 *   host SCENARIO run     steps the scenario, prints time and outputs as CSV, then checks
 *                         that a rollback (get/set FMU state), a serialised state and a reset
 *                         replay the same outputs bit for bit
 *   host SCENARIO misuse  calls the FMU wrongly in every way FMI lets it check and prints
 *                         one line per case: name, status, log messages received
 *   host SCENARIO bench   prints the median cost of a doStep and of a full cycle
 *                         (set inputs, doStep, get outputs) in nanoseconds
 *   host SCENARIO me      as run, but as Model Exchange: classic RK4 at the fixed step,
 *                         inputs held over each step and changed in event mode
 *   host SCENARIO me_misuse  the Model Exchange calls made wrongly, reported as by misuse
 *   host SCENARIO me_bench   prints the median cost of one fmi2GetDerivatives in nanoseconds
 *   host SCENARIO fmi3    as run, through an FMI 3.0 binary's fmi3 functions (co-simulation)
 *
 * SCENARIO is a text file of lines `key values...`:
 *   library PATH.so | guid GUID | resources URI | step H | steps N | tolerance TOL
 *   states NX         the number of continuous states (Model Exchange)
 *   param VR VALUE    set before initialisation
 *   iparam VR VALUE   an Integer parameter, set before initialisation
 *   output VR         recorded after every step
 *   input VR          an input; `at K VR VALUE` sets it from step K on (default 0)
 *   invalid VR VALUE  (misuse) a non-physical parameter value
 *   fixed VR          (misuse) a fixed parameter
 *   foreign PATH.so GUID  (misuse) another model, whose state must be refused
 *
 * Files: host.c (main, the run with its replays, co-simulation stepping), host_load.c
 * (loading a binary's FMI 2.0 functions), host_fmi3.c (an FMI 3.0 binary behind the same
 * Api), host_scenario.c (the scenario file), host_me.c (Model Exchange: RK4 and events),
 * host_misuse.c and host_bench.c (the misuse and bench modes).
 */
#ifndef FLEXLINK_HOST_H
#define FLEXLINK_HOST_H

#include <stddef.h>

#include "fmi2Functions.h"

#define MAX_ITEMS 64
#define MAX_STATES 64

typedef struct {
    void *library;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2SetIntegerTYPE *set_integer;
    fmi2DoStepTYPE *do_step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *serialized_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    /* Model Exchange */
    fmi2EnterEventModeTYPE *enter_event_mode;
    fmi2NewDiscreteStatesTYPE *new_discrete_states;
    fmi2EnterContinuousTimeModeTYPE *enter_continuous_time_mode;
    fmi2CompletedIntegratorStepTYPE *completed_integrator_step;
    fmi2SetTimeTYPE *set_time;
    fmi2SetContinuousStatesTYPE *set_states;
    fmi2GetContinuousStatesTYPE *get_states;
    fmi2GetDerivativesTYPE *get_derivatives;
    fmi2GetNominalsOfContinuousStatesTYPE *get_nominals;
    fmi2GetEventIndicatorsTYPE *get_event_indicators;
} Api;

typedef struct {
    char library[1024], guid[128], resources[1024], foreign_library[1024], foreign_guid[128];
    double step, tolerance;
    long steps, states;
    size_t n_params, n_iparams, n_outputs, n_inputs, n_events, n_invalid, n_fixed;
    fmi2ValueReference param_vr[MAX_ITEMS], iparam_vr[MAX_ITEMS], output_vr[MAX_ITEMS], input_vr[MAX_ITEMS];
    double param_value[MAX_ITEMS];
    fmi2Integer iparam_value[MAX_ITEMS];
    long event_step[MAX_ITEMS];
    fmi2ValueReference event_vr[MAX_ITEMS];
    double event_value[MAX_ITEMS];
    fmi2ValueReference invalid_vr[MAX_ITEMS], fixed_vr[MAX_ITEMS];
    double invalid_value[MAX_ITEMS];
} Scenario;

/* How the host drives one interface: a co-simulation FMU steps itself; a Model Exchange FMU
 * is integrated here (RK4). */
typedef struct {
    fmi2Component (*instantiate)(const Api *api, const Scenario *s);
    void (*initialise)(const Api *api, const Scenario *s, fmi2Component c);
    void (*run_steps)(const Api *api, const Scenario *s, fmi2Component c, long first, long last, double *rows);
} Driver;

/* host.c */
extern int log_count; /* messages the FMU logged so far */
extern const fmi2CallbackFunctions CALLBACKS;
extern const fmi2CallbackFunctions SILENT_CALLBACKS;
void fail(const char *format, ...);
void check(fmi2Status status, const char *what);
fmi2Component instantiate(const Api *api, const Scenario *s);
void initialise(const Api *api, const Scenario *s, fmi2Component c);
extern const Driver CO_SIMULATION, MODEL_EXCHANGE;
int run(const Api *api, const Scenario *s, const Driver *driver);

/* host_load.c: a binary's fmi2 functions (the Model Exchange ones only on request: a
 * co-simulation-only FMU lacks them), and the portable dlopen/dlsym/dlclose */
void load(Api *api, const char *path);
void load_model_exchange(Api *api);
void *library_open(const char *path);
void *symbol(void *library, const char *name);
void library_close(void *library);

/* host_fmi3.c */
void load_fmi3(Api *api, const char *path);

/* host_scenario.c */
void read_scenario(Scenario *s, const char *path);
void inputs_at(const Scenario *s, long k, double *values);
int has_event(const Scenario *s, long k);

/* host_me.c */
extern size_t state_count;
fmi2Component me_instantiate(const Api *api, const Scenario *s);
void event_update(const Api *api, fmi2Component c);
void me_initialise(const Api *api, const Scenario *s, fmi2Component c);
void me_run_steps(const Api *api, const Scenario *s, fmi2Component c, long first, long last, double *rows);

/* host_misuse.c */
int misuse(const Api *api, const Scenario *s);
int me_misuse(const Api *api, const Scenario *s);

/* host_bench.c */
int bench(const Api *api, const Scenario *s);
int me_bench(const Api *api, const Scenario *s);

#endif
