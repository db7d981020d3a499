/* The framework shared by every flexlink native FMU: the instance, the variable table and
 * the few functions each model file implements.
 *
 * fmi2.c implements the FMI 2.0 co-simulation API once, for every model: the calling
 * sequence, get/set by value reference, the FMU state and logging; fmi2_me.c adds FMI 2.0
 * Model Exchange and fmi3.c FMI 3.0 (both interfaces) over the same instance. A model file
 * (models/<model>.c) only checks its parameters, prepares its numerics, steps, and maps its
 * data to the Model Exchange state vector and its derivative.
 */
#ifndef FLEXLINK_FMU_H
#define FLEXLINK_FMU_H

#include <stddef.h>

#include "fmi2Functions.h"

/* Only the fmi2 functions (declared with FMI2_Export) leave the shared library: two
 * flexlink FMUs loaded into one process with RTLD_GLOBAL must not bind each other's
 * model_step. The pragma keeps that true whatever flags a user compiles the sources with. */
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

#include "interface.h" /* generated from flexlink.runtime.interface: N_VARIABLES, IDX_* */

typedef enum { TYPE_REAL, TYPE_INTEGER } VariableType;
typedef enum { CAUSALITY_PARAMETER, CAUSALITY_INPUT, CAUSALITY_OUTPUT, CAUSALITY_LOCAL } Causality;
typedef enum {
    VARIABILITY_FIXED, VARIABILITY_TUNABLE, VARIABILITY_CONTINUOUS, VARIABILITY_DISCRETE
} Variability;

typedef struct {
    fmi2ValueReference vr;
    const char *name;
    VariableType type;
    Causality causality;
    Variability variability;
    double start;
} VariableInfo;

/* Sorted by value reference (the generator guarantees it); values[] uses the same order. */
extern const VariableInfo model_variables[N_VARIABLES];

/* A parameter's valid range (flexlink.runtime.interface.Bounds): finite, whole if
 * `integer`, within [low, high] with the ends excluded where open. `requirement` is the
 * message's reason, the same words as the Python models use. */
typedef struct {
    int idx;
    double low, high;
    int low_open, high_open, integer;
    const char *requirement;
} ParameterRule;

extern const ParameterRule parameter_rules[N_PARAMETERS];

/* The continuous state in the interface's order (the AMM lists its largest state), each
 * state's start parameter, and the inputs: indices into model_variables. */
extern const int state_value[N_STATES];
extern const int state_start[N_STATES];
extern const int input_index[N_INPUTS];
/* Model Exchange: the variable holding each state's derivative, and its nominal magnitude. */
extern const int state_derivative[N_STATES];
extern const double state_nominal[N_STATES];

/* STEPPING is co-simulation after initialisation; Model Exchange has EVENT and CONTINUOUS
 * (FMI's Event Mode and Continuous-Time Mode) instead. */
typedef enum {
    PHASE_INSTANTIATED = 1, PHASE_INITIALIZATION = 2, PHASE_STEPPING = 4, PHASE_TERMINATED = 8,
    PHASE_EVENT = 16, PHASE_CONTINUOUS = 32
} Phase;

#define INITIALIZED_PHASES (PHASE_STEPPING | PHASE_EVENT | PHASE_CONTINUOUS)
#define ALL_PHASES (PHASE_INSTANTIATED | PHASE_INITIALIZATION | PHASE_TERMINATED | INITIALIZED_PHASES)
#define SETTABLE_PHASES (PHASE_INSTANTIATED | PHASE_INITIALIZATION | INITIALIZED_PHASES)

/* Everything besides the model data that an FMU state restores (state.c writes it field by
 * field, never as a struct). */
typedef struct {
    Phase phase;
    double time;
    double tolerance; /* 0 when the master defined none */
    double values[N_VARIABLES];
} CommonState;

typedef struct {
    char *name;
    fmi2Type type; /* the interface it was instantiated for */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    fmi2Boolean debug_logging;
    CommonState s;
    /* the parameters and tolerance `data` was built from: restoring a state with the same
     * ones copies `data` instead of rebuilding it (the AMM's modes take ~0.6 ms) */
    CommonState built_from;
    void *data;    /* the model's data (model_data_size bytes, no pointers inside) */
    void *scratch; /* same size: initialisation is prepared here and swapped in on success */
} ModelInstance;

