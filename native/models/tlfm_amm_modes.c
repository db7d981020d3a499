/* The clamped-mass modes of one link of the TLFM AMM (flexlink.runtime.amm_modes in C):
 * the roots of the frequency equation 2.46, the mode shapes normalised with the tip body,
 * and the modal constants. */
#include <math.h>
#include <string.h>

#include "tlfm_amm.h"

#define GRID_POINTS_PER_PI 2000
#define QUADRATURE_POINTS 64
#define ROOT_RESIDUAL_LIMIT 1e-9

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

int link_modes(const ModelInstance *comp, int link, LinkModes *m) {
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
void set_links(const double *p, LinkModes *link) {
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
