"""TLFM, AMM dynamics, first order in the deflections (De Luca and Siciliano, IEEE Trans.
SMC 21(4), 1991): B(q), h(q, q_dot) and the right-hand side y' = f(y, tau). The kinematics
and the coordinates q = (theta1, theta2, delta_1, delta_2) are described in amm.py.

Inertia matrix, kept to first order in delta (De Luca-Siciliano). Writing the kinetic
energy out and dropping every term of second order in delta leaves

    B(q) = B0 + X + X^T,  X = P U^T + T1 W^T

with constant N-vectors (a = phi_1(l1), b = phi_1'(l1), sigma2 = int rho2 phi2 + m_p phi2(l2))
    P  = [l1, 0, a, 0]   (P.q_dot: transverse speed of joint 2 in link 1's frame)
    Om = [1, 1, b, 0]    (Om.q_dot = Omega)
    S2 = [0, 0, 0, sigma2],  Th = [1, 1, 0, 0],  T1 = [1, 0, 0, 0]
and, with c, s = cos, sin(theta2), w = a.delta1, e = b.delta1, ws = sigma2.delta2 and
s2 = rho2 l2^2 / 2 + m_p l2 (first moment of link 2 and payload about joint 2),
    U = (c s2 - s ws) Om + (c - s e) S2 - s e s2 Th,   W = s w (s2 Om + S2).
B0 holds the rigid inertias, the rigid-flexible couplings and the flexible blocks; with the
mass-weighted normalisation the flexible block of each link alone is rho_i l_i I (see
`constant_inertia`). B is thus a constant plus cos/sin(theta2) terms plus terms linear in
delta, all of them multiplied by sin(theta2).

Coriolis and centrifugal terms from T = 1/2 q_dot^T B q_dot with that B (Christoffel
symbols, written as h = B_dot q_dot - 1/2 d/dq (q_dot^T B q_dot)):

    h = P (U_dot.q_dot) + (P.q_dot) U_dot + T1 (W_dot.q_dot) + theta1' W_dot
        - (P.q_dot) d/dq (U.q_dot) - theta1' d/dq (W.q_dot),

where the vectors U_dot, W_dot and the gradients are again combinations of the constant
vectors above with scalar coefficients (see `Dynamics.coriolis`). Potential energy U_el =
1/2 delta^T K delta with K = diag(omega_ij^2 rho_i l_i); damping D = diag(2 zeta omega_ij
rho_i l_i). The printed D = 0.1 sqrt(K) is zeta = 0.05 / sqrt(rho l) = 0.1581 for every mode
(rho_i l_i = 0.1 kg for both links).

Solving B q_ddot = tau - h - K delta - D delta_dot (Dynamics.rhs): P and T1 vanish on link
2's modes, so B's block there is the constant rho2 l2 I, coupled to the other coordinates
only through a rank-2 matrix. A Cholesky factorisation with link 2's modes ordered first
therefore factors that block exactly as sqrt(rho2 l2) I and leaves a (2 + n1)-square Schur
complement, itself a constant plus six symmetric outer products of the constant vectors with
scalar weights, which is factored (Cholesky) in plain Python floats (see
`Dynamics._reduced_constants`). The energy T = 1/2 q_dot^T B q_dot + U_el uses the same
structure: q_dot^T B0 q_dot + 2 (P.q_dot)(U.q_dot) + 2 (T1.q_dot)(W.q_dot).
"""
from __future__ import annotations

import math

import numpy as np

from .amm_modes import MAX_MODES, LinkModes
from .rk import StageFailure


class Coordinates:
    """The generalised coordinates q = (theta1, theta2, link 1's modes, link 2's modes) that
    both inertia models share: n, and where each link's modes sit in q."""

    def __init__(self, link1: LinkModes, link2: LinkModes):
        self.link1, self.link2 = link1, link2
        self.n = 2 + link1.count + link2.count
        self.flex1 = slice(2, 2 + link1.count)
        self.flex2 = slice(2 + link1.count, self.n)


