/* TLFM, AMM: the two-link flexible manipulator by the assumed-mode method, in C.
 *
 * The same model as flexlink.runtime.amm, amm_modes, amm_dynamics and amm_untruncated (read
 * their docstrings for the derivation): clamped-mass modes of each link from the frequency equation 2.46, normalised
 * with the tip body; the De Luca-Siciliano closed form with B(q) kept to first order in the
 * deflections and h(q, q_dot) from its Christoffel symbols (amm_dynamics.py), or, with
 * inertia_model = 1, the untruncated kinetic energy of the same kinematics
 * (amm_untruncated.py); DOPRI5 with error control over each communication step (dopri.c).
 * q = (theta1, theta2, delta_1, delta_2), y = (q, q_dot).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "dopri.h"
#include "fmu.h"
#include "linalg.h"

#define MAX_MODES 3
#define MAX_Q (2 + 2 * MAX_MODES)
#define MAX_Y (2 * MAX_Q)
#define PI 3.14159265358979323846
#define GRID_POINTS_PER_PI 2000
#define QUADRATURE_POINTS 64
#define ROOT_RESIDUAL_LIMIT 1e-9
#define MIN_INTERNAL_STEP 1e-12 /* s */
#define FIRST_ORDER 0 /* inertia_model values, as in amm.py */
#define UNTRUNCATED 1
#define NEAR_SINGULAR_FRACTION 0.01 /* of B's smallest eigenvalue at rest: amm.py */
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

typedef struct {
    LinkModes link[2];
    Dynamics dyn;
    double rtol;
    long max_steps;
    double y[MAX_Y];
    double next_step; /* the integrator's memory; 0 before the first step */
    /* first-same-as-last: f(y) at the end of the last step, valid for these y and tau */
    int fsal_valid;
    double fsal_tau[2], fsal_f[MAX_Y];
} Data;

const size_t model_data_size = sizeof(Data);

static const int FREQUENCY[2][MAX_MODES] = {
    {IDX_natural_frequency11, IDX_natural_frequency12, IDX_natural_frequency13},
    {IDX_natural_frequency21, IDX_natural_frequency22, IDX_natural_frequency23}};

/* The interface lists the largest state, (theta1, theta2, delta_1 (3), delta_2 (3)) and the
 * rates in that order: slot of mode j of link k, and of its rate. */
typedef char interface_lists_the_largest_state[N_STATES == 2 * MAX_Q ? 1 : -1];
#define MODE_SLOT(k, j) (2 + MAX_MODES * (k) + (j))
#define RATE_SLOT(k, j) (MAX_Q + MODE_SLOT(k, j))

/* --- parameters ----------------------------------------------------------------------- */

/* What no single parameter rule says: a link's unused modes start at rest. */
static int parameters_valid(const ModelInstance *comp) {
    const double *p = comp->s.values;
    int link, j;
    for (link = 0; link < 2; link++) {
        int count = (int)p[link == 0 ? IDX_modes_link1 : IDX_modes_link2];
        char reason[64];
        snprintf(reason, sizeof reason, "link %d has only %d modes", link + 1, count);
        for (j = count; j < MAX_MODES; j++) {
            if (p[state_start[MODE_SLOT(link, j)]] != 0.0) return reject_parameter(comp, state_start[MODE_SLOT(link, j)], reason);
            if (p[state_start[RATE_SLOT(link, j)]] != 0.0) return reject_parameter(comp, state_start[RATE_SLOT(link, j)], reason);
        }
    }
    return 1;
}

/* --- modes of one clamped-mass link (amm_modes.py) ------------------------------------- */

/* Equation 2.46 divided by cosh z (1 + mu z + kappa z^3 + mu kappa z^4); z = beta l. */
static double frequency_residual(double z, double mu, double kappa) {
    double s = sin(z), c = cos(z), t = tanh(z), sech = 1.0 / cosh(z), z3 = z * z * z, z4 = z3 * z;
    double value = (sech + c) - mu * z * (s - c * t) - kappa * z3 * (s + c * t) + mu * kappa * z4 * (sech - c);
    return value / (1.0 + mu * z + kappa * z3 + mu * kappa * z4);
}

/* Bisection to full double precision: plain, and it cannot leave the bracket. */
static double bisect(double lo, double hi, double mu, double kappa) {
    double f_lo = frequency_residual(lo, mu, kappa);
    int i;
    for (i = 0; i < 200; i++) {
        double mid = 0.5 * (lo + hi), f_mid;
        if (mid <= lo || mid >= hi) break;
        f_mid = frequency_residual(mid, mu, kappa);
        if (f_mid == 0.0) return mid;
        if ((f_mid < 0.0) == (f_lo < 0.0)) lo = mid, f_lo = f_mid;
        else hi = mid;
    }
    return 0.5 * (lo + hi);
}

/* The first `count` roots: sign changes on a fine grid below (count + 1) pi, bisected. */
static int frequency_roots(const ModelInstance *comp, int link, int count, double mu, double kappa, double *z) {
    int points = GRID_POINTS_PER_PI * (count + 1), found = 0, i;
    double z_max = (count + 1) * PI, first = z_max / points, spacing = (z_max - first) / (points - 1);
    double previous = frequency_residual(first, mu, kappa), lo = first;
    for (i = 1; i < points && found < count; i++) {
        double hi = i == points - 1 ? z_max : first + i * spacing, value = frequency_residual(hi, mu, kappa);
        if (!isfinite(value) || !isfinite(previous)) {
            log_message(comp, STATUS_ERROR, "parameter link %d tip loads = (%.17g, %.17g) is invalid: the frequency "
                        "equation 2.46 is not finite for these dimensionless tip mass and inertia", link + 1, mu, kappa);
            return 0;
        }
        if (signbit(previous) != signbit(value)) {
            double root = bisect(lo, hi, mu, kappa), residual = fabs(frequency_residual(root, mu, kappa));
            if (!(residual <= ROOT_RESIDUAL_LIMIT)) {
                log_message(comp, STATUS_ERROR, "modes of link %d: the sign change of equation 2.46 near z = %.17g "
                            "is not a root (residual %.3g)", link + 1, root, residual);
                return 0;
            }
            z[found++] = root;
        }
        previous = value, lo = hi;
    }
    if (found < count) {
        log_message(comp, STATUS_ERROR, "parameter modes of link %d = %d is invalid: only %d roots of the frequency "
                    "equation 2.46 found below z = %.3f", link + 1, count, found, z_max);
        return 0;
    }
    return 1;
}

