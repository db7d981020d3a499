"""Independent derivations for the AMM tests (not imported by the model).

`lagrangian_model` rebuilds B(q) and h(q, q_dot) with sympy straight from the kinematics of
thesis section 2.5.2: positions of every point of both links, both hubs and the payload, their
velocities by differentiation, the kinetic energy with the modal integrals substituted
(computed here by adaptive quadrature, scipy.integrate.quad, on the mode shapes), B as the
Hessian of T in q_dot, the De Luca-Siciliano truncation to first order in delta (the terms of
degree 0 and 1 in the deflections), and h from B by complex-step differentiation (Christoffel
symbols), for the truncated and the untruncated B.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import sympy as sp
from scipy.integrate import quad


def _integral(link, powers_x: int, modes: tuple[int, ...]) -> float:
    """int_0^l rho x^p prod phi_j(x) dx by adaptive quadrature."""
    def integrand(x):
        value = link.density * x**powers_x
        for j in modes:
            value *= link.shape(np.array([x]))[j, 0]
        return value
    return quad(integrand, 0.0, link.length, epsabs=1e-15, epsrel=1e-13, limit=200)[0]


def _integrate_over_link(expression, x, shape_symbols, link):
    """Replace each monomial x^p prod F_j of a polynomial by its rho-weighted integral."""
    poly = sp.Poly(sp.expand(expression), x, *shape_symbols)
    total = 0
    for powers, coefficient in poly.terms():
        modes = tuple(itertools.chain.from_iterable([j] * k for j, k in enumerate(powers[1:])))
        total += coefficient * _integral(link, powers[0], modes)
    return total


def rotation(angle):
    return sp.Matrix([[sp.cos(angle), -sp.sin(angle)], [sp.sin(angle), sp.cos(angle)]])


@dataclass
class LagrangianModel:
    inertia_truncated: object    # f(q) -> B, first order in delta
    inertia_full: object         # f(q) -> B of the untruncated kinetic energy
    n: int


def lagrangian_model(p: dict, link1, link2) -> LagrangianModel:
    n1, n2 = link1.count, link2.count
    n = 2 + n1 + n2
    q = sp.symbols(f"q0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    th1, th2 = q[0], q[1]
    d1, d2 = q[2:2 + n1], q[2 + n1:]
    x = sp.Symbol("x")
    f1 = sp.symbols(f"F1_0:{n1}")
    f2 = sp.symbols(f"F2_0:{n2}")
    end1, end2 = np.array([link1.length]), np.array([link2.length])
    a, b = link1.shape(end1, 0)[:, 0].tolist(), link1.shape(end1, 1)[:, 0].tolist()
    a2, b2 = link2.shape(end2, 0)[:, 0].tolist(), link2.shape(end2, 1)[:, 0].tolist()
    l1, l2 = link1.length, link2.length

    def velocity(position):
        return sp.Matrix([sum(sp.diff(c, qk) * qdk for qk, qdk in zip(q, qd)) for c in position])

    def speed2(position):
        # T does not depend on theta1 (rotating the whole arm changes no speed), so the
        # velocity is evaluated at theta1 = 0 to keep the expressions small
        v = velocity(position).subs(th1, 0)
        return sp.expand((v.T * v)[0, 0])

    def angular_rate(angle):
        return sum(sp.diff(angle, qk) * qdk for qk, qdk in zip(q, qd))

    w1 = sum(fj * dj for fj, dj in zip(f1, d1))
    w1e = sum(aj * dj for aj, dj in zip(a, d1))
    e1 = sum(bj * dj for bj, dj in zip(b, d1))
    w2 = sum(fj * dj for fj, dj in zip(f2, d2))
    e2 = sum(bj * dj for bj, dj in zip(b2, d2))
    r1 = rotation(th1)
    slope = sp.Matrix([[1, -e1], [e1, 1]])  # the linearised E1 of equation 2.27
    p1 = r1 * sp.Matrix([x, w1])                                     # (2.28)
    r2 = r1 * sp.Matrix([l1, w1e])
    p2 = r2 + r1 * slope * rotation(th2) * sp.Matrix([x, w2])        # (2.30)
    r3 = p2.subs({x: l2, **{fj: aj for fj, aj in zip(f2, a2)}})
    hub2_angle = th1 + e1 + th2
    payload_angle = hub2_angle + e2
    kinetic2 = (_integrate_over_link(speed2(p1), x, f1, link1)
                + _integrate_over_link(speed2(p2), x, f2, link2)
                + p["hub1_inertia"] * qd[0] ** 2
                + p["hub2_mass"] * speed2(r2) + p["hub2_inertia"] * angular_rate(hub2_angle) ** 2
                + p["payload_mass"] * speed2(r3)
                + p["payload_inertia"] * angular_rate(payload_angle) ** 2)
    kinetic2 = sp.expand(kinetic2)
    # B is the Hessian of T in q_dot: each first derivative once, each entry once (B is symmetric)
    slopes = [sp.diff(kinetic2, qdi) for qdi in qd]
    upper = {(i, j): sp.diff(slopes[i], qd[j]) / 2 for i in range(n) for j in range(i, n)}
    full = sp.Matrix(n, n, lambda i, j: upper[min(i, j), max(i, j)])
    # De Luca-Siciliano: keep B to first order in the deflections (each entry is a sum of
    # monomials: keep those of total degree 0 or 1 in them)
    deflections = set(q[2:])

    def degree(term) -> int:
        powers = term.as_powers_dict()
        if any(base.has(*deflections) and base not in deflections for base in powers):
            raise ValueError(f"a deflection inside {term}: B is not polynomial in them")
        return sum(power for base, power in powers.items() if base in deflections)

    def first_order(entry):
        return sp.Add(*(term for term in sp.Add.make_args(sp.expand(entry)) if degree(term) <= 1))

    truncated = full.applyfunc(first_order)
    return LagrangianModel(
        inertia_truncated=sp.lambdify([q], truncated, "numpy"),
        inertia_full=sp.lambdify([q], full, "numpy"),
        n=n,
    )


COMPLEX_STEP = 1e-30


def inertia_derivatives(model: LagrangianModel, q, truncated: bool = True) -> np.ndarray:
    """[dB/dq_k for every k] by complex-step differentiation of the lambdified sympy B:
    Im B(q + i s e_k) / s is exact to rounding for an analytic B (no subtraction)."""
    inertia = model.inertia_truncated if truncated else model.inertia_full
    q = np.asarray(q, dtype=complex)
    steps = COMPLEX_STEP * 1j * np.eye(len(q))
    return np.array([np.array(inertia(q + step), dtype=complex).imag / COMPLEX_STEP
                     for step in steps])


def christoffel_h(model: LagrangianModel, q, q_dot, truncated: bool = True) -> np.ndarray:
    """h_i = sum_jk 1/2 (dB_ij/dq_k + dB_ik/dq_j - dB_jk/dq_i) q_dot_j q_dot_k."""
    db = inertia_derivatives(model, q, truncated)  # db[k, i, j] = dB_ij / dq_k
    gamma = 0.5 * (np.einsum("kij->ijk", db) + np.einsum("jik->ijk", db)
                   - np.einsum("ijk->ijk", db))
    return np.einsum("ijk,j,k->i", gamma, q_dot, q_dot)
