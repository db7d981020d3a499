#include <math.h>
#include <string.h>

#include "linalg.h"

/* Pade(6,6) coefficients; scaling until ||M||_1 <= 0.5 keeps the truncation below 1e-16. */
static const double PADE6[7] = {1.0, 1.0 / 2, 5.0 / 44, 1.0 / 66, 1.0 / 792, 1.0 / 15840, 1.0 / 665280};
#define SCALED_NORM 0.5

static double norm1(int n, const double *a) {
    double largest = 0.0;
    int i, j;
    for (j = 0; j < n; j++) {
        double column = 0.0;
        for (i = 0; i < n; i++) column += fabs(a[i * n + j]);
        if (column > largest) largest = column;
    }
    return largest;
}

static void multiply(int n, const double *a, const double *b, double *product) {
    int i, j, k;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            double sum = 0.0;
            for (k = 0; k < n; k++) sum += a[i * n + k] * b[k * n + j];
            product[i * n + j] = sum;
        }
}

int lu_solve(int n, double *a, double *b, int nrhs) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int pivot = k;
        for (i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > fabs(a[pivot * n + k])) pivot = i;
        if (a[pivot * n + k] == 0.0) return 0;
        if (pivot != k) {
            for (j = 0; j < n; j++) {
                double t = a[k * n + j]; a[k * n + j] = a[pivot * n + j]; a[pivot * n + j] = t;
            }
            for (j = 0; j < nrhs; j++) {
                double t = b[k * nrhs + j]; b[k * nrhs + j] = b[pivot * nrhs + j]; b[pivot * nrhs + j] = t;
            }
        }
        for (i = k + 1; i < n; i++) {
            double factor = a[i * n + k] / a[k * n + k];
            for (j = k; j < n; j++) a[i * n + j] -= factor * a[k * n + j];
            for (j = 0; j < nrhs; j++) b[i * nrhs + j] -= factor * b[k * nrhs + j];
        }
    }
    for (k = n - 1; k >= 0; k--)
        for (j = 0; j < nrhs; j++) {
            double sum = b[k * nrhs + j];
            for (i = k + 1; i < n; i++) sum -= a[k * n + i] * b[i * nrhs + j];
            b[k * nrhs + j] = sum / a[k * n + k];
        }
    return 1;
}

int expm(int n, const double *a, double *result) {
    double scaled[EXPM_MAX * EXPM_MAX], power[EXPM_MAX * EXPM_MAX], next[EXPM_MAX * EXPM_MAX];
    double denominator[EXPM_MAX * EXPM_MAX];
    double norm;
    int squarings = 0, i, k;
    if (n > EXPM_MAX) return 0;
    norm = norm1(n, a);
    if (!isfinite(norm)) return 0;
    /* log2(norm) - log2(0.5) stays finite where norm / 0.5 would overflow, so the cast is
     * defined (at most 1026); ldexp scales without forming 2^squarings, which overflows */
    if (norm > SCALED_NORM) squarings = (int)ceil(log2(norm) - log2(SCALED_NORM));
    for (i = 0; i < n * n; i++) scaled[i] = ldexp(a[i], -squarings);
    for (i = 0; i < n * n; i++) power[i] = result[i] = denominator[i] = (i % (n + 1) == 0) ? 1.0 : 0.0;
    for (k = 1; k <= 6; k++) {
        multiply(n, power, scaled, next);
        memcpy(power, next, sizeof(double) * n * n);
        for (i = 0; i < n * n; i++) {
            result[i] += PADE6[k] * power[i];
            denominator[i] += (k % 2 ? -PADE6[k] : PADE6[k]) * power[i];
        }
    }
    if (!lu_solve(n, denominator, result, n)) return 0;
    for (k = 0; k < squarings; k++) {
        multiply(n, result, result, next);
        memcpy(result, next, sizeof(double) * n * n);
    }
    for (i = 0; i < n * n; i++)
        if (!isfinite(result[i])) return 0;
    return 1;
}

int cholesky(int n, double *a) {
    int i, j, k;
    for (j = 0; j < n; j++) {
        double diagonal = a[j * n + j];
        for (k = 0; k < j; k++) diagonal -= a[j * n + k] * a[j * n + k];
        if (!(diagonal > 0.0)) return 0;
        a[j * n + j] = sqrt(diagonal);
        for (i = j + 1; i < n; i++) {
            double sum = a[i * n + j];
            for (k = 0; k < j; k++) sum -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = sum / a[j * n + j];
        }
    }
    return 1;
}

void cholesky_solve(int n, const double *l, double *b) {
    int i, k;
    for (i = 0; i < n; i++) {
        double sum = b[i];
        for (k = 0; k < i; k++) sum -= l[i * n + k] * b[k];
        b[i] = sum / l[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {
        double sum = b[i];
        for (k = i + 1; k < n; k++) sum -= l[k * n + i] * b[k];
        b[i] = sum / l[i * n + i];
    }
}

/* Cyclic Jacobi: each rotation zeroes a[p][q]; sweeps until the off-diagonal part is at
 * rounding level (Golub and Van Loan, section 8.5). */
void symmetric_eigenvalues(int n, double *a, double *eigenvalues) {
    int sweep, p, q, k, i, j;
    for (sweep = 0; sweep < 100; sweep++) {
        double off = 0.0, total = 0.0;
        for (p = 0; p < n; p++)
            for (q = 0; q < n; q++) {
                total += a[p * n + q] * a[p * n + q];
                if (p != q) off += a[p * n + q] * a[p * n + q];
            }
        if (!(off > 1e-30 * total)) break;
        for (p = 0; p < n - 1; p++)
            for (q = p + 1; q < n; q++) {
                double apq = a[p * n + q], theta, t, c, s;
                if (apq == 0.0) continue;
                theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (k = 0; k < n; k++) { /* columns p and q */
                    double akp = a[k * n + p], akq = a[k * n + q];
                    a[k * n + p] = c * akp - s * akq, a[k * n + q] = s * akp + c * akq;
                }
                for (k = 0; k < n; k++) { /* rows p and q */
                    double apk = a[p * n + k], aqk = a[q * n + k];
                    a[p * n + k] = c * apk - s * aqk, a[q * n + k] = s * apk + c * aqk;
                }
            }
    }
    for (i = 0; i < n; i++) eigenvalues[i] = a[i * n + i];
    for (i = 1; i < n; i++) /* insertion sort, ascending */
        for (j = i; j > 0 && eigenvalues[j] < eigenvalues[j - 1]; j--) {
            double swap = eigenvalues[j];
            eigenvalues[j] = eigenvalues[j - 1], eigenvalues[j - 1] = swap;
        }
}