/* phi^(derivative)(x) = beta^d (c1 (sin - sinh)^(d) + c2 (cos - cosh)^(d)) of beta x. */
static double shape(double beta, double c1, double c2, double x, int derivative) {
    double bx = beta * x, s = sin(bx), c = cos(bx), sh = sinh(bx), ch = cosh(bx);
    const double first[4] = {s - sh, c - ch, -s - sh, -c - ch};
    const double second[4] = {c - ch, -s - sh, -c - ch, s - sh};
    return pow(beta, derivative) * (c1 * first[derivative] + c2 * second[derivative]);
}

/* Gauss-Legendre nodes and weights on [-1, 1] by Newton's method on P_n. */
static void gauss_legendre(int n, double *nodes, double *weights) {
    int i, k, iteration;
    for (i = 0; i < n; i++) {
        double x = cos(PI * (i + 0.75) / (n + 0.5)), derivative = 1.0;
        for (iteration = 0; iteration < 100; iteration++) {
            double p0 = 1.0, p1 = x, dx;
            for (k = 2; k <= n; k++) {
                double p2 = ((2 * k - 1) * x * p1 - (k - 1) * p0) / k;
                p0 = p1, p1 = p2;
            }
            derivative = n * (x * p1 - p0) / (x * x - 1.0);
            dx = p1 / derivative;
            x -= dx;
            if (fabs(dx) < 1e-16) break;
        }
        nodes[i] = x;
        weights[i] = 2.0 / ((1.0 - x * x) * derivative * derivative);
    }
}

/* The null vector (C1, C2) of the tip conditions F(beta), from its better-conditioned row. */
static void null_vector(double z, double mu, double kappa, double *c1, double *c2) {
    double s = sin(z), c = cos(z), sh = sinh(z), ch = cosh(z), k3 = kappa * z * z * z, mz = mu * z;
    double f0[2] = {-(s + sh) - k3 * (c - ch), -(c + ch) + k3 * (s + sh)};
    double f1[2] = {-(c + ch) + mz * (s - sh), (s - sh) + mz * (c - ch)};
    const double *row = fabs(f0[0]) + fabs(f0[1]) >= fabs(f1[0]) + fabs(f1[1]) ? f0 : f1;
    *c1 = row[1], *c2 = -row[0];
}

/* Normalisation int rho phi^2 + M phi(l)^2 + J phi'(l)^2 = rho l, with int rho phi > 0; then
 * the modal constants. */
static void normalise(LinkModes *m, int j, const double *x, const double *w) {
    double beta = m->z[j] / m->length, c1, c2, phi_squared = 0.0, phi_sum = 0.0, tv, ts, scale;
    int i;
    null_vector(m->z[j], m->tip_mass / (m->density * m->length),
                m->tip_inertia / (m->density * m->length * m->length * m->length), &c1, &c2);
    for (i = 0; i < QUADRATURE_POINTS; i++) {
        double phi = shape(beta, c1, c2, x[i], 0);
        phi_squared += w[i] * phi * phi;
        phi_sum += w[i] * phi;
    }
    tv = shape(beta, c1, c2, m->length, 0);
    ts = shape(beta, c1, c2, m->length, 1);
    scale = 1.0 / sqrt((m->density * phi_squared + m->tip_mass * tv * tv + m->tip_inertia * ts * ts) /
                       (m->density * m->length));
    if (m->density * phi_sum < 0.0) scale = -scale;
    m->c1[j] = c1 * scale, m->c2[j] = c2 * scale;
    m->tip_value[j] = shape(beta, m->c1[j], m->c2[j], m->length, 0);
    m->tip_slope[j] = shape(beta, m->c1[j], m->c2[j], m->length, 1);
    m->mass_integral[j] = m->moment_integral[j] = 0.0;
    for (i = 0; i < QUADRATURE_POINTS; i++) {
        double phi = shape(beta, m->c1[j], m->c2[j], x[i], 0);
        m->mass_integral[j] += phi * w[i];
        m->moment_integral[j] += phi * w[i] * x[i];
    }
    m->mass_integral[j] *= m->density;
    m->moment_integral[j] *= m->density;
    m->omega[j] = beta * beta * sqrt(m->rigidity / m->density);
}

static int link_modes(const ModelInstance *comp, int link, LinkModes *m) {
    double nodes[QUADRATURE_POINTS], weights[QUADRATURE_POINTS], x[QUADRATURE_POINTS], w[QUADRATURE_POINTS];
    double l = m->length;
    int i, j;
    if (!frequency_roots(comp, link, m->count, m->tip_mass / (m->density * l), m->tip_inertia / (m->density * l * l * l),
                         m->z))
        return 0;
    gauss_legendre(QUADRATURE_POINTS, nodes, weights);
    for (i = 0; i < QUADRATURE_POINTS; i++) x[i] = 0.5 * l * (nodes[i] + 1.0), w[i] = 0.5 * l * weights[i];
    for (j = 0; j < m->count; j++) normalise(m, j, x, w);
    return 1;
}

/* Tip loads (as in the De Luca-Siciliano worked example): link 1 carries hub 2, link 2 and the payload as one rigid
 * body; link 2 carries the payload. */
