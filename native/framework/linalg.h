/* Small dense linear algebra on row-major matrices: what the models need, nothing more. */
#ifndef FLEXLINK_LINALG_H
#define FLEXLINK_LINALG_H

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

/* The largest matrix expm accepts: a 4-state, 1-input system augmented with its input. */
#define EXPM_MAX 5

/* exp(a) for an n x n matrix, n <= EXPM_MAX, by Pade(6,6) with scaling and squaring: the
 * algorithm of flexlink.runtime.linear.expm. Returns 0 when a pivot vanishes or the result
 * is not finite. */
int expm(int n, const double *a, double *result);

/* Solves a x = b in place (b becomes x) for nrhs right-hand sides by LU with partial
 * pivoting; a is destroyed. Returns 0 for a singular matrix. */
int lu_solve(int n, double *a, double *b, int nrhs);

/* Cholesky factor of a symmetric positive definite matrix, in place (lower triangle).
 * Returns 0 when the matrix is not positive definite. */
int cholesky(int n, double *a);

/* Solves l l^T x = b in place with the factor from cholesky. */
void cholesky_solve(int n, const double *l, double *b);

/* The eigenvalues of a symmetric n x n matrix (n <= SYMMETRIC_MAX), ascending, by cyclic
 * Jacobi rotations; a is destroyed. For diagnostics, not for speed. */
#define SYMMETRIC_MAX 16
void symmetric_eigenvalues(int n, double *a, double *eigenvalues);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif
