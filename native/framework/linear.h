/* Exact stepping of x' = A x + B u under a held input (flexlink.runtime.linear in C):
 * x(t+h) = Phi(h) x(t) + Gamma(h) u with [[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] h).
 * Phi and Gamma are cached for a few step sizes: a fixed-step master pays for the
 * exponential once, a variable-step one recomputes it for each new size. */
#ifndef FLEXLINK_LINEAR_H
#define FLEXLINK_LINEAR_H

#include "fmu.h"

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

#define LINEAR_STATES 4
#define LINEAR_CACHE 4

typedef struct {
    double h; /* 0 for an empty slot */
    double phi[LINEAR_STATES * LINEAR_STATES];
    double gamma[LINEAR_STATES];
} Transition;

/* One 4-state, single-input system. Only x is the system's state; the rest follows from
 * the parameters (a, b) or is a cache (the transitions), rebuilt after a state is read. */
typedef struct {
    double a[LINEAR_STATES * LINEAR_STATES];
    double b[LINEAR_STATES];
    double x[LINEAR_STATES];
    Transition cache[LINEAR_CACHE];
    int next_slot; /* the slot a new step size replaces (round robin) */
} LinearSystem;

/* Sets up the system; returns 0 when A or B is not finite or the transition of the
 * interface's default step is not (a model whose every step would fail). */
int linear_init(LinearSystem *system, const double *a, const double *b, const double *x0);

/* The FMU-state part of `count` systems in a row (state.c): their x, one after the other,
 * in the order of the interface's states. */
void linear_save(const LinearSystem *systems, int count, double *state);
const char *linear_load(LinearSystem *systems, int count, const double *state, size_t *entry);
void linear_state_name(size_t entry, char field[MODEL_FIELD_SIZE]);

/* The state after a step of h with input u, into `next` (system->x stays: a model with
 * several systems commits only when all succeeded). Returns STATUS_ERROR when the transition
 * or the new state is not finite. Only the transition cache changes. */
Status linear_advance(const ModelInstance *comp, LinearSystem *system, double u, double h,
                          double next[LINEAR_STATES]);

/* dx = A x + B u: the right-hand side that linear_advance integrates exactly. */
void linear_derivative(const LinearSystem *system, double u, double dx[LINEAR_STATES]);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