static void set_links(const double *p, LinkModes *link) {
    double l2 = p[IDX_link2_length], rho2 = p[IDX_link2_density], m_p = p[IDX_payload_mass];
    memset(link, 0, 2 * sizeof *link);
    link[0].length = p[IDX_link1_length], link[1].length = l2;
    link[0].density = p[IDX_link1_density], link[1].density = rho2;
    link[0].rigidity = p[IDX_link1_flexural_rigidity], link[1].rigidity = p[IDX_link2_flexural_rigidity];
    link[0].count = (int)p[IDX_modes_link1], link[1].count = (int)p[IDX_modes_link2];
    link[0].tip_mass = p[IDX_hub2_mass] + rho2 * l2 + m_p;
    link[0].tip_inertia = p[IDX_hub2_inertia] + rho2 * l2 * l2 * l2 / 3 + p[IDX_payload_inertia] + m_p * l2 * l2;
    link[1].tip_mass = m_p;
    link[1].tip_inertia = p[IDX_payload_inertia];
}

/* --- dynamics (amm_dynamics.py, amm_untruncated.py) ----------------------------------- */

/* B0: the part of B(q) that depends on neither theta2 nor delta (amm_dynamics.constant_inertia). */
static void constant_inertia(const double *p, const LinkModes *link, Dynamics *d) {
    const LinkModes *m1 = &link[0], *m2 = &link[1];
    int n = d->n, f1 = 2, f2 = 2 + m1->count, i, j;
    double l1 = m1->length, l2 = m2->length, m12 = m1->tip_mass, j2 = m1->tip_inertia;
    double m_p = p[IDX_payload_mass], j_p = p[IDX_payload_inertia];
    double *b0 = d->b0;
    memset(b0, 0, sizeof d->b0);
    b0[0] = p[IDX_hub1_inertia] + m1->density * l1 * l1 * l1 / 3 + m12 * l1 * l1 + j2;
    b0[1] = b0[n] = b0[n + 1] = j2;
    for (i = 0; i < m1->count; i++) {
        b0[f1 + i] = b0[(f1 + i) * n] = m1->moment_integral[i] + m12 * l1 * m1->tip_value[i] + j2 * m1->tip_slope[i];
        b0[n + f1 + i] = b0[(f1 + i) * n + 1] = j2 * m1->tip_slope[i];
        b0[(f1 + i) * n + f1 + i] = m1->density * l1;
    }
    for (j = 0; j < m2->count; j++) {
        /* joint-2 coupling of link 2's modes: link, payload translation and payload rotation */
        double v2 = m2->moment_integral[j] + m_p * l2 * m2->tip_value[j] + j_p * m2->tip_slope[j];
        b0[f2 + j] = b0[(f2 + j) * n] = b0[n + f2 + j] = b0[(f2 + j) * n + 1] = v2;
        for (i = 0; i < m1->count; i++) b0[(f1 + i) * n + f2 + j] = b0[(f2 + j) * n + f1 + i] = m1->tip_slope[i] * v2;
        b0[(f2 + j) * n + f2 + j] = m2->density * l2;
    }
}

/* The constants of the untruncated model (amm_untruncated.py: _gram_link1, _gram_link2 and
 * the rotational inertia of hub 1, hub 2 and the payload). */
static void init_untruncated(const double *p, const LinkModes *link, Dynamics *d) {
    const LinkModes *m1 = &link[0], *m2 = &link[1];
    int n = d->n, n1 = m1->count, n2 = m2->count, s1 = 1 + n1, s2 = 2 + n2, i, j;
    double l1 = m1->length, l2 = m2->length, m_p = m2->tip_mass, j_p = m2->tip_inertia;
    double g2[MAX_Q] = {0}, gp[MAX_Q] = {0};
    d->untruncated = p[IDX_inertia_model] == UNTRUNCATED;
    d->rows = 2 * s1 + 2 * s2;
    d->gram1[0] = m1->density * l1 * l1 * l1 / 3;
    for (i = 0; i < n1; i++) {
        d->gram1[1 + i] = d->gram1[(1 + i) * s1] = m1->moment_integral[i];
        for (j = 0; j < n1; j++) /* int rho phi phi^T from the normalisation */
            d->gram1[(1 + i) * s1 + 1 + j] = (i == j ? m1->density * l1 : 0.0) -
                                             m1->tip_mass * m1->tip_value[i] * m1->tip_value[j] -
                                             m1->tip_inertia * m1->tip_slope[i] * m1->tip_slope[j];
    }
    d->gram2[0] = m2->density * l2 + p[IDX_hub2_mass] + m_p;
    d->gram2[1] = d->gram2[s2] = m2->density * l2 * l2 / 2 + m_p * l2;
    d->gram2[s2 + 1] = m2->density * l2 * l2 * l2 / 3 + m_p * l2 * l2;
    for (i = 0; i < n2; i++) {
        d->gram2[2 + i] = d->gram2[(2 + i) * s2] = m2->mass_integral[i] + m_p * m2->tip_value[i];
        d->gram2[s2 + 2 + i] = d->gram2[(2 + i) * s2 + 1] = m2->moment_integral[i] + m_p * l2 * m2->tip_value[i];
        for (j = 0; j < n2; j++)
            d->gram2[(2 + i) * s2 + 2 + j] = (i == j ? m2->density * l2 : 0.0) - j_p * m2->tip_slope[i] * m2->tip_slope[j];
    }
    /* hub 2 turns at g2 . q_dot, the payload at gp . q_dot */
    g2[0] = g2[1] = gp[0] = gp[1] = 1.0;
    for (i = 0; i < n1; i++) g2[2 + i] = gp[2 + i] = m1->tip_slope[i];
    for (i = 0; i < n2; i++) gp[2 + n1 + i] = m2->tip_slope[i];
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++)
            d->b_rot[i * n + j] = (i == 0 && j == 0 ? p[IDX_hub1_inertia] : 0.0) + p[IDX_hub2_inertia] * g2[i] * g2[j] +
                                  p[IDX_payload_inertia] * gp[i] * gp[j];
}

