"""Clamped-mass Euler-Bernoulli beam modes of one flexible link (thesis section 2.5.3).

A link of length l, linear density rho and flexural rigidity EI is clamped at its joint and
carries a rigid tip body of mass M and inertia J. With w(x, t) = phi(x) exp(i omega t) and
beta^4 = omega^2 rho / EI (equation 2.47), the clamped root (2.40) gives

    phi(x) = C1 (sin bx - sinh bx) + C2 (cos bx - cosh bx)            (2.44, b = beta)

and the tip moment and shear balances (2.41, 2.42; the thesis's "d2/dt2 of the curvature" in
2.41 is the tip slope) are, for a harmonic motion,

    EI phi''(l)  =  J omega^2 phi'(l)
    EI phi'''(l) = -M omega^2 phi(l).

A nonzero (C1, C2) needs det F(beta) = 0: the frequency equation 2.46. In z = beta l with the
dimensionless tip loads mu = M / (rho l) and kappa = J / (rho l^3) it reads

    (1 + cos z cosh z) - mu z (sin z cosh z - cos z sinh z)
        - kappa z^3 (sin z cosh z + cos z sinh z) + mu kappa z^4 (1 - cos z cosh z) = 0.

We divide it by cosh z (no overflow) and by 1 + mu z + kappa z^3 + mu kappa z^4 (order one),
bracket its first roots on a fine grid and bisect each bracket to full double precision.

Normalisation (that of the De Luca-Siciliano worked example; the thesis's "integral of phi^2 = l" does not reproduce the
printed matrices): mass-weighted including the tip body,

    int_0^l rho phi_j phi_k dx + M phi_j(l) phi_k(l) + J phi_j'(l) phi_k'(l) = rho l delta_jk,

with the sign chosen so that int rho phi dx > 0. The modes are then orthogonal with this
weight and in stiffness, int EI phi_j'' phi_k'' dx = omega_j^2 rho l delta_jk, so phi is
dimensionless and the modal coordinate delta is a length (m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError

MAX_MODES = 3
# Adding tip mass or inertia only lowers the eigenvalues, so the n-th root lies below the
# n-th root of the clamped-free beam, (2n - 1) pi / 2 approximately: (n + 1) pi is safe.
GRID_POINTS_PER_PI = 2000
QUADRATURE_POINTS = 64
# The residual at a bisected root is at rounding level; this bound catches a sign change
# that is a pole or a jump rather than a root.
ROOT_RESIDUAL_LIMIT = 1e-9


class ModeError(ParameterError):
    """The frequency equation of a link could not be solved for its modes."""


@dataclass(frozen=True)
class TipBody:
    mass: float     # M_L, kg
    inertia: float  # J_L about the link tip, kg m^2


@dataclass(frozen=True)
class LinkModes:
    """The first n normalised modes of one link and the modal constants the dynamics need.

    Arrays have one entry per mode. Integrals are over the bare link (the tip body is added
    by the dynamics where it belongs).
    """

    length: float
    density: float
    rigidity: float
    tip: TipBody
    z: np.ndarray              # beta l, the roots of the frequency equation
    c1: np.ndarray             # eigenfunction coefficients after normalisation
    c2: np.ndarray
    tip_value: np.ndarray      # phi(l)
    tip_slope: np.ndarray      # phi'(l), 1/m
    mass_integral: np.ndarray  # int rho phi dx, kg
    moment_integral: np.ndarray  # int rho x phi dx, kg m

    @property
    def count(self) -> int:
        return len(self.z)

    @property
    def beta(self) -> np.ndarray:
        return self.z / self.length

    @property
    def omega(self) -> np.ndarray:
        """Natural frequencies of the clamped-mass link, rad/s (equation 2.47)."""
        return self.beta**2 * math.sqrt(self.rigidity / self.density)

    @property
    def modal_mass(self) -> float:
        return self.density * self.length

    def shape(self, x: np.ndarray, derivative: int = 0) -> np.ndarray:
        """phi_j^(derivative)(x) for every mode j: array (modes, len(x))."""
        return _shape(self.beta[:, None], self.c1[:, None], self.c2[:, None],
                      np.asarray(x, dtype=float)[None, :], derivative)


def _shape(beta, c1, c2, x, derivative):
    bx = beta * x
    s, c, sh, ch = np.sin(bx), np.cos(bx), np.sinh(bx), np.cosh(bx)
    # derivatives of (sin - sinh) and (cos - cosh), in cycles of four
    first = ((s - sh), (c - ch), (-s - sh), (-c - ch))[derivative]
    second = ((c - ch), (-s - sh), (-c - ch), (s - sh))[derivative]
    return beta**derivative * (c1 * first + c2 * second)


def frequency_residual(z, mu: float, kappa: float):
    """Equation 2.46 divided by cosh z (1 + mu z + kappa z^3 + mu kappa z^4); z = beta l."""
    z = np.asarray(z, dtype=float)
    s, c, t, sech = np.sin(z), np.cos(z), np.tanh(z), 1.0 / np.cosh(z)
    value = ((sech + c) - mu * z * (s - c * t) - kappa * z**3 * (s + c * t)
             + mu * kappa * z**4 * (sech - c))
    return value / (1.0 + mu * z + kappa * z**3 + mu * kappa * z**4)


def boundary_matrix(z: float, mu: float, kappa: float) -> np.ndarray:
    """F(beta) of the tip conditions acting on (C1, C2), rows scaled by beta^2 and beta^3:
    row 0 is phi'' - (J beta^4 / rho) phi', row 1 is phi''' + (M beta^4 / rho) phi, at x = l."""
    s, c, sh, ch = math.sin(z), math.cos(z), math.sinh(z), math.cosh(z)
    k3, mz = kappa * z**3, mu * z
    return np.array([[-(s + sh) - k3 * (c - ch), -(c + ch) + k3 * (s + sh)],
                     [-(c + ch) + mz * (s - sh), (s - sh) + mz * (c - ch)]])


def bisect(f, lo: float, hi: float) -> float:
    """A root of f in [lo, hi] where f changes sign, to full double precision.

    Bisection, not Brent: it is plain, cannot leave the bracket, and 60 halvings are cheap
    here (it runs once per model construction)."""
    f_lo = f(lo)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        f_mid = f(mid)
        if f_mid == 0.0:
            return mid
        if (f_mid < 0.0) == (f_lo < 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def frequency_roots(count: int, mu: float, kappa: float, link: str = "link") -> np.ndarray:
    """The first `count` positive roots z = beta l of equation 2.46."""
    z_max = (count + 1) * math.pi
    grid = np.linspace(z_max / (GRID_POINTS_PER_PI * (count + 1)), z_max,
                       GRID_POINTS_PER_PI * (count + 1))
    with np.errstate(all="ignore"):
        values = frequency_residual(grid, mu, kappa)
    if not np.all(np.isfinite(values)):
        raise ModeError(f"{link}_length/{link}_density and the tip loads", (mu, kappa),
                        "the frequency equation 2.46 is not finite on [0, (n+1) pi] for these "
                        "dimensionless tip mass and inertia (M/(rho l), J/(rho l^3))")
    brackets = np.nonzero(np.signbit(values[:-1]) != np.signbit(values[1:]))[0][:count]
    if len(brackets) < count:
        raise ModeError(f"modes_{link}", count,
                        f"only {len(brackets)} roots of the frequency equation 2.46 found "
                        f"below z = {z_max:.3f}")
    roots = []
    for index in brackets:
        root = bisect(lambda z: float(frequency_residual(z, mu, kappa)), grid[index],
                      grid[index + 1])
        residual = abs(float(frequency_residual(root, mu, kappa)))
        if not residual <= ROOT_RESIDUAL_LIMIT:
            raise ModeError(f"modes_{link}", count,
                            f"the sign change of equation 2.46 near z = {root!r} is not a root "
                            f"(residual {residual:.3g})")
        roots.append(root)
    return np.array(roots)


def link_modes(count: int, length: float, density: float, rigidity: float, tip: TipBody,
               link: str = "link") -> LinkModes:
    """Roots, normalised eigenfunctions and modal constants of one clamped-mass link."""
    mu = tip.mass / (density * length)
    kappa = tip.inertia / (density * length**3)
    z = frequency_roots(count, mu, kappa, link)
    nodes, weights = np.polynomial.legendre.leggauss(QUADRATURE_POINTS)
    x = 0.5 * length * (nodes + 1.0)
    w = 0.5 * length * weights
    c1, c2 = [], []
    for root in z:
        f = boundary_matrix(root, mu, kappa)
        row = f[0] if abs(f[0]).sum() >= abs(f[1]).sum() else f[1]
        raw = np.array([row[1], -row[0]])  # null vector of the better-conditioned row
        beta = np.array([[root / length]])
        phi = _shape(beta, raw[0], raw[1], x[None, :], 0)[0]
        tip_value = _shape(beta, raw[0], raw[1], np.array([[length]]), 0)[0, 0]
        tip_slope = _shape(beta, raw[0], raw[1], np.array([[length]]), 1)[0, 0]
        norm2 = (density * (w @ phi**2) + tip.mass * tip_value**2
                 + tip.inertia * tip_slope**2) / (density * length)
        scale = 1.0 / math.sqrt(norm2)
        if density * (w @ phi) < 0.0:
            scale = -scale
        c1.append(raw[0] * scale)
        c2.append(raw[1] * scale)
    c1, c2 = np.array(c1), np.array(c2)
    beta = (z / length)[:, None]
    phi = _shape(beta, c1[:, None], c2[:, None], x[None, :], 0)
    end = np.array([[length]])
    return LinkModes(
        length=length, density=density, rigidity=rigidity, tip=tip, z=z, c1=c1, c2=c2,
        tip_value=_shape(beta, c1[:, None], c2[:, None], end, 0)[:, 0],
        tip_slope=_shape(beta, c1[:, None], c2[:, None], end, 1)[:, 0],
        mass_integral=density * (phi @ w),
        moment_integral=density * (phi @ (w * x)),
    )
