/* The TLFM AMM's dynamics (flexlink.runtime.amm_dynamics and amm_untruncated in C): the
 * constants of B(q), h(q, q_dot), K and D from the links' modes, then B(q) q_ddot = tau - h
 * - K delta - D delta_dot solved for the accelerations. */
#include <math.h>
#include <string.h>

#include "linalg.h"
#include "tlfm_amm.h"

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

void init_dynamics(const double *p, const LinkModes *link, Dynamics *d) {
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
void inertia_and_h(const Dynamics *d, const double *y, double *b, double *h) {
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
int derivative(const Dynamics *d, const double *tau, const double *y, double *dy) {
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

/* T + U of the selected inertia model (what the equations conserve without damping). */
double energy(const Dynamics *d, const double *y) {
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
/* The smallest and largest eigenvalue of B at the configuration of y. */
void inertia_extremes(const Dynamics *d, const double *y, double *smallest, double *largest) {
    int n = d->n, i, j;
    double b[MAX_Q * MAX_Q], h[MAX_Q], eigenvalues[MAX_Q];
    inertia_and_h(d, y, b, h);
    for (i = 0; i < n; i++)
        for (j = 0; j < i; j++) b[j * n + i] = b[i * n + j]; /* the first-order B fills the lower triangle */
    symmetric_eigenvalues(n, b, eigenvalues);
    *smallest = eigenvalues[0], *largest = eigenvalues[n - 1];
}
