/* The TLFM AMM's modes and dynamics, shared by its three files: tlfm_amm_modes.c (the
 * clamped-mass modes of one link, amm_modes.py), tlfm_amm_dynamics.c (B(q), h(q, q_dot) and
 * the accelerations, amm_dynamics.py and amm_untruncated.py) and tlfm_amm.c (the model
 * hooks: parameters, stepping, FMU state, Model Exchange). */
#ifndef FLEXLINK_TLFM_AMM_H
#define FLEXLINK_TLFM_AMM_H

#include "fmu.h"

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

#define MAX_MODES 3
#define MAX_Q (2 + 2 * MAX_MODES)
#define MAX_Y (2 * MAX_Q)
#define PI 3.14159265358979323846
#define FIRST_ORDER 0 /* inertia_model values, as in amm.py */
#define UNTRUNCATED 1
/* rows of the untruncated velocity basis: (basis function, component) of both links */
#define MAX_ROWS (2 * (1 + MAX_MODES) + 2 * (2 + MAX_MODES))

typedef struct {
    int count;
    double length, density, rigidity, tip_mass, tip_inertia;
    double z[MAX_MODES], c1[MAX_MODES], c2[MAX_MODES];
    double tip_value[MAX_MODES], tip_slope[MAX_MODES]; /* phi(l), phi'(l) */
    double mass_integral[MAX_MODES], moment_integral[MAX_MODES]; /* int rho phi, int rho x phi */
    double omega[MAX_MODES];
} LinkModes;

/* The constant vectors and matrices of B(q) and h(q, q_dot) (see amm_dynamics.py's docstring). */
typedef struct {
    int n, n1;
    double l1, s2;
    double P[MAX_Q], Om[MAX_Q], S2[MAX_Q], Th[MAX_Q], T1[MAX_Q], E2[MAX_Q], A_ext[MAX_Q], B_ext[MAX_Q];
    double b0[MAX_Q * MAX_Q];
    double stiffness[MAX_Q], damping[MAX_Q]; /* zero for the joint angles */
    double tau[2];                           /* held over the step */
    /* the untruncated model (amm_untruncated.py): Gram matrices of link 1's basis (x, phi1)
     * and link 2's (1, x, phi2), the constant rotational inertia, the row count */
    int untruncated, rows;
    double gram1[(1 + MAX_MODES) * (1 + MAX_MODES)], gram2[(2 + MAX_MODES) * (2 + MAX_MODES)];
    double b_rot[MAX_Q * MAX_Q];
} Dynamics;

/* --- tlfm_amm_modes.c ----------------------------------------------------------------- */

/* Tip loads, lengths, densities, rigidities and mode counts of both links from the
 * parameters p (comp->s.values). */
void set_links(const double *p, LinkModes *link);

/* The modes of link `link` (0 or 1) into m: 0 after logging when the frequency equation
 * has no usable roots. */
int link_modes(const ModelInstance *comp, int link, LinkModes *m);

/* --- tlfm_amm_dynamics.c -------------------------------------------------------------- */

/* The constants of B(q), h and K, D from the parameters and the links' modes. */
void init_dynamics(const double *p, const LinkModes *link, Dynamics *d);

/* B(q) and h(q, q_dot) of the selected inertia model (the first-order B: lower triangle). */
void inertia_and_h(const Dynamics *d, const double *y, double *b, double *h);

/* dy = f(y) for the torques tau: 0 when B(q) is not positive definite at y; overflowing
 * terms give a non-finite dy (returned as 1). */
int derivative(const Dynamics *d, const double *tau, const double *y, double *dy);

/* T + U of the selected inertia model (what the equations conserve without damping). */
double energy(const Dynamics *d, const double *y);

/* The smallest and largest eigenvalue of B at the configuration of y. */
void inertia_extremes(const Dynamics *d, const double *y, double *smallest, double *largest);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