class Dynamics(Coordinates):
    """B(q), h(q, q_dot), K, D and the right-hand side on precomputed modal constants."""

    def __init__(self, p: dict[str, float], link1: LinkModes, link2: LinkModes,
                 damping_ratio: float):
        super().__init__(link1, link2)
        n = self.n
        l1, l2 = link1.length, link2.length
        m_p = p["payload_mass"]
        self.l1 = l1
        # first moment of link 2 and payload about joint 2
        self.s2 = link2.density * l2**2 / 2 + m_p * l2
        a, b = link1.tip_value, link1.tip_slope
        self.sigma2 = link2.mass_integral + m_p * link2.tip_value

        def vector(theta=(0.0, 0.0), flex1=0.0, flex2=0.0):
            v = np.zeros(n)
            v[:2] = theta
            v[self.flex1] = flex1
            v[self.flex2] = flex2
            return v

        self.P = vector((l1, 0.0), flex1=a)
        self.Om = vector((1.0, 1.0), flex1=b)
        self.S2 = vector(flex2=self.sigma2)
        self.Th = vector((1.0, 1.0))
        self.T1 = vector((1.0, 0.0))
        self.E2 = vector((0.0, 1.0))
        self.A_ext = vector(flex1=a)
        self.B_ext = vector(flex1=b)
        self.basis_b = np.stack([self.Om, self.S2, self.Th])         # 3 x N
        # columns of the Coriolis basis, see coriolis()
        self.basis_h = np.stack([self.P, self.T1, self.Om, self.S2, self.Th, self.E2,
                                 self.B_ext, self.A_ext], axis=1)    # N x 8
        self.b0 = constant_inertia(p, link1, link2, self.n)
        # linear forms of the state y = (q, q_dot): w, e, ws and their rates
        forms = np.zeros((6, 2 * n))
        for row, vec in enumerate((self.A_ext, self.B_ext, self.S2)):
            forms[row, :n] = vec
            forms[row + 3, n:] = vec
        self.forms = forms
        self.stiffness, self.damping = modal_stiffness_damping(link1, link2, damping_ratio)
        elastic = np.zeros((n, 2 * n))
        elastic[2:, 2:n] = np.diag(self.stiffness)
        elastic[2:, n + 2:] = np.diag(self.damping)
        self.elastic = elastic
        # one product gives the six scalars and the elastic forces K delta + D delta_dot
        self.linear = np.vstack([forms, elastic])
        # B = b0 + sum_rc C[r, c] (v_r u_c^T + u_c v_r^T) with v = (P, T1), u = (Om, S2, Th):
        # one product of the coefficients with these precomputed symmetric outer products
        pieces = [self.b0]
        for v in (self.P, self.T1):
            for u in self.basis_b:
                outer = np.outer(v, u)
                pieces.append(outer + outer.T)
        self.inertia_pieces = np.array(pieces).reshape(len(pieces), n * n)
        self._reduced_constants(link1, link2)
        self._observation_constants(link2)

    # --- the inertia matrix and its pieces ------------------------------------------------

    def _scalars(self, y: np.ndarray):
        w, e, ws, w_dot, e_dot, ws_dot = (self.forms @ y).tolist()
        return w, e, ws, w_dot, e_dot, ws_dot

    def _b_coefficients(self, c, s, w, e, ws):
        s2 = self.s2
        return [[c * s2 - s * ws, c - s * e, -s * e * s2],  # U over (Om, S2, Th)
                [s * w * s2, s * w, 0.0]]                  # W over (Om, S2, Th)

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """B(q), first order in the deflections."""
        y = np.concatenate([q, np.zeros(self.n)])
        return self._inertia(y, math.cos(q[1]), math.sin(q[1]), *self._scalars(y)[:3])

    def _inertia(self, y, c, s, w, e, ws):
        (u_om, u_s2, u_th), (w_om, w_s2, w_th) = self._b_coefficients(c, s, w, e, ws)
        weights = np.array([1.0, u_om, u_s2, u_th, w_om, w_s2, w_th])
        return (weights @ self.inertia_pieces).reshape(self.n, self.n)

    def coriolis(self, y: np.ndarray) -> np.ndarray:
        """h(q, q_dot) of the truncated B, by the Christoffel symbols."""
        yl = np.asarray(y, dtype=float).tolist()
        c, s = math.cos(yl[1]), math.sin(yl[1])
        w, e, ws, w_dot, e_dot, ws_dot = self._scalars(y)
        return self.basis_h @ np.array(self._coriolis_coefficients(
            yl[self.n], yl[self.n + 1], c, s, w, e, ws, w_dot, e_dot, ws_dot))

    def _coriolis_coefficients(self, th1_dot, th2_dot, c, s, w, e, ws, w_dot, e_dot, ws_dot):
        """The coefficients of h over the columns of basis_h (P, T1, Om, S2, Th, E2, B_ext,
        A_ext), as Python floats."""
        s2 = self.s2
        omega = th1_dot + th2_dot + e_dot          # Om . q_dot
        sigma_dot = ws_dot                          # S2 . q_dot
        ths_dot = th1_dot + th2_dot                 # Th . q_dot
        p_dot = self.l1 * th1_dot + w_dot           # P . q_dot
        # U_dot = ua Om + ub S2 + uc Th
        ua = -s * th2_dot * s2 - c * th2_dot * ws - s * ws_dot
        ub = -s * th2_dot - c * th2_dot * e - s * e_dot
        uc = -(c * th2_dot * e + s * e_dot) * s2
        u_dot_q = ua * omega + ub * sigma_dot + uc * ths_dot
        # W = s w (s2 Om + S2): W_dot = wc (s2 Om + S2)
        wc = c * th2_dot * w + s * w_dot
        wq = s2 * omega + sigma_dot                 # (s2 Om + S2) . q_dot
        # gradients: d/dq (U.q_dot) = E2 gu - s omega S2 - s (sigma_dot + s2 ths_dot) B_ext
        #            d/dq (W.q_dot) = E2 c w wq + s wq A_ext
        gu = (-s * s2 - c * ws) * omega + (-s - c * e) * sigma_dot - c * e * s2 * ths_dot
        return (
            u_dot_q,                                          # P
            wc * wq,                                          # T1
            p_dot * ua + th1_dot * wc * s2,                   # Om
            p_dot * ub + th1_dot * wc + p_dot * s * omega,    # S2
            p_dot * uc,                                       # Th
            -p_dot * gu - th1_dot * c * w * wq,               # E2
            p_dot * s * (sigma_dot + s2 * ths_dot),           # B_ext
            -th1_dot * s * wq,                                # A_ext
        )

    # --- right-hand side and energy ----------------------------------------------------

    def _reduced_constants(self, link1: LinkModes, link2: LinkModes) -> None:
        """Precomputed arrays of the solve with link 2's modes eliminated first.

        B's block of link 2's modes is the constant m2 I (m2 = rho2 l2: P and T1 vanish
        there), and its coupling to the other coordinates r = (theta, delta1) is the rank-2
        C = v2 Om_r^T + sigma2 g^T with g = (c - s e) P_r + s w T1_r (v2: b0's joint-2
        coupling of link 2's modes). Cholesky with link 2's modes ordered first factors that
        block as sqrt(m2) I and leaves the Schur complement
            S = A - C^T C / m2
              = b0_rr - (v2.v2/m2) Om Om^T + [u_om - g_c vs] (P Om^T + Om P^T) + u_th (P Th^T
                + Th P^T) + [w_om - g_t vs] (T1 Om^T + Om T1^T) - ss (g_c^2 P P^T + g_c g_t
                (P T1^T + T1 P^T) + g_t^2 T1 T1^T)
        (u_om = c s2 - s ws, u_th = -s e s2, w_om = s w s2 as in U and W; g_c = c - s e,
        g_t = s w, vs = v2.sigma2/m2, ss = sigma2.sigma2/m2), to be factored in turn. So B x = f is solved as S x_r = f_r - C^T f_2 / m2, x_2 = (f_2 - C x_r) / m2,
        with C^T f_2 = Om_r (v2.f_2) + g (sigma2.f_2)."""
        n, r = self.n, 2 + link1.count
        self.r = r
        self.m2 = m2 = link2.modal_mass
        b0 = self.b0
        v2 = b0[self.flex2, 0].copy()
        sigma2 = np.asarray(self.sigma2, dtype=float)
        self.v2, self.sigma2_list = v2.tolist(), sigma2.tolist()
        self.vs, self.ss = float(v2 @ sigma2) / m2, float(sigma2 @ sigma2) / m2
        p_r, t1_r, om_r, th_r = self.P[:r], self.T1[:r], self.Om[:r], self.Th[:r]
        self.P_r, self.Om_r = p_r.tolist(), om_r.tolist()
        if not (np.array_equal(b0[r:, r:], m2 * np.eye(n - r))
                and np.array_equal(b0[r:, :r], np.outer(v2, om_r))):
            raise AssertionError("B0 lacks the structure the reduced solve relies on")

        def sym(u, v):
            outer = np.outer(u, v)
            return outer + outer.T

        s0 = b0[:r, :r] - float(v2 @ v2) / m2 * np.outer(om_r, om_r)
        pieces = [s0, sym(p_r, om_r), sym(p_r, th_r), sym(t1_r, om_r), np.outer(p_r, p_r),
                  sym(p_r, t1_r), np.outer(t1_r, t1_r)]
        # in the leading block of the solver's 5 x 5 layout
        size = SOLVE_SIZE
        layout = np.zeros((len(pieces), size, size))
        layout[:, :r, :r] = pieces
        # h_r over the columns of basis_h but S2 (zero on r): P, T1, Om, Th, E2, B_ext, A_ext
        columns = [0, 1, 2, 4, 5, 6, 7]
        basis_r = self.basis_h[:r, columns]                          # r x 7
        # one product of (S weights, h_r coefficients) with this block-diagonal matrix gives
        # the Schur complement S (row-major, 5 x 5 layout) and h_r + C^T f_2 / m2
        assembly = np.zeros((len(pieces) + len(columns), size * size + r))
        assembly[:len(pieces), :size * size] = layout.reshape(len(pieces), size * size)
        assembly[len(pieces):, size * size:] = basis_r.T
        self.assembly = assembly
        self._nan = (math.nan,) * (2 * n)

    def rhs(self, y: np.ndarray, generalized_force: np.ndarray) -> np.ndarray:
        """y' for y = (q, q_dot); generalized_force = (tau1, tau2, 0, ...)."""
        return np.array(self.derivative(np.asarray(y, dtype=float),
                                        np.asarray(generalized_force, dtype=float).tolist()))

    def derivative(self, y: np.ndarray, generalized_force: list[float]) -> list[float]:
        """`rhs` as a list, for a force given as a list (what the integrator stores)."""
        n, r, m2 = self.n, self.r, self.m2
        yl = y.tolist()
        if not math.isfinite(sum(yl)):  # a diverged trial: let the integrator reject it
            return self._nan
        c, s = math.cos(yl[1]), math.sin(yl[1])
        # ndarray.dot, not @: at these sizes the matmul ufunc's dispatch costs more than
        # the product (rk.py)
        linear = self.linear.dot(y).tolist()
        w, e, ws, w_dot, e_dot, ws_dot = linear[:6]
        elastic = linear[6:]                                      # K delta + D delta_dot
        h_p, h_t1, h_om, h_s2, h_th, h_e2, h_b, h_a = self._coriolis_coefficients(
            yl[n], yl[n + 1], c, s, w, e, ws, w_dot, e_dot, ws_dot)
        # link 2's modal forces f_2 = tau_2 - (K delta + D delta_dot)_2 - h_2, h_2 = h_s2 sigma2
        # (the other columns of basis_h vanish there)
        sigma2, v2 = self.sigma2_list, self.v2
        f2 = [f - el - h_s2 * sg
              for f, el, sg in zip(generalized_force[r:], elastic[r:], sigma2)]
        phi_v = phi_s = 0.0
        for f, v, sg in zip(f2, v2, sigma2):
            phi_v += v * f
            phi_s += sg * f
        phi_v, phi_s = phi_v / m2, phi_s / m2                    # v2.f_2 / m2, sigma2.f_2 / m2
        g_c, g_t = c - s * e, s * w
        s2, vs, ss = self.s2, self.vs, self.ss
        weights = [
            1.0, c * s2 - s * ws - g_c * vs, -s * e * s2, g_t * s2 - g_t * vs, -ss * g_c * g_c,
            -ss * g_c * g_t, -ss * g_t * g_t,
            h_p + g_c * phi_s, h_t1 + g_t * phi_s, h_om + phi_v, h_th, h_e2, h_b, h_a,
        ]
        if not math.isfinite(sum(weights)):  # overflowing forces: a non-finite trial, which
            return self._nan                 # must not pass for an indefinite B(q)
        assembled = np.array(weights).dot(self.assembly).tolist()
        size2 = SOLVE_SIZE * SOLVE_SIZE
        x = cholesky_solve(assembled[:size2], [
            f - el - hr for f, el, hr in zip(generalized_force, elastic, assembled[size2:])], r)
        om_x = g_x = 0.0
        for o, p, xi in zip(self.Om_r, self.P_r, x):
            om_x += o * xi
            g_x += p * xi
        g_x = g_c * g_x + g_t * x[0]                              # g.x_r (T1_r = e_0)
        return yl[n:] + x + [(f - v * om_x - sg * g_x) / m2 for f, v, sg in zip(f2, v2, sigma2)]

    def energy(self, y: np.ndarray) -> float:
        """T + U of the truncated model (what the equations conserve without damping)."""
        with np.errstate(all="ignore"):  # an overflowing state reports inf, not a warning
            return self.observation(np.asarray(y, dtype=float))[3]

    def _observation_constants(self, link2: LinkModes) -> None:
        """One product gives w1e, slope1, w2e, ws and the rates, L0^T q_dot (B0 = L0 L0^T) and
        sqrt(K) delta: T = 1/2 |L0^T q_dot|^2 + (P.q_dot)(U.q_dot) + (T1.q_dot)(W.q_dot) is
        q_dot^T B q_dot / 2 with B = B0 + X + X^T, X = P U^T + T1 W^T."""
        n = self.n
        rows = np.zeros((8 + 2 * n - 2, 2 * n))
        rows[0, self.flex1] = self.link1.tip_value
        rows[1, self.flex1] = self.link1.tip_slope
        rows[2, self.flex2] = link2.tip_value
        rows[3, :n] = self.S2
        rows[4, n:] = self.A_ext
        rows[5, n:] = self.B_ext
        rows[6, n:] = self.S2
        rows[7, n:] = self.P
        # B0 is B at theta2 = pi/2, delta = 0, hence positive definite
        rows[8:8 + n, n:] = np.linalg.cholesky(self.b0).T
        rows[8 + n:, 2:n] = np.diag(np.sqrt(self.stiffness))
        self.observation_rows = rows

    def observation(self, y: np.ndarray) -> tuple[float, float, float, float]:
        """(w1e, slope1, w2e, energy) of the state."""
        n, s2 = self.n, self.s2
        z = self.observation_rows.dot(y).tolist()
        w1e, slope1, w2e, ws, w_dot, e_dot, ws_dot, p_dot = z[:8]
        th1_dot, th2_dot = float(y[n]), float(y[n + 1])
        c, s = math.cos(float(y[1])), math.sin(float(y[1]))
        omega, ths_dot = th1_dot + th2_dot + e_dot, th1_dot + th2_dot
        u_q = (c * s2 - s * ws) * omega + (c - s * slope1) * ws_dot \
            - s * slope1 * s2 * ths_dot
        w_q = s * w1e * (s2 * omega + ws_dot)
        squares = 0.0
        for value in z[8:]:
            squares += value * value
        return w1e, slope1, w2e, 0.5 * squares + p_dot * u_q + th1_dot * w_q


