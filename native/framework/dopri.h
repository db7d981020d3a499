/* Embedded Dormand-Prince 5(4) with error control: flexlink.runtime.rk in C, the same
 * tableau, error norm, step-size controller and failure causes, so that the native and the
 * Python AMM take the same internal steps. A trial whose stage f cannot evaluate (f returns
 * 0) or that gives non-finite values is a rejected step, retried ten times smaller; the
 * integration fails only when the step size falls below its minimum. */
#ifndef FLEXLINK_DOPRI_H
#define FLEXLINK_DOPRI_H

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

#define DOPRI_MAX_STATES 16

/* y' = f(y): writes dy and returns 1, or returns 0 when f cannot be evaluated at y. */
typedef int (*DopriRhs)(const void *context, const double *y, double *dy);

typedef enum { DOPRI_OK, DOPRI_STEP_UNDERFLOW, DOPRI_TOO_MANY_STEPS, DOPRI_RHS_FAILED } DopriStatus;

typedef struct {
    double rtol;
    double atol;  /* the same for every component */
    double h_min;
    long max_steps; /* accepted plus rejected */
} DopriSettings;

/* Why the last failed trial was rejected. */
typedef enum { DOPRI_TRIAL_OK, DOPRI_TRIAL_RHS_FAILED, DOPRI_TRIAL_NOT_FINITE } DopriTrial;

typedef struct {
    double y[DOPRI_MAX_STATES];     /* solution at the end of the span; on failure the last
                                       accepted state */
    double f_end[DOPRI_MAX_STATES]; /* f(y) there: the first stage of a following call */
    double next_step;               /* step size to try next: the integrator's memory */
    double t_failed;                /* on failure: how far into the span it got */
    double h_failed;                /* on failure: the step size it tried last */
    long failed_trials;             /* trials rejected because f failed or was not finite */
    DopriTrial last_failure;        /* the cause of the last of them */
} DopriResult;

/* Integrates y' = f(y) over [0, span] from y0, landing exactly on span. h_start is the
 * memory of the previous call (0 for none; it and the first guess are never used below
 * h_min); f0 is f(y0) when the
 * caller knows it, or NULL. DOPRI_RHS_FAILED: f fails at y0 itself. */
DopriStatus dopri_integrate(DopriRhs f, const void *context, int n, const double *y0, const double *f0,
                            double span, double h_start, const DopriSettings *settings, DopriResult *result);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