static void init_dynamics(const double *p, const LinkModes *link, Dynamics *d) {
    const LinkModes *m1 = &link[0], *m2 = &link[1];
    double zeta = p[IDX_modal_damping_ratio];
    int f1 = 2, f2 = 2 + m1->count, i, k;
    memset(d, 0, sizeof *d);
    d->n1 = m1->count;
    d->n = 2 + m1->count + m2->count;
    d->l1 = m1->length;
    d->s2 = m2->density * m2->length * m2->length / 2 + p[IDX_payload_mass] * m2->length;
    d->P[0] = m1->length;
    d->Om[0] = d->Om[1] = d->Th[0] = d->Th[1] = d->T1[0] = d->E2[1] = 1.0;
    for (i = 0; i < m1->count; i++) {
        d->P[f1 + i] = d->A_ext[f1 + i] = m1->tip_value[i];
        d->Om[f1 + i] = d->B_ext[f1 + i] = m1->tip_slope[i];
    }
    for (i = 0; i < m2->count; i++) d->S2[f2 + i] = m2->mass_integral[i] + p[IDX_payload_mass] * m2->tip_value[i];
    for (k = 0; k < 2; k++)
        for (i = 0; i < link[k].count; i++) {
            double modal_mass = link[k].density * link[k].length, omega = link[k].omega[i];
            int q = (k == 0 ? f1 : f2) + i;
            d->stiffness[q] = omega * omega * modal_mass;
            d->damping[q] = 2.0 * zeta * omega * modal_mass;
        }
    constant_inertia(p, link, d);
    init_untruncated(p, link, d);
}

static double dot(int n, const double *a, const double *b) {
    double sum = 0.0;
    int i;
    for (i = 0; i < n; i++) sum += a[i] * b[i];
    return sum;
}

/* The lower triangle (all that cholesky reads) of B(q) = B0 + X + X^T with
 * X = P U^T + T1 W^T, first order in the deflections. T1 = (1, 0, ..., 0) picks row 0. */
static void inertia(const Dynamics *d, double c, double s, double w, double e, double ws, double *b) {
    int n = d->n, i, j;
    double u[MAX_Q], wv[MAX_Q] = {0};
    for (j = 0; j < n; j++) {
        u[j] = (c * d->s2 - s * ws) * d->Om[j] + (c - s * e) * d->S2[j] - s * e * d->s2 * d->Th[j];
        wv[j] = s * w * d->s2 * d->Om[j] + s * w * d->S2[j];
    }
    for (i = 0; i < n; i++)
        for (j = 0; j <= i; j++) b[i * n + j] = d->b0[i * n + j] + d->P[i] * u[j] + d->P[j] * u[i];
    for (i = 0; i < n; i++) b[i * n] += wv[i];
    b[0] += wv[0];
}

/* h(q, q_dot) of the truncated B by its Christoffel symbols (amm_dynamics.Dynamics.coriolis). */
static void coriolis(const Dynamics *d, const double *y, double c, double s, double w, double e, double ws,
                     double *h) {
    int n = d->n, i;
    const double *q_dot = y + n;
    double w_dot = dot(n, d->A_ext, q_dot), e_dot = dot(n, d->B_ext, q_dot), ws_dot = dot(n, d->S2, q_dot);
    double th1_dot = q_dot[0], th2_dot = q_dot[1], s2 = d->s2;
    double omega = th1_dot + th2_dot + e_dot, ths_dot = th1_dot + th2_dot, p_dot = d->l1 * th1_dot + w_dot;
    /* U_dot = ua Om + ub S2 + uc Th;  W_dot = wc (s2 Om + S2) */
    double ua = -s * th2_dot * s2 - c * th2_dot * ws - s * ws_dot;
    double ub = -s * th2_dot - c * th2_dot * e - s * e_dot;
    double uc = -(c * th2_dot * e + s * e_dot) * s2;
    double u_dot_q = ua * omega + ub * ws_dot + uc * ths_dot;
    double wc = c * th2_dot * w + s * w_dot, wq = s2 * omega + ws_dot;
    double gu = (-s * s2 - c * ws) * omega + (-s - c * e) * ws_dot - c * e * s2 * ths_dot;
    const double coefficient[8] = {
        u_dot_q, wc * wq, p_dot * ua + th1_dot * wc * s2, p_dot * ub + th1_dot * wc + p_dot * s * omega,
        p_dot * uc, -p_dot * gu - th1_dot * c * w * wq, p_dot * s * (ws_dot + s2 * ths_dot), -th1_dot * s * wq};
    const double *basis[8] = {d->P, d->T1, d->Om, d->S2, d->Th, d->E2, d->B_ext, d->A_ext};
    for (i = 0; i < n; i++) {
        int k;
        h[i] = 0.0;
        for (k = 0; k < 8; k++) h[i] += basis[k][i] * coefficient[k];
    }
}

/* The untruncated model's velocity basis (amm_untruncated.UntruncatedDynamics.
 * velocity_basis): bq[r][k], the velocity column of q_dot_k over the rows r = (basis
 * function, component), link 1's first, and acc[r], the acceleration at q_ddot = 0. */