/* Logs through the FMI logger callback; error messages are always logged. */
void log_message(const ModelInstance *comp, fmi2Status status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* The instance behind a handle if `function` may be called in its phase, else NULL after
 * logging why not. */
ModelInstance *checked(fmi2Component c, int phases, const char *function);

/* 1 when `pointer` is not NULL, else logs that `what` is NULL and returns 0. */
int non_null(const ModelInstance *comp, const void *pointer, const char *what, const char *function);

/* fmi2_me.c: writes the accelerations (the derivatives that are no state, IS_ACCELERATION)
 * of the current state and inputs into comp->s.values. */
fmi2Status publish_derivatives(ModelInstance *comp, const char *function);

/* The shortest of %.15g, %.16g and %.17g that reads back as `value` (what
 * flexlink.runtime.errors.number_text prints): both variants word a number alike. */
#define NUMBER_TEXT_SIZE 32
const char *number_text(double value, char buffer[NUMBER_TEXT_SIZE]);

/* Logs "parameter <name> = <value> is invalid: <reason>" (the Python models' message) and
 * returns 0. The framework checks every parameter's rule before model_initialize; a model
 * file calls this only for what no single rule says. */
int reject_parameter(const ModelInstance *comp, int idx, const char *reason);

/* Why `value` breaks the rule of the parameter model_variables[idx], or NULL. */
const char *parameter_problem(int idx, double value);

/* Whether a stored value is a whole number inside fmi2Integer's 32-bit range. */
int integer_value(double value);

/* The parameters' rules, then model_initialize and the initial outputs: the model data
 * from comp->s.values, or fmi2Error with a message naming the parameter. */
fmi2Status prepare_model(const ModelInstance *comp, void *data);

/* --- implemented by each model file --------------------------------------------------- */

extern const size_t model_data_size;

/* Why parameters that each pass their rule still give no usable model, in the words of
 * flexlink.runtime.errors; the framework names the parameter whose default alone makes
 * the model usable, and refuses a non-finite initial output itself. */
#define NOT_FINITE "gives derived matrices or frequencies that are not finite"
#define SINGULAR_INERTIA "gives an inertia matrix B0 that is singular in double precision"
#define SMALLEST_PIVOT 1e-12 /* B0 is singular when a squared Cholesky pivot is below this
                              * fraction of its largest diagonal entry */

/* Prepares `data` (initial state, matrices) from the parameters in comp->s.values, which
 * already satisfy their rules. Returns fmi2Error either with *unusable set to one of the
 * reasons above, or, for a fault it has logged itself, with *unusable left NULL. */
fmi2Status model_initialize(const ModelInstance *comp, void *data, const char **unusable);

/* Writes the outputs and locals of the state held in `data` into `values`. */
void model_publish(const void *data, double *values);

/* The model's independent state inside an FMU state (state.c): the continuous state and
 * the integrator's memory, MODEL_STATE_MAX doubles at most. Everything else in `data` is
 * derived from the parameters and rebuilt on reading. */
#define MODEL_STATE_MAX 32
#define MODEL_FIELD_SIZE 48
extern const size_t model_state_capacity; /* the most entries model_save writes */
size_t model_state_length(const void *data);
void model_save(const void *data, double *state);

/* Takes `model_state_length(data)` saved entries into `data`, just prepared from the
 * saved parameters. Returns NULL, or the reason the entry *entry is refused. */
const char *model_load(void *data, const double *state, size_t *entry);

/* The name of entry `entry` of the model state, for messages. */
void model_state_name(const void *data, size_t entry, char field[MODEL_FIELD_SIZE]);

/* Advances comp->data by h with the inputs held. On failure it logs, returns fmi2Error and
 * leaves comp->data as it was. */
fmi2Status model_step(ModelInstance *comp, double h);

/* Model Exchange: the state held in `data` as the vector of state_value, and back. A model
 * whose vector has slots it does not use (the AMM's absent modes) reads them as zero and
 * ignores what is written there. */
void model_get_states(const void *data, double *x);
void model_set_states(void *data, const double *x);

/* dx/dt of the state in `data` with the inputs in comp->s.values; on failure it logs and
 * returns fmi2Error. */
fmi2Status model_derivatives(const ModelInstance *comp, const void *data, double *dx);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
