"""TLFM, AMM dynamics with the untruncated kinetic energy of the same assumed-mode kinematics.

The first-order model (amm_dynamics) keeps B(q) to first order in the deflections, as the
De Luca-Siciliano closed form does; that B stops being positive definite once the deflections
grow. Here nothing is dropped: T = 1/2 sum over every mass element of |v|^2, plus the hub and
payload rotations, for exactly the kinematics of amm.py (the linearised slope rotation E1
included). B(q) is then a sum of J^T J terms, positive definite for every configuration.

Every point of a link, written in link 1's frame (the one turning with theta1), is

    r(x, q) = sum_a P_a(q) psi_a(x)

over a few fixed functions psi of the position x along the link:
    link 1:  psi = (x, phi1_1, ..., phi1_n1),        P = (e_x, delta1_i e_y)
    link 2:  psi = (1, x, phi2_1, ..., phi2_n2),     P = (c, m1, delta2_i m2)
with c = (l1, w1e), m1 = E1 R(theta2) e_x, m2 = E1 R(theta2) e_y. Hub 2 is link 2's point
x = 0 and the payload its point x = l2, so they are point masses in link 2's sums. The mass
distribution enters only through the Gram matrices G = int psi psi^T dm (constant, from the
modal integrals and the normalisation: int rho phi phi^T = rho l I - M a a^T - J b b^T).

With the frame turning at theta1', the velocity is v = sum_a (theta1' J P_a + P_a') psi_a
(J the 90-degree rotation), so its column for q_dot_k is Q_k,a = J P_a [k = theta1] +
dP_a/dq_k, and the acceleration at q_ddot = 0 is A_a = -theta1'^2 P_a + 2 theta1' J P_a' +
P_a''(q_ddot = 0). Lagrange's equations of a mass element read J^T (J q_ddot + J_dot q_dot),
so, summed with the weights G,

    B(q) = sum_links Q^T (G x I2) Q + B_rot,    h(q, q_dot) = sum_links Q^T (G x I2) A,

where B_rot = J_h1 e1 e1^T + J_h2 g2 g2^T + J_p gp gp^T is constant (g2 = (1, 1, b1, 0),
gp = (1, 1, b1, b2): the hub-2 and payload rotation rates are constant combinations of
q_dot, so they add nothing to h). This h is the Christoffel form of B (tests check both
against a sympy Lagrangian).
"""
from __future__ import annotations

import math

import numpy as np

from .amm_dynamics import Coordinates, MassMatrixError, modal_stiffness_damping
from .amm_modes import LinkModes


def _gram_link1(link1: LinkModes) -> np.ndarray:
    """int psi psi^T rho1 dx over link 1 for psi = (x, phi1)."""
    n1, l1, rho1 = link1.count, link1.length, link1.density
    a, b = link1.tip_value, link1.tip_slope
    g = np.zeros((1 + n1, 1 + n1))
    g[0, 0] = rho1 * l1**3 / 3
    g[0, 1:] = g[1:, 0] = link1.moment_integral
    g[1:, 1:] = (rho1 * l1 * np.eye(n1) - link1.tip.mass * np.outer(a, a)
                 - link1.tip.inertia * np.outer(b, b))
    return g


def _gram_link2(link2: LinkModes, hub2_mass: float) -> np.ndarray:
    """int psi psi^T dm over link 2, hub 2 (x = 0) and the payload (x = l2), psi = (1, x,
    phi2); the payload is link 2's tip body (mass m_p, inertia J_p)."""
    n2, l2, rho2 = link2.count, link2.length, link2.density
    m_p, j_p = link2.tip.mass, link2.tip.inertia
    a, b = link2.tip_value, link2.tip_slope
    g = np.zeros((2 + n2, 2 + n2))
    g[0, 0] = rho2 * l2 + hub2_mass + m_p
    g[0, 1] = g[1, 0] = rho2 * l2**2 / 2 + m_p * l2
    g[1, 1] = rho2 * l2**3 / 3 + m_p * l2**2
    g[0, 2:] = g[2:, 0] = link2.mass_integral + m_p * a
    g[1, 2:] = g[2:, 1] = link2.moment_integral + m_p * l2 * a
    g[2:, 2:] = rho2 * l2 * np.eye(n2) - j_p * np.outer(b, b)  # int rho2 phi phi^T + m_p a a^T
    return g