static void velocity_basis(const Dynamics *d, const double *y, double bq[MAX_ROWS][MAX_Q], double *acc) {
    int n = d->n, n1 = d->n1, n2 = n - 2 - n1, o = 2 * (1 + n1), i, j, k;
    const double *q_dot = y + n, *d1 = y + 2, *d2 = y + 2 + n1, *d1_dot = q_dot + 2, *d2_dot = q_dot + 2 + n1;
    double th1_dot = q_dot[0], th_sum = q_dot[0] + q_dot[1], l1 = d->l1;
    double w1e = dot(n, d->A_ext, y), e = dot(n, d->B_ext, y);
    double w1e_dot = dot(n, d->A_ext, q_dot), e_dot = dot(n, d->B_ext, q_dot), c = cos(y[1]), s = sin(y[1]);
    /* m1, m2 = E1 R(theta2) e_x, e_y; r1, r2 = R(theta2) e_x, e_y */
    double m1[2], m2[2], r1[2], r2[2];
    m1[0] = c - e * s, m1[1] = s + e * c, m2[0] = -m1[1], m2[1] = m1[0];
    r1[0] = c, r1[1] = s, r2[0] = -s, r2[1] = c;
    memset(bq, 0, sizeof(double) * MAX_ROWS * MAX_Q);
    memset(acc, 0, sizeof(double) * MAX_ROWS);
    /* link 1: basis x, then its modes */
    bq[1][0] = 1.0;
    acc[0] = -th1_dot * th1_dot;
    for (i = 0; i < n1; i++) {
        bq[2 + 2 * i][0] = -d1[i];
        bq[3 + 2 * i][2 + i] = 1.0;
        acc[2 + 2 * i] = -2.0 * th1_dot * d1_dot[i];
        acc[3 + 2 * i] = -th1_dot * th1_dot * d1[i];
    }
    /* link 2: basis 1 (joint 2 at (l1, w1e)), basis x, then its modes */
    bq[o][0] = -w1e, bq[o + 1][0] = l1;
    acc[o] = -th1_dot * th1_dot * l1 - 2.0 * th1_dot * w1e_dot;
    acc[o + 1] = -th1_dot * th1_dot * w1e;
    for (k = 0; k < 2; k++) {
        bq[o + 2 + k][0] = bq[o + 2 + k][1] = m2[k];
        acc[o + 2 + k] = -th_sum * th_sum * m1[k] - 2.0 * e_dot * th_sum * r1[k];
        for (j = 0; j < n1; j++) bq[o + 2 + k][2 + j] = r2[k] * d->B_ext[2 + j];
    }
    for (j = 0; j < n1; j++) bq[o + 1][2 + j] = d->A_ext[2 + j];
    for (i = 0; i < n2; i++)
        for (k = 0; k < 2; k++) {
            double *row = bq[o + 4 + 2 * i + k];
            row[0] = row[1] = -d2[i] * m1[k];
            for (j = 0; j < n1; j++) row[2 + j] = -d2[i] * d->B_ext[2 + j] * r1[k];
            row[2 + n1 + i] = m2[k];
            acc[o + 4 + 2 * i + k] = -d2[i] * (th_sum * th_sum * m2[k] + 2.0 * e_dot * th_sum * r2[k]) -
                                     2.0 * d2_dot[i] * (th_sum * m1[k] + e_dot * r1[k]);
        }
}

/* B(q) (both triangles) and h(q, q_dot) of the untruncated kinetic energy:
 * B = Q^T (G x I2) Q + B_rot, h = Q^T (G x I2) A, link by link. */
static void untruncated_inertia(const Dynamics *d, const double *y, double *b, double *h) {
    double bq[MAX_ROWS][MAX_Q], wq[MAX_ROWS][MAX_Q], acc[MAX_ROWS];
    int n = d->n, size1 = 1 + d->n1, size2 = n - d->n1, o = 2 * size1, r, a, c, k, i, j;
    velocity_basis(d, y, bq, acc);
    for (r = 0; r < d->rows; r++) { /* wq = (G x I2) bq: row r = 2 a + c of its link */
        int link2 = r >= o, size = link2 ? size2 : size1, first = link2 ? o : 0;
        const double *g = link2 ? d->gram2 : d->gram1;
        a = (r - first) / 2, c = (r - first) % 2;
        for (k = 0; k < n; k++) {
            double sum = 0.0;
            int basis;
            for (basis = 0; basis < size; basis++) sum += g[a * size + basis] * bq[first + 2 * basis + c][k];
            wq[r][k] = sum;
        }
    }
    for (i = 0; i < n; i++) {
        h[i] = 0.0;
        for (r = 0; r < d->rows; r++) h[i] += wq[r][i] * acc[r];
        for (j = 0; j <= i; j++) {
            double sum = d->b_rot[i * n + j];
            for (r = 0; r < d->rows; r++) sum += bq[r][i] * wq[r][j];
            b[i * n + j] = b[j * n + i] = sum;
        }
    }
}

/* B(q) and h(q, q_dot) of the selected inertia model (the first-order B: lower triangle). */
static void inertia_and_h(const Dynamics *d, const double *y, double *b, double *h) {
    int n = d->n;
    double c, s, w, e, ws;
    if (d->untruncated) {
        untruncated_inertia(d, y, b, h);
        return;
    }
    c = cos(y[1]), s = sin(y[1]);
    w = dot(n, d->A_ext, y), e = dot(n, d->B_ext, y), ws = dot(n, d->S2, y); /* tip deflection terms */
    inertia(d, c, s, w, e, ws, b);
    coriolis(d, y, c, s, w, e, ws, h);
}

/* xdot = f(x, u) of the AMM for x = y = (q, q_dot), u = tau:
 * B(q) q_ddot = [tau; 0] - h - [0; K delta + D delta_dot], by Cholesky. Returns 0 when B is
 * not positive definite at y; overflowing terms give a non-finite dy (returned as 1), which
 * the integrator rejects as such rather than as an indefinite B. */
