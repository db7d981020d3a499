/* The version-neutral core under the FMI adapters (fmi2.c, fmi2_me.c, fmi3.c): every
 * function of an FMI standard is one call here, with its own name for the messages.
 *
 * Every call checks its instance, the calling sequence (one table, core.c's RULES, for both
 * standards), its pointers and its arguments; a rejected call logs why, returns
 * STATUS_ERROR and changes nothing, so the master may go on (FMI would allow the FMU to
 * refuse; refusing helps no one). A step whose numerics fail, or that would give a
 * non-finite value or time, returns STATUS_ERROR too and keeps the state at the start of
 * the step, so the master can restore a saved state or retry with a smaller step.
 */
#ifndef FLEXLINK_CORE_H
#define FLEXLINK_CORE_H

#include "fmu.h"

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

/* What may be called when: each maps to a row of core.c's RULES. */
typedef enum {
    OP_ANY,             /* debug logging, reset, FMU states, counts, status, what is not offered */
    OP_SETUP,           /* FMI 2.0 fmi2SetupExperiment; FMI 3.0 does it in EnterInitializationMode */
    OP_ENTER_INITIALIZATION,
    OP_EXIT_INITIALIZATION,
    OP_TERMINATE,
    OP_GET,
    OP_SET,
    OP_DO_STEP,
    OP_ENTER_EVENT_MODE,
    OP_UPDATE_DISCRETE_STATES,
    OP_ENTER_CONTINUOUS_TIME_MODE,
    OP_COMPLETED_INTEGRATOR_STEP,
    OP_SET_TIME,
    OP_SET_CONTINUOUS_STATES,
    OP_GET_CONTINUOUS_STATES, /* also the derivatives and the event indicators */
    OP_GET_NOMINALS,
    OP_COUNT
} Operation;

/* The instance behind a handle if `function` (an `op`) may be called now, else NULL after
 * logging why not. */
ModelInstance *core_checked(void *instance, Operation op, const char *function);

/* --- lifecycle ------------------------------------------------------------------------ */

/* A new instance, or NULL after logging why not (through `sink`, when there is one). */
ModelInstance *core_instantiate(const char *name, Standard standard, Interface interface, const char *token,
                                int logging_on, LogSink sink, Callback logger, void *environment,
                                const char *function);
void core_free(void *instance);
Status core_set_debug_logging(void *instance, int logging_on, size_t n, const char *const categories[],
                              const char *function);
Status core_setup(void *instance, int tolerance_defined, double tolerance, double start_time, const char *function);
Status core_enter_initialization(void *instance, const char *function);
Status core_exit_initialization(void *instance, const char *function);
Status core_terminate(void *instance, const char *function);
Status core_reset(void *instance, const char *function);

/* Logs that `function` is not offered, and why; STATUS_ERROR. */
Status core_not_offered(void *instance, const char *function, const char *why);

/* --- variables ------------------------------------------------------------------------ */

Status core_get_real(void *instance, const ValueReference vr[], size_t n, double values[], const char *function);
Status core_get_integer(void *instance, const ValueReference vr[], size_t n, int values[], const char *function);
Status core_set_real(void *instance, const ValueReference vr[], size_t n, const double values[],
                     const char *function);
Status core_set_integer(void *instance, const ValueReference vr[], size_t n, const int values[],
                        const char *function);
/* A getter or setter of a type no model has: OK for no value reference, else refused. */
Status core_no_such_type(void *instance, Operation op, const ValueReference vr[], size_t n, const char *function);

/* --- co-simulation -------------------------------------------------------------------- */

Status core_do_step(void *instance, double current_time, double step, const char *function);

/* --- Model Exchange ------------------------------------------------------------------- */

Status core_enter_event_mode(void *instance, const char *function);
Status core_enter_continuous_time_mode(void *instance, const char *function);
Status core_set_time(void *instance, double time, const char *function);
Status core_set_continuous_states(void *instance, const double x[], size_t n, const char *function);
Status core_get_continuous_states(void *instance, double x[], size_t n, const char *function);
Status core_get_derivatives(void *instance, double dx[], size_t n, const char *function);
Status core_get_nominals(void *instance, double nominals[], size_t n, const char *function);
Status core_get_event_indicators(void *instance, size_t n, const char *function);

/* --- FMU states (in memory: the serialised bytes, state.c) ---------------------------- */

Status core_get_fmu_state(void *instance, void **state, const char *function);
Status core_set_fmu_state(void *instance, const void *state, const char *function);
Status core_free_fmu_state(void *instance, void **state, const char *function);
Status core_serialized_size(void *instance, const void *state, size_t *size, const char *function);
Status core_serialize(void *instance, const void *state, unsigned char bytes[], size_t size, const char *function);
Status core_deserialize(void *instance, const unsigned char bytes[], size_t size, void **state,
                        const char *function);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
