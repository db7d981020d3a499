/* Embedded Dormand-Prince 5(4) with error control: flexlink.runtime.rk in C, the same
 * tableau, error norm, step-size controller and failure causes, so that the native and the
 * Python AMM take the same internal steps. */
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

typedef struct {
    double y[DOPRI_MAX_STATES];     /* solution at the end of the span */
    double f_end[DOPRI_MAX_STATES]; /* f(y) there: the first stage of a following call */
    double next_step;               /* step size to try next: the integrator's memory */
    double t_failed;                /* on failure: how far into the span it got */
    double h_failed;                /* on failure: the step size it tried last */
} DopriResult;

/* Integrates y' = f(y) over [0, span] from y0, landing exactly on span. h_start is the
 * memory of the previous call (0 for none); f0 is f(y0) when the caller knows it, or NULL. */
DopriStatus dopri_integrate(DopriRhs f, const void *context, int n, const double *y0, const double *f0,
                            double span, double h_start, const DopriSettings *settings, DopriResult *result);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