static int derivative(const Dynamics *d, const double *tau, const double *y, double *dy) {
    int n = d->n, i, j;
    double b[MAX_Q * MAX_Q], h[MAX_Q], *force = dy + n, sum = 0.0;
    inertia_and_h(d, y, b, h);
    for (i = 0; i < n; i++) {
        force[i] = (i < 2 ? tau[i] : 0.0) - h[i] - d->stiffness[i] * y[i] - d->damping[i] * y[n + i];
        sum += force[i];
        for (j = 0; j <= i; j++) sum += b[i * n + j];
    }
    if (!isfinite(sum)) {
        for (i = 0; i < 2 * n; i++) dy[i] = NAN;
        return 1;
    }
    if (!cholesky(n, b)) return 0;
    cholesky_solve(n, b, force);
    memcpy(dy, y + n, sizeof(double) * n);
    return 1;
}

/* The integrator's right-hand side: the torques held in the Dynamics over the step. */
static int rhs(const void *context, const double *y, double *dy) {
    const Dynamics *d = context;
    return derivative(d, d->tau, y, dy);
}

/* The AMM's continuous right-hand side xdot = f(x, u), for Model Exchange: `model_data` is
 * the model's data (model_initialize), x = (q, q_dot) has 2 n entries with n = 2 +
 * modes_link1 + modes_link2 (link 1's modes, then link 2's), u = (tau1, tau2). Returns 1, or
 * 0 when B(q) is not positive definite or x is not finite (xdot is then unspecified). */
int amm_derivative(const void *model_data, const double *x, const double *u, double *xdot);
int amm_derivative(const void *model_data, const double *x, const double *u, double *xdot) {
    const Dynamics *d = &((const Data *)model_data)->dyn;
    int i;
    if (!derivative(d, u, x, xdot)) return 0;
    for (i = 0; i < 2 * d->n; i++)
        if (!isfinite(xdot[i])) return 0;
    return 1;
}

/* T + U of the selected inertia model (what the equations conserve without damping). */
static double energy(const Dynamics *d, const double *y) {
    int n = d->n, i, j;
    double b[MAX_Q * MAX_Q], h[MAX_Q], kinetic = 0.0, potential = 0.0;
    inertia_and_h(d, y, b, h);
    for (i = 0; i < n; i++) {
        kinetic += y[n + i] * b[i * n + i] * y[n + i];
        for (j = 0; j < i; j++) kinetic += 2.0 * y[n + i] * b[i * n + j] * y[n + j];
        potential += d->stiffness[i] * y[i] * y[i];
    }
    return 0.5 * kinetic + 0.5 * potential;
}

/* --- parameters that pass their rules but give no usable model (amm.py, same checks) --- */

/* The tip loads and each link's rho l and rho l^3: finite, the scales positive. */
static int usable_scales(const LinkModes *link) {
    int k;
    for (k = 0; k < 2; k++) {
        double l = link[k].length, rho = link[k].density, scale1 = rho * l, scale3 = rho * l * l * l;
        if (!(isfinite(link[k].tip_mass) && isfinite(link[k].tip_inertia) && isfinite(scale1) && isfinite(scale3) &&
              scale1 > 0.0 && scale3 > 0.0))
            return 0;
    }
    return 1;
}

static int all_finite(int n, const double *x) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

/* The modal constants, B0, K and D finite, and B0 positive definite: NULL or why not. */
static const char *usable_constants(const Data *m) {
    const Dynamics *d = &m->dyn;
    double factor[MAX_Q * MAX_Q], largest = 0.0;
    int k;
    for (k = 0; k < 2; k++) {
        const LinkModes *l = &m->link[k];
        if (!(all_finite(l->count, l->omega) && all_finite(l->count, l->tip_value) &&
              all_finite(l->count, l->tip_slope) && all_finite(l->count, l->mass_integral) &&
              all_finite(l->count, l->moment_integral)))
            return NOT_FINITE;
    }
    if (!(all_finite(d->n * d->n, d->b0) && all_finite(d->n, d->stiffness) && all_finite(d->n, d->damping)))
        return NOT_FINITE;
    memcpy(factor, d->b0, sizeof(double) * d->n * d->n);
    if (!cholesky(d->n, factor)) return SINGULAR_INERTIA;
    for (k = 0; k < d->n; k++) largest = fmax(largest, d->b0[k * d->n + k]);
    for (k = 0; k < d->n; k++)
        if (factor[k * d->n + k] * factor[k * d->n + k] < SMALLEST_PIVOT * largest) return SINGULAR_INERTIA;
    return NULL;
}

/* The smallest and largest eigenvalue of B at the configuration of y. */
static void inertia_extremes(const Dynamics *d, const double *y, double *smallest, double *largest) {
    int n = d->n, i, j;
    double b[MAX_Q * MAX_Q], h[MAX_Q], eigenvalues[MAX_Q];
    inertia_and_h(d, y, b, h);
    for (i = 0; i < n; i++)
        for (j = 0; j < i; j++) b[j * n + i] = b[i * n + j]; /* the first-order B fills the lower triangle */
    symmetric_eigenvalues(n, b, eigenvalues);
    *smallest = eigenvalues[0], *largest = eigenvalues[n - 1];
}

/* --- the model interface ---------------------------------------------------------------- */

Status model_initialize(const ModelInstance *comp, void *data, const char **unusable) {
    Data *m = data;
    const double *p = comp->s.values;
    int k, j, q;
    if (!parameters_valid(comp)) return STATUS_ERROR;
    memset(m, 0, sizeof *m);
    set_links(p, m->link);
    if (!usable_scales(m->link)) {
        *unusable = NOT_FINITE;
        return STATUS_ERROR;
    }
    for (k = 0; k < 2; k++)
        if (!link_modes(comp, k, &m->link[k])) return STATUS_ERROR;
    init_dynamics(p, m->link, &m->dyn);
    *unusable = usable_constants(m);
    if (*unusable != NULL) return STATUS_ERROR;
    m->rtol = comp->s.tolerance > 0.0 ? comp->s.tolerance : p[IDX_relative_tolerance];
    m->max_steps = (long)p[IDX_max_internal_steps];
    for (k = 0; k < 2; k++) m->y[k] = p[state_start[k]], m->y[m->dyn.n + k] = p[state_start[MAX_Q + k]];
    for (k = 0, q = 2; k < 2; k++)
        for (j = 0; j < m->link[k].count; j++, q++) {
            m->y[q] = p[state_start[MODE_SLOT(k, j)]];
            m->y[m->dyn.n + q] = p[state_start[RATE_SLOT(k, j)]];
        }
    return STATUS_OK;
}

