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

/* One entry of the Model Exchange state vector: indices into model_variables. */
typedef struct {
    int state;
    int derivative;
    double nominal;
} StateInfo;

extern const StateInfo model_states[N_STATES];

/* STEPPING is co-simulation after initialisation; Model Exchange has EVENT and CONTINUOUS
 * (FMI's Event Mode and Continuous-Time Mode) instead. */
typedef enum {
    PHASE_INSTANTIATED = 1, PHASE_INITIALIZATION = 2, PHASE_STEPPING = 4, PHASE_TERMINATED = 8,
    PHASE_EVENT = 16, PHASE_CONTINUOUS = 32
} Phase;

#define INITIALIZED_PHASES (PHASE_STEPPING | PHASE_EVENT | PHASE_CONTINUOUS)
#define ALL_PHASES (PHASE_INSTANTIATED | PHASE_INITIALIZATION | PHASE_TERMINATED | INITIALIZED_PHASES)
#define SETTABLE_PHASES (PHASE_INSTANTIATED | PHASE_INITIALIZATION | INITIALIZED_PHASES)

/* Everything besides the model data that an FMU state must restore: plain old data. */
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

/* Parameter checks at exitInitializationMode, with the messages of flexlink.runtime.errors.
 * Each returns 1 when the parameter values[idx] is acceptable, else logs and returns 0. */
int require_finite(const ModelInstance *comp, int idx);
int require_positive(const ModelInstance *comp, int idx);
int require_non_negative(const ModelInstance *comp, int idx);
int require_efficiency(const ModelInstance *comp, int idx);
int reject_parameter(const ModelInstance *comp, int idx, const char *reason);

/* --- implemented by each model file --------------------------------------------------- */

extern const size_t model_data_size;

/* Checks the parameters in comp->s.values and prepares `data` (initial state, matrices).
 * Returns fmi2Error with a log message when a parameter makes no physical sense. */
fmi2Status model_initialize(const ModelInstance *comp, void *data);

/* Writes the outputs and locals of the state held in `data` into `values`. */
void model_publish(const void *data, double *values);

/* Advances comp->data by h with the inputs held. On failure it logs, returns fmi2Error and
 * leaves comp->data as it was. */
fmi2Status model_step(ModelInstance *comp, double h);

/* Model Exchange: the state held in `data` as the vector of model_states, and back. A model
 * whose vector has slots it does not use (the AMM's absent modes) reads them as zero and
 * ignores what is written there. */
void model_get_states(const void *data, double *x);
void model_set_states(void *data, const double *x);

/* dx/dt of the state in `data` with the inputs in comp->s.values; on failure it logs and
 * returns fmi2Error. `data` is non-const only for the model's scratch use. */
fmi2Status model_derivatives(const ModelInstance *comp, void *data, double *dx);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