class UntruncatedDynamics(Coordinates):
    """B(q), h(q, q_dot), K, D and the right-hand side of the untruncated kinetic energy.

    Offers what the model uses of amm_dynamics.Dynamics: n, flex1, flex2, stiffness,
    damping, inertia, coriolis, rhs, derivative, energy and observation."""

    def __init__(self, p: dict[str, float], link1: LinkModes, link2: LinkModes,
                 damping_ratio: float):
        super().__init__(link1, link2)
        n1, n2, n = link1.count, link2.count, self.n
        self.l1 = link1.length
        self.a1, self.b1 = link1.tip_value, link1.tip_slope
        self.stiffness, self.damping = modal_stiffness_damping(link1, link2, damping_ratio)
        # rows of Q and A: link 1's (basis a, component c) at 2a + c, then link 2's
        self.o2 = 2 * (1 + n1)
        self.rows = self.o2 + 2 * (2 + n2)
        weights = np.zeros((self.rows, self.rows))
        weights[:self.o2, :self.o2] = np.kron(_gram_link1(link1), np.eye(2))
        weights[self.o2:, self.o2:] = np.kron(_gram_link2(link2, p["hub2_mass"]), np.eye(2))
        self.weights = weights
        g2 = np.zeros(n)
        g2[:2] = 1.0
        g2[self.flex1] = self.b1
        gp = g2.copy()
        gp[self.flex2] = link2.tip_slope
        e1 = np.zeros(n)
        e1[0] = 1.0
        self.b_rot = (p["hub1_inertia"] * np.outer(e1, e1) + p["hub2_inertia"] * np.outer(g2, g2)
                      + p["payload_inertia"] * np.outer(gp, gp))
        self.a1_list, self.b1_list = self.a1.tolist(), self.b1.tolist()

    def velocity_basis(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Q, A): the velocity columns and the acceleration at q_ddot = 0 over the rows.

        Written in plain Python floats, row by row: at this size that is several times
        faster than numpy slicing."""
        n, l1 = self.n, self.l1
        n1 = self.flex1.stop - 2
        yl = y.tolist()
        d1, d2 = yl[2:2 + n1], yl[2 + n1:n]
        d1_dot, d2_dot = yl[n + 2:n + 2 + n1], yl[n + 2 + n1:]
        a1, b1 = self.a1_list, self.b1_list
        th1_dot, th_sum = yl[n], yl[n] + yl[n + 1]
        w1e = e = w1e_dot = e_dot = 0.0
        for a, b, d, d_dot in zip(a1, b1, d1, d1_dot):
            w1e += a * d
            e += b * d
            w1e_dot += a * d_dot
            e_dot += b * d_dot
        c, s = math.cos(yl[1]), math.sin(yl[1])
        m1 = (c - e * s, s + e * c)      # E1 R(theta2) e_x
        m2 = (-m1[1], m1[0])             # E1 R(theta2) e_y = J m1
        r1, r2 = (c, s), (-s, c)
        zeros = [0.0] * n
        th1_2, sum_2 = th1_dot * th1_dot, th_sum * th_sum
        # link 1: basis x, then its modes
        rows = [zeros, [1.0] + zeros[1:]]
        acc = [-th1_2, 0.0]
        for i in range(n1):
            x_row, y_row = zeros.copy(), zeros.copy()
            x_row[0] = -d1[i]
            y_row[2 + i] = 1.0
            rows += [x_row, y_row]
            acc += [-2.0 * th1_dot * d1_dot[i], -th1_2 * d1[i]]
        # link 2: basis 1 (joint 2 at c = (l1, w1e)), basis x, then its modes
        rows += [[-w1e] + zeros[1:], [l1, 0.0] + a1 + zeros[2 + n1:]]
        acc += [-th1_2 * l1 - 2.0 * th1_dot * w1e_dot, -th1_2 * w1e]
        for k in range(2):
            rows.append([m2[k], m2[k]] + [r2[k] * b for b in b1] + zeros[2 + n1:])
            acc.append(-sum_2 * m1[k] - 2.0 * e_dot * th_sum * r1[k])
        for i in range(len(d2)):
            for k in range(2):
                row = [-d2[i] * m1[k]] * 2 + [-d2[i] * b * r1[k] for b in b1] + zeros[2 + n1:]
                row[2 + n1 + i] = m2[k]
                rows.append(row)
                acc.append(-d2[i] * (sum_2 * m2[k] + 2.0 * e_dot * th_sum * r2[k])
                           - 2.0 * d2_dot[i] * (th_sum * m1[k] + e_dot * r1[k]))
        return np.array(rows), np.array(acc)

    def _inertia_and_h(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        big_q, acc = self.velocity_basis(y)
        weighted = self.weights @ big_q
        return big_q.T @ weighted + self.b_rot, weighted.T @ acc

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """B(q) of the untruncated kinetic energy."""
        return self._inertia_and_h(np.concatenate([q, np.zeros(self.n)]))[0]

    def coriolis(self, y: np.ndarray) -> np.ndarray:
        """h(q, q_dot) of that B."""
        return self._inertia_and_h(np.asarray(y, dtype=float))[1]

    def rhs(self, y: np.ndarray, generalized_force: np.ndarray) -> np.ndarray:
        """y' for y = (q, q_dot); generalized_force = (tau1, tau2, 0, ...)."""
        return np.asarray(self.derivative(np.asarray(y, dtype=float), generalized_force))

    def derivative(self, y: np.ndarray, generalized_force) -> np.ndarray:
        n = self.n
        if not math.isfinite(float(y.sum())):  # a diverged trial: let the integrator reject it
            return np.full(2 * n, math.nan)
        b, h = self._inertia_and_h(y)
        force = np.asarray(generalized_force, dtype=float) - h
        force[2:] -= self.stiffness * y[2:n] + self.damping * y[n + 2:]
        if not math.isfinite(float(force.sum() + b.sum())):  # overflowing forces: a
            return np.full(2 * n, math.nan)                  # non-finite trial
        try:
            np.linalg.cholesky(b)
        except np.linalg.LinAlgError:
            # positive definite in exact arithmetic; only rounding at a huge deflection or
            # an overflowing state gets here
            raise MassMatrixError("the inertia matrix B(q) is not positive definite there "
                                  "(rounding)") from None
        return y[n:].tolist() + np.linalg.solve(b, force).tolist()

    def energy(self, y: np.ndarray) -> float:
        """T + U of the untruncated model (what the equations conserve without damping)."""
        return self.observation(np.asarray(y, dtype=float))[3]

    def observation(self, y: np.ndarray) -> tuple[float, float, float, float]:
        """(w1e, slope1, w2e, energy) of the state."""
        n = self.n
        with np.errstate(all="ignore"):  # an overflowing state reports inf, not a warning
            q_dot = y[n:]
            b = self.inertia(y[:n])
            delta = y[2:n]
            energy = 0.5 * float(q_dot @ b @ q_dot) + 0.5 * float(self.stiffness @ delta**2)
        return (float(self.a1 @ y[self.flex1]), float(self.b1 @ y[self.flex1]),
                float(self.link2.tip_value @ y[self.flex2]), energy)