/* r3 = R(theta1) ([l1, w1e] + E1 R(theta2) [l2, w2e]), E1 linearised (thesis eq. 2.30). */
static void tip_position(double th1, double th2, double l1, double w1e, double slope1, double l2, double w2e,
                         double *x, double *y) {
    double c2 = cos(th2), s2 = sin(th2), ux = c2 * l2 - s2 * w2e, uy = s2 * l2 + c2 * w2e;
    double ax = l1 + ux - slope1 * uy, ay = w1e + uy + slope1 * ux, c1 = cos(th1), s1 = sin(th1);
    *x = c1 * ax - s1 * ay;
    *y = s1 * ax + c1 * ay;
}

void model_publish(const void *data, double *values) {
    const Data *m = data;
    const LinkModes *l1 = &m->link[0], *l2 = &m->link[1];
    const double *y = m->y;
    int n = m->dyn.n, k, j;
    double w1e = 0.0, slope1 = 0.0, w2e = 0.0, alpha1, alpha2;
    for (j = 0; j < l1->count; j++) w1e += l1->tip_value[j] * y[2 + j], slope1 += l1->tip_slope[j] * y[2 + j];
    for (j = 0; j < l2->count; j++) w2e += l2->tip_value[j] * y[2 + l1->count + j];
    alpha1 = w1e / l1->length, alpha2 = w2e / l2->length;
    values[IDX_theta1] = y[0], values[IDX_theta2] = y[1];
    values[IDX_theta1_dot] = y[n], values[IDX_theta2_dot] = y[n + 1];
    values[IDX_alpha1] = alpha1, values[IDX_alpha2] = alpha2;
    values[IDX_tip_angle1] = y[0] + alpha1;
    values[IDX_tip_angle2] = y[0] + alpha1 + y[1] + alpha2;
    tip_position(y[0], y[1], l1->length, w1e, slope1, l2->length, w2e, &values[IDX_tip_x], &values[IDX_tip_y]);
    values[IDX_energy] = energy(&m->dyn, y);
    for (k = 0; k < 2; k++) {
        int q = k == 0 ? 2 : 2 + l1->count; /* the link's first modal coordinate in q */
        for (j = 0; j < MAX_MODES; j++) {
            int used = j < m->link[k].count;
            values[state_value[MODE_SLOT(k, j)]] = used ? y[q + j] : 0.0;
            values[state_value[RATE_SLOT(k, j)]] = used ? y[n + q + j] : 0.0;
            values[FREQUENCY[k][j]] = used ? m->link[k].omega[j] / (2 * PI) : 0.0;
        }
    }
}

static const char *const FAILURES[] = {"", "the internal step size fell below the minimum",
                                       "more internal steps were needed than max_internal_steps allows",
                                       "the right-hand side cannot be evaluated at the start of the step"};
static const char *const TRIAL_FAILURES[] = {"", "the inertia matrix B(q) is not positive definite there",
                                             "a trial stage was not finite"};

/* Why the integrator failed, when B(q) is the cause (amm.TLFMAmm._inertia_diagnosis):
 * near-singular at the last accepted state y, or trials left the region where it is
 * positive definite. Writes "" otherwise. */
static void inertia_diagnosis(const Data *m, const double *y, const DopriResult *result, char *text, size_t size) {
    const Dynamics *d = &m->dyn;
    double smallest, largest, at_rest, largest_at_rest, rest[MAX_Y] = {0};
    int indefinite = result->failed_trials > 0 && result->last_failure == DOPRI_TRIAL_RHS_FAILED;
    const char *state;
    inertia_extremes(d, y, &smallest, &largest);
    inertia_extremes(d, rest, &at_rest, &largest_at_rest);
    state = smallest <= 0.0                              ? "is not positive definite"
                        : smallest < NEAR_SINGULAR_FRACTION * at_rest ? "is near-singular"
                        : indefinite ? "is positive definite, but not at trial stages beyond it"
                                     : NULL;
    text[0] = '\0';
    if (state == NULL) return;
    snprintf(text, size, "; B(q) at the last accepted state %s: smallest eigenvalue %.3g (%.3g at rest), largest "
             "%.3g, condition number %.3g%s", state, smallest, at_rest, largest,
             smallest > 0.0 ? largest / smallest : INFINITY,
             d->untruncated ? "" : " (the deflections are too large for the first-order inertia model; "
                                   "inertia_model = 1, the untruncated kinetic energy, stays positive definite)");
}