def modal_stiffness_damping(link1: LinkModes, link2: LinkModes,
                            damping_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """The diagonals of K (N/m) and D (N.s/m) over the modal coordinates."""
    omega = np.concatenate([link1.omega, link2.omega])
    modal_mass = np.concatenate([np.full(link1.count, link1.modal_mass),
                                 np.full(link2.count, link2.modal_mass)])
    return omega**2 * modal_mass, 2.0 * damping_ratio * omega * modal_mass


def constant_inertia(p: dict[str, float], link1: LinkModes, link2: LinkModes, n: int) -> np.ndarray:
    """B0: the part of B(q) that depends on neither theta2 nor delta.

    Link 1's tip carries the body 'hub 2 + link 2 + payload' of mass m12 and inertia J2
    about joint 2 (the tip load of its modes); its flexible block int rho1 phi phi + m12 a a^T
    + J2 b b^T is rho1 l1 I by the normalisation, and link 2's is rho2 l2 I likewise."""
    l1, l2 = link1.length, link2.length
    rho1, rho2 = link1.density, link2.density
    m_p, j_p = p["payload_mass"], p["payload_inertia"]
    m12, j2 = link1.tip.mass, link1.tip.inertia
    a, b = link1.tip_value, link1.tip_slope
    # joint-2 coupling of link 2's modes: link, payload translation and payload rotation
    v2 = link2.moment_integral + m_p * l2 * link2.tip_value + j_p * link2.tip_slope
    f1 = slice(2, 2 + link1.count)
    f2 = slice(2 + link1.count, n)
    b0 = np.zeros((n, n))
    b0[0, 0] = p["hub1_inertia"] + rho1 * l1**3 / 3 + m12 * l1**2 + j2
    b0[0, 1] = b0[1, 0] = b0[1, 1] = j2
    b0[0, f1] = b0[f1, 0] = link1.moment_integral + m12 * l1 * a + j2 * b
    b0[1, f1] = b0[f1, 1] = j2 * b
    b0[0, f2] = b0[f2, 0] = b0[1, f2] = b0[f2, 1] = v2
    b0[f1, f1] = rho1 * l1 * np.eye(link1.count)
    b0[f1, f2] = np.outer(b, v2)
    b0[f2, f1] = b0[f1, f2].T
    b0[f2, f2] = rho2 * l2 * np.eye(link2.count)
    return b0


class MassMatrixError(StageFailure):
    """B(q) is not positive definite at the state: the integrator rejects the trial."""


SOLVE_SIZE = 2 + MAX_MODES  # the largest reduced system: theta1, theta2, link 1's modes
assert SOLVE_SIZE == 5, "cholesky_solve is written out for at most five unknowns"
_NOT_POSITIVE = "the inertia matrix B(q) is not positive definite there"


def cholesky_solve(a: list[float], r: list[float], size: int) -> list[float]:
    """Solve A x = r for a symmetric positive definite size x size A (3 <= size <= 5) by
    Cholesky factorisation A = L L^T and two triangular substitutions. `a` is a 5 x 5
    row-major list holding A in its leading block (lower triangle read), r has `size` entries.

    Written out in plain Python floats: at this size that is about seven times faster than a
    loop, and faster than numpy.linalg (whose per-call overhead dominates). L is built row by
    row, each row followed by its forward substitution, so a smaller system stops early."""
    (a00, _, _, _, _, a10, a11, _, _, _, a20, a21, a22, _, _, a30, a31, a32, a33, _,
     a40, a41, a42, a43, a44) = a
    if not a00 > 0.0:
        raise MassMatrixError(_NOT_POSITIVE)
    i0 = 1.0 / math.sqrt(a00)
    l10 = a10 * i0
    p = a11 - l10 * l10
    if not p > 0.0:
        raise MassMatrixError(_NOT_POSITIVE)
    i1 = 1.0 / math.sqrt(p)
    l20 = a20 * i0
    l21 = (a21 - l20 * l10) * i1
    p = a22 - l20 * l20 - l21 * l21
    if not p > 0.0:
        raise MassMatrixError(_NOT_POSITIVE)
    i2 = 1.0 / math.sqrt(p)
    # L y = r, then L^T x = y
    y0 = r[0] * i0
    y1 = (r[1] - l10 * y0) * i1
    y2 = (r[2] - l20 * y0 - l21 * y1) * i2
    if size == 3:
        x2 = y2 * i2
        x1 = (y1 - l21 * x2) * i1
        return [(y0 - l10 * x1 - l20 * x2) * i0, x1, x2]
    l30 = a30 * i0
    l31 = (a31 - l30 * l10) * i1
    l32 = (a32 - l30 * l20 - l31 * l21) * i2
    p = a33 - l30 * l30 - l31 * l31 - l32 * l32
    if not p > 0.0:
        raise MassMatrixError(_NOT_POSITIVE)
    i3 = 1.0 / math.sqrt(p)
    y3 = (r[3] - l30 * y0 - l31 * y1 - l32 * y2) * i3
    if size == 4:
        x3 = y3 * i3
        x2 = (y2 - l32 * x3) * i2
        x1 = (y1 - l21 * x2 - l31 * x3) * i1
        return [(y0 - l10 * x1 - l20 * x2 - l30 * x3) * i0, x1, x2, x3]
    l40 = a40 * i0
    l41 = (a41 - l40 * l10) * i1
    l42 = (a42 - l40 * l20 - l41 * l21) * i2
    l43 = (a43 - l40 * l30 - l41 * l31 - l42 * l32) * i3
    p = a44 - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    if not p > 0.0:
        raise MassMatrixError(_NOT_POSITIVE)
    i4 = 1.0 / math.sqrt(p)
    y4 = (r[4] - l40 * y0 - l41 * y1 - l42 * y2 - l43 * y3) * i4
    x4 = y4 * i4
    x3 = (y3 - l43 * x4) * i3
    x2 = (y2 - l32 * x3 - l42 * x4) * i2
    x1 = (y1 - l21 * x2 - l31 * x3 - l41 * x4) * i1
    return [(y0 - l10 * x1 - l20 * x2 - l30 * x3 - l40 * x4) * i0, x1, x2, x3, x4]
