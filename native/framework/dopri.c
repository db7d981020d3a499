#include <math.h>
#include <string.h>

#include "dopri.h"

/* Butcher tableau of DOPRI5 (Dormand and Prince 1980). */
static const double A[6][5] = {
    {0, 0, 0, 0, 0},
    {1.0 / 5, 0, 0, 0, 0},
    {3.0 / 40, 9.0 / 40, 0, 0, 0},
    {44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
};
static const double B5[6] = {35.0 / 384, 0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84};
/* error weights b5 - b4, including the FSAL stage k7 = f(y_new) */
static const double E[7] = {71.0 / 57600, 0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
                            -1.0 / 40};

#define SAFETY 0.9
#define FACTOR_MIN 0.2
#define FACTOR_MAX 5.0
#define ORDER_EXPONENT (-1.0 / 5.0)
#define FAILED_TRIAL_FACTOR 0.1

typedef struct {
    DopriRhs f;
    const void *context;
    int n;
} System;

/* One step of size h from (y, k[0] = f(y)): y_new, k[6] = f(y_new) and the error estimate. */
static int dopri_step(const System *s, const double *y, double k[7][DOPRI_MAX_STATES], double h, double *y_new,
                      double *error) {
    double stage_y[DOPRI_MAX_STATES];
    int stage, j, i;
    for (stage = 1; stage < 6; stage++) {
        for (i = 0; i < s->n; i++) {
            double sum = 0.0;
            for (j = 0; j < stage; j++) sum += A[stage][j] * k[j][i];
            stage_y[i] = y[i] + h * sum;
        }
        if (!s->f(s->context, stage_y, k[stage])) return 0;
    }
    for (i = 0; i < s->n; i++) {
        double sum = 0.0;
        for (j = 0; j < 6; j++) sum += B5[j] * k[j][i];
        y_new[i] = y[i] + h * sum;
    }
    if (!s->f(s->context, y_new, k[6])) return 0;
    for (i = 0; i < s->n; i++) {
        double sum = 0.0;
        for (j = 0; j < 7; j++) sum += E[j] * k[j][i];
        error[i] = h * sum;
    }
    return 1;
}

/* Root mean square of e_i / (atol + rtol max(|y_i|, |y_new_i|)). */
static double error_norm(int n, const double *error, const double *y, const double *y_new,
                         const DopriSettings *settings) {
    double sum = 0.0;
    int i;
    for (i = 0; i < n; i++) {
        double scale = settings->atol + settings->rtol * fmax(fabs(y[i]), fabs(y_new[i]));
        sum += (error[i] / scale) * (error[i] / scale);
    }
    return sqrt(sum / n);
}

/* A first guess when no memory exists (Hairer's h0 = 0.01 ||y|| / ||f||, capped). */
static double initial_step(int n, const double *f0, const double *y, const DopriSettings *settings, double span) {
    double d0 = 0.0, d1 = 0.0, h;
    int i;
    for (i = 0; i < n; i++) {
        double scale = settings->atol + settings->rtol * fabs(y[i]);
        d0 += (y[i] / scale) * (y[i] / scale);
        d1 += (f0[i] / scale) * (f0[i] / scale);
    }
    d0 = sqrt(d0 / n);
    d1 = sqrt(d1 / n);
    h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    return isfinite(h) ? fmin(h, span) : span;
}

static int all_finite(int n, const double *v) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

DopriStatus dopri_integrate(DopriRhs f, const void *context, int n, const double *y0, const double *f0,
                            double span, double h_start, const DopriSettings *settings, DopriResult *result) {
    System s;
    double k[7][DOPRI_MAX_STATES], y[DOPRI_MAX_STATES], y_new[DOPRI_MAX_STATES], error[DOPRI_MAX_STATES];
    double t = 0.0, h_wanted;
    long steps = 0;
    int just_rejected = 0;
    s.f = f, s.context = context, s.n = n;
    result->t_failed = result->h_failed = 0.0;
    result->failed_trials = 0;
    result->last_failure = DOPRI_TRIAL_OK;
    memcpy(y, y0, sizeof(double) * n);
    memcpy(result->y, y0, sizeof(double) * n);
    if (f0 != NULL) memcpy(k[0], f0, sizeof(double) * n);
    else if (!f(context, y, k[0])) {
        result->failed_trials = 1;
        result->last_failure = DOPRI_TRIAL_RHS_FAILED;
        return DOPRI_RHS_FAILED;
    }
    h_wanted = fmax(h_start > 0.0 ? h_start : initial_step(n, k[0], y, settings, span), settings->h_min);
    for (;;) {
        double remaining = span - t, h, err = 0.0, factor, steps_left;
        int last = h_wanted >= remaining * (1.0 - 1e-12);
        DopriTrial trial = DOPRI_TRIAL_OK;
        /* the span left in equal steps no longer than the wanted one (rk.py says why) */
        steps_left = remaining / h_wanted * (1.0 - 1e-12); /* inf for a span of 1e308 at 1e-6 */
        h = last ? remaining : isfinite(steps_left) ? remaining / ceil(steps_left) : h_wanted;
        result->t_failed = t, result->h_failed = h;
        if (h < settings->h_min || steps >= settings->max_steps) {
            memcpy(result->y, y, sizeof(double) * n);
            return h < settings->h_min ? DOPRI_STEP_UNDERFLOW : DOPRI_TOO_MANY_STEPS;
        }
        steps++;
        if (!dopri_step(&s, y, k, h, y_new, error)) trial = DOPRI_TRIAL_RHS_FAILED;
        else err = error_norm(n, error, y, y_new, settings);
        if (trial == DOPRI_TRIAL_OK && !(isfinite(err) && all_finite(n, y_new))) trial = DOPRI_TRIAL_NOT_FINITE;
        if (trial != DOPRI_TRIAL_OK) {
            result->failed_trials++;
            result->last_failure = trial;
            just_rejected = 1;
            h_wanted = FAILED_TRIAL_FACTOR * h;
            continue;
        }
        factor = err > 0.0 ? SAFETY * pow(err, ORDER_EXPONENT) : FACTOR_MAX;
        if (err <= 1.0) {
            double h_next;
            factor = fmin(FACTOR_MAX, fmax(FACTOR_MIN, factor));
            if (just_rejected) factor = fmin(1.0, factor);
            just_rejected = 0;
            memcpy(y, y_new, sizeof(double) * n);
            memcpy(k[0], k[6], sizeof(double) * n);
            t += h;
            /* a step shortened to land on the span end says little about the next one */
            h_next = last ? fmax(h * factor, h_wanted) : h * factor;
            if (last) {
                memcpy(result->y, y, sizeof(double) * n);
                memcpy(result->f_end, k[0], sizeof(double) * n);
                result->next_step = h_next;
                return DOPRI_OK;
            }
            h_wanted = h_next;
        } else {
            just_rejected = 1;
            h_wanted = h * fmax(FACTOR_MIN, factor);
        }
    }
}