Status model_step(ModelInstance *comp, double h) {
    Data *m = comp->data;
    Dynamics *d = &m->dyn;
    int n2 = 2 * d->n, i;
    DopriSettings settings;
    DopriResult result;
    DopriStatus status;
    for (i = 0; i < n2; i++)
        if (!isfinite(m->y[i])) {
            log_message(comp, STATUS_ERROR, "the state at the start of the step at t = %.17g is not finite", comp->s.time);
            return STATUS_ERROR;
        }
    if (!m->fsal_valid || m->fsal_tau[0] != comp->s.values[IDX_tau1] || m->fsal_tau[1] != comp->s.values[IDX_tau2])
        m->fsal_valid = 0;
    d->tau[0] = comp->s.values[IDX_tau1], d->tau[1] = comp->s.values[IDX_tau2];
    settings.rtol = settings.atol = m->rtol;
    settings.h_min = fmin(MIN_INTERNAL_STEP, h);
    settings.max_steps = m->max_steps;
    status = dopri_integrate(rhs, d, n2, m->y, m->fsal_valid ? m->fsal_f : NULL, h, m->next_step, &settings, &result);
    if (status != DOPRI_OK) {
        char trials[160] = "", diagnosis[400];
        if (result.failed_trials > 0)
            snprintf(trials, sizeof trials, " (%ld trials failed, the last because %s)", result.failed_trials,
                     TRIAL_FAILURES[result.last_failure]);
        inertia_diagnosis(m, result.y, &result, diagnosis, sizeof diagnosis);
        log_message(comp, STATUS_ERROR, "step at t = %.17g with h = %.17g failed: %s%s (internal step %.3g s at %.6g s "
                    "into the step)%s; the state is kept at the start of the step", comp->s.time, h,
                    FAILURES[status], trials, result.h_failed, result.t_failed, diagnosis);
        /* an error, not a discard: a master such as fmpy retries a discarded step of the
         * same size forever, and the pythonfmu variant reports these faults as errors too */
        return STATUS_ERROR;
    }
    memcpy(m->y, result.y, sizeof(double) * n2);
    memcpy(m->fsal_f, result.f_end, sizeof(double) * n2);
    memcpy(m->fsal_tau, d->tau, sizeof d->tau);
    m->fsal_valid = 1;
    if (result.next_step >= MIN_INTERNAL_STEP) m->next_step = result.next_step; /* a tiny step must not poison the next */
    return STATUS_OK;
}

/* --- the model state inside an FMU state ---------------------------------------------- */

/* y (2n entries), then the integrator's memory; the modes, B0, K, D and the FSAL cache are
 * rebuilt from the parameters. */
const size_t model_state_capacity = MAX_Y + 1;

size_t model_state_length(const void *data) { return (size_t)(2 * ((const Data *)data)->dyn.n + 1); }

void model_save(const void *data, double *state) {
    const Data *m = data;
    memcpy(state, m->y, sizeof(double) * 2 * m->dyn.n);
    state[2 * m->dyn.n] = m->next_step;
}

const char *model_load(void *data, const double *state, size_t *entry) {
    Data *m = data;
    size_t n2 = (size_t)(2 * m->dyn.n);
    double next_step = state[n2];
    for (*entry = 0; *entry < n2; (*entry)++) {
        if (!isfinite(state[*entry])) return "must be a finite number";
        m->y[*entry] = state[*entry];
    }
    if (!(next_step == 0.0 || (isfinite(next_step) && next_step >= MIN_INTERNAL_STEP)))
        return "must be 0 (no step taken yet) or a finite step of at least 1e-12 s";
    m->next_step = next_step;
    m->fsal_valid = 0; /* the cached f belonged to the state before */
    return NULL;
}

void model_state_name(const void *data, size_t entry, char field[MODEL_FIELD_SIZE]) {
    const Data *m = data;
    size_t n = (size_t)m->dyn.n, j = entry % n, n1 = (size_t)m->link[0].count;
    int slot = j < 2 ? (int)j : j < 2 + n1 ? MODE_SLOT(0, (int)(j - 2)) : MODE_SLOT(1, (int)(j - 2 - n1));
    if (entry >= 2 * n) snprintf(field, MODEL_FIELD_SIZE, "next_internal_step (the integrator's memory)");
    else snprintf(field, MODEL_FIELD_SIZE, "%s", model_variables[state_value[entry < n ? slot : MAX_Q + slot]].name);
}

/* --- Model Exchange ----------------------------------------------------------------------- */

/* The state vector has every mode slot (MODE_SLOT): x = (theta1, theta2, delta11..delta13,
 * delta21..delta23, then their rates), whatever the modes used; y packs only those. */
typedef char state_vector_has_every_slot[N_STATES == 2 * MAX_Q ? 1 : -1];

/* Where slot `slot` of q lies in y, or -1 for an unused mode. */
static int packed_index(const Data *m, int slot) {
    int link, j;
    if (slot < 2) return slot;
    link = (slot - 2) / MAX_MODES, j = (slot - 2) % MAX_MODES;
    if (j >= m->link[link].count) return -1;
    return 2 + (link == 1 ? m->link[0].count : 0) + j;
}

/* x from y (or from a derivative dy), zero in the unused slots. */
static void unpack(const Data *m, const double *y, double *x) {
    int slot;
    for (slot = 0; slot < MAX_Q; slot++) {
        int k = packed_index(m, slot);
        x[slot] = k < 0 ? 0.0 : y[k];
        x[MAX_Q + slot] = k < 0 ? 0.0 : y[m->dyn.n + k];
    }
}

void model_get_states(const void *data, double *x) {
    const Data *m = data;
    unpack(m, m->y, x);
}

/* An unused slot is ignored: its derivative is zero whatever it holds (a solver that
 * perturbs it to estimate a Jacobian sees no effect). */
void model_set_states(void *data, const double *x) {
    Data *m = data;
    int slot;
    for (slot = 0; slot < MAX_Q; slot++) {
        int k = packed_index(m, slot);
        if (k < 0) continue;
        m->y[k] = x[slot];
        m->y[m->dyn.n + k] = x[MAX_Q + slot];
    }
    m->fsal_valid = 0;
}

Status model_derivatives(const ModelInstance *comp, const void *data, double *dx) {
    const Data *m = data;
    const double u[2] = {comp->s.values[IDX_tau1], comp->s.values[IDX_tau2]};
    double dy[MAX_Y];
    if (!amm_derivative(m, m->y, u, dy)) {
        log_message(comp, STATUS_ERROR, "the derivatives at t = %.17g cannot be computed: the inertia matrix B(q) is not "
                    "positive definite at this state%s", comp->s.time,
                    m->dyn.untruncated ? "" : " (too large deflections for the first-order inertia model)");
        return STATUS_ERROR;
    }
    unpack(m, dy, dx);
    return STATUS_OK;
}
