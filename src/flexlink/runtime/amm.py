"""TLFM, AMM: the two-link flexible manipulator by the assumed-mode method
(thesis sections 2.5.1-2.5.4; De Luca and Siciliano, IEEE Trans. SMC 21(4), 1991).

Generalised coordinates q = (theta1, theta2, delta_1 (n1 modes), delta_2 (n2 modes)), N =
2 + n1 + n2; the state is (q, q_dot). Equation 2.48:

    B(q) q_ddot + h(q, q_dot) + [0; K delta + D delta_dot] = [tau; 0].

Kinematics (2.28, 2.30): a point of link 1 is R(theta1) [x, w1(x)], one of link 2 is
R(theta1) ([l1, w1e] + E1 R(theta2) [x, w2(x)]) with the linearised slope rotation E1 =
[[1, -w1e'], [w1e', 1]]; w_i = sum_j phi_ij delta_ij (amm_modes). Hub 1 (J_h1) turns with
theta1, hub 2 (mass m_h2, inertia J_h2) and link 2 with Omega = theta1' + theta2' + w1e'',
the payload (m_p, J_p) with Omega + w2e''.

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

from .amm_modes import MAX_MODES, LinkModes, TipBody, link_modes
from .errors import NOT_FINITE, SINGULAR_INERTIA, SMALLEST_PIVOT, ParameterError, StepError
from .interface import (NON_NEGATIVE, POSITIVE, ModelInterface, Variable, input_, local,
                        mechanical_states, output, parameter, whole)
from .model import Model
from .rk import IntegrationError, integrate

GUIDE = ("De Luca-Siciliano 1991 worked example, the data behind the thesis's printed B, K, D "
         "(thesis section 2.5.4)")
DEFAULT_TOLERANCE = 1e-8
DEFAULT_DAMPING_RATIO = 0.05 / math.sqrt(0.1)  # the printed D = 0.1 sqrt(K), rho l = 0.1 kg
MAX_INTERNAL_STEPS = 10000
# The most max_internal_steps may be: a doStep then costs at most about 1e6 right-hand
# sides x 7 stages (seconds in C, minutes in Python), never unbounded.
MAX_INTERNAL_STEPS_LIMIT = 1_000_000
MIN_INTERNAL_STEP = 1e-12  # s
LINKS = (1, 2)
MODES = tuple(range(1, MAX_MODES + 1))


def _link_parameters() -> list[Variable]:
    rows = (("length", 100, "m", "length l{i}", 0.5, None),
            ("density", 102, "kg/m", "linear mass density rho{i}", 0.2, None),
            ("flexural_rigidity", 104, "N.m2", "flexural rigidity (EI){i}", 1.0, None))
    return [parameter(f"link{i}_{name}", vr + i - 1, unit, f"Link {i} {text.format(i=i)}", start,
                      bounds=POSITIVE, provenance=GUIDE)
            for name, vr, unit, text, start, _ in rows for i in LINKS]


def _modal_variables() -> list[Variable]:
    variables = []
    for i in LINKS:
        for j in MODES:
            k = 3 * (i - 1) + (j - 1)
            variables.append(local(f"delta{i}{j}", 30 + k, "m",
                                   f"Modal coordinate of mode {j} of link {i} (0 if unused)"))
            variables.append(local(f"delta{i}{j}_dot", 40 + k, "m/s",
                                   f"Rate of modal coordinate delta{i}{j}"))
            variables.append(local(f"natural_frequency{i}{j}", 50 + k, "Hz",
                                   f"Clamped-mass natural frequency of mode {j} of link {i} "
                                   f"(0 if unused)"))
            variables.append(parameter(f"delta{i}{j}_start", 210 + k, "m",
                                       f"Initial modal coordinate delta{i}{j}", 0.0))
            variables.append(parameter(f"delta{i}{j}_dot_start", 220 + k, "m/s",
                                       f"Initial rate of delta{i}{j}", 0.0))
    return variables


# Model Exchange: q = (theta1, theta2, every mode slot delta11..delta23), then q_dot. The
# vector has a fixed size; a link's unused slots are held at zero with a zero derivative.
STATES, ACCELERATIONS = mechanical_states(
    (("theta1", "rad", 1.0, 1.0), ("theta2", "rad", 1.0, 1.0))
    + tuple((f"delta{i}{j}", "m", 1e-3, 1e-2) for i in LINKS for j in MODES), first_vr=300)

INTERFACE = ModelInterface(
    model_identifier="flexlink_tlfm_amm",
    model_name="TLFM, AMM: two-link flexible manipulator, assumed-mode method",
    description="Planar two-link flexible manipulator, Euler-Bernoulli links with clamped-mass "
                "modes, De Luca-Siciliano closed-form dynamics (thesis sections 2.5.1-2.5.4). "
                "Inputs: joint torques.",
    default_tolerance=DEFAULT_TOLERANCE,
    needs_tolerance=True,
    variables=tuple([
        input_("tau1", 1, "N.m", "Joint 1 (shoulder) torque"),
        input_("tau2", 2, "N.m", "Joint 2 (elbow) torque"),
        output("theta1", 10, "rad", "Joint 1 angle", display_unit="deg"),
        output("theta2", 11, "rad", "Joint 2 angle, relative to link 1's tip frame",
               display_unit="deg"),
        output("theta1_dot", 12, "rad/s", "Joint 1 rate", display_unit="deg/s"),
        output("theta2_dot", 13, "rad/s", "Joint 2 rate", display_unit="deg/s"),
        output("alpha1", 14, "rad", "Link 1 tip deflection angle y1(l1)/l1", display_unit="deg"),
        output("alpha2", 15, "rad", "Link 2 tip deflection angle y2(l2)/l2", display_unit="deg"),
        output("tip_angle1", 16, "rad", "Thesis's absolute tip angle of link 1, theta1 + alpha1",
               display_unit="deg"),
        output("tip_angle2", 17, "rad",
               "Thesis's absolute tip angle of link 2, tip_angle1 + theta2 + alpha2",
               display_unit="deg"),
        output("tip_x", 18, "m", "End-effector (payload) x position in the base frame"),
        output("tip_y", 19, "m", "End-effector (payload) y position in the base frame"),
        local("energy", 20, "J", "Total mechanical energy T + U of the (truncated) model"),
        *_link_parameters(),
        parameter("hub1_inertia", 106, "kg.m2", "Hub 1 rotor inertia J_h1", 0.1, bounds=NON_NEGATIVE,
                  provenance=GUIDE),
        parameter("hub2_inertia", 107, "kg.m2", "Hub 2 rotor inertia J_h2 (turns with link 2)",
                  0.1, bounds=NON_NEGATIVE, provenance=GUIDE),
        parameter("hub2_mass", 108, "kg", "Hub 2 mass m_h2", 1.0, bounds=NON_NEGATIVE, provenance=GUIDE),
        parameter("payload_mass", 109, "kg", "Payload mass m_p", 0.1, bounds=NON_NEGATIVE, provenance=GUIDE),
        parameter("payload_inertia", 110, "kg.m2", "Payload inertia J_p", 0.0005, bounds=NON_NEGATIVE,
                  provenance=GUIDE),
        parameter("modes_link1", 111, "1", "Number of assumed modes of link 1", 2,
                  bounds=whole(1, MAX_MODES), type="Integer", provenance="thesis section 2.5.3 (m_i = 2)"),
        parameter("modes_link2", 112, "1", "Number of assumed modes of link 2", 2,
                  bounds=whole(1, MAX_MODES), type="Integer", provenance="thesis section 2.5.3 (m_i = 2)"),
        parameter("modal_damping_ratio", 113, "1",
                  "Damping ratio zeta of every mode: D = diag(2 zeta omega_ij rho_i l_i)",
                  DEFAULT_DAMPING_RATIO, bounds=NON_NEGATIVE,
                  provenance="reproduces the printed D = 0.1 sqrt(K): 0.05/sqrt(rho l)"),
        parameter("relative_tolerance", 114, "1",
                  "Relative tolerance of the internal DOPRI5 (absolute = the same, in SI "
                  "units), used when the master's fmi2SetupExperiment defines no tolerance; "
                  "a tolerance it defines takes precedence",
                  DEFAULT_TOLERANCE, bounds=POSITIVE,
                  provenance="gives < 1e-6 rad against a tight reference"),
        parameter("max_internal_steps", 115, "1",
                  "Most internal steps (accepted + rejected) in one doStep", MAX_INTERNAL_STEPS,
                  bounds=whole(1, MAX_INTERNAL_STEPS_LIMIT), type="Integer",
                  provenance="a 1 ms step needs 1-2; bound of a stuck step. At most 1e6, so "
                  "that one doStep stays bounded in time"),
        parameter("theta1_start", 200, "rad", "Initial joint 1 angle", 0.0, display_unit="deg"),
        parameter("theta2_start", 201, "rad", "Initial joint 2 angle", 0.0, display_unit="deg"),
        parameter("theta1_dot_start", 202, "rad/s", "Initial joint 1 rate", 0.0,
                  display_unit="deg/s"),
        parameter("theta2_dot_start", 203, "rad/s", "Initial joint 2 rate", 0.0,
                  display_unit="deg/s"),
        *_modal_variables(),
    ]),
    continuous_states=STATES,
    derivative_variables=ACCELERATIONS,
)

def validate(p: dict[str, float]) -> None:
    INTERFACE.check(p)
    for i in LINKS:
        count = int(p[f"modes_link{i}"])
        for j in range(count + 1, MAX_MODES + 1):
            for name in (f"delta{i}{j}_start", f"delta{i}{j}_dot_start"):
                if p[name] != 0.0:
                    raise ParameterError(name, p[name], f"link {i} has only {count} modes")


def usable_scales(p: dict[str, float]) -> bool:
    """Whether the tip loads and each link's mass scales rho l and rho l^3 are finite and
    the scales positive: the frequency equation is written in their ratios (tlfm_amm.c
    checks the same)."""
    tips = tip_bodies(p)
    numbers = [t.mass for t in tips] + [t.inertia for t in tips]
    scales = [p[f"link{i}_density"] * p[f"link{i}_length"] ** k for i in LINKS for k in (1, 3)]
    return all(math.isfinite(x) for x in numbers + scales) and all(x > 0.0 for x in scales)


def usable_constants(p: dict[str, float], link1: LinkModes, link2: LinkModes) -> str | None:
    """Why the modal constants and B0, K, D are unusable (not finite, B0 singular), or None
    (tlfm_amm.c checks the same)."""
    b0 = constant_inertia(p, link1, link2, 2 + link1.count + link2.count)
    arrays = [b0]
    for link in (link1, link2):
        arrays += [link.omega, link.tip_value, link.tip_slope, link.mass_integral, link.moment_integral,
                   link.omega**2 * link.modal_mass,
                   2.0 * p["modal_damping_ratio"] * link.omega * link.modal_mass]
    if not all(np.isfinite(a).all() for a in arrays):
        return NOT_FINITE
    pivots = np.diag(np.linalg.cholesky(b0)) ** 2
    return SINGULAR_INERTIA if pivots.min() < SMALLEST_PIVOT * np.diag(b0).max() else None


def tip_bodies(p: dict[str, float]) -> tuple[TipBody, TipBody]:
    """Tip loads of the two clamped-mass links (GUIDE section 1): link 1 carries hub 2, link 2
    and the payload as one rigid body; link 2 carries the payload."""
    l2, rho2 = p["link2_length"], p["link2_density"]
    m_p, j_p = p["payload_mass"], p["payload_inertia"]
    tip1 = TipBody(p["hub2_mass"] + rho2 * l2 + m_p,
                   p["hub2_inertia"] + rho2 * l2**3 / 3 + j_p + m_p * l2**2)
    return tip1, TipBody(m_p, j_p)


def modes(p: dict[str, float]) -> tuple[LinkModes, LinkModes]:
    tip1, tip2 = tip_bodies(p)
    return tuple(link_modes(int(p[f"modes_link{i}"]), p[f"link{i}_length"], p[f"link{i}_density"],
                            p[f"link{i}_flexural_rigidity"], tip, link=f"link{i}")
                 for i, tip in zip(LINKS, (tip1, tip2)))


class Dynamics:
    """B(q), h(q, q_dot), K, D and the right-hand side on precomputed modal constants."""

    def __init__(self, p: dict[str, float], link1: LinkModes, link2: LinkModes,
                 damping_ratio: float):
        self.link1, self.link2 = link1, link2
        n1, n2 = link1.count, link2.count
        self.n = n = 2 + n1 + n2
        self.flex1 = slice(2, 2 + n1)
        self.flex2 = slice(2 + n1, n)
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
        omega = np.concatenate([link1.omega, link2.omega])
        modal_mass = np.concatenate([np.full(n1, link1.modal_mass), np.full(n2, link2.modal_mass)])
        self.stiffness = omega**2 * modal_mass                       # K diagonal, N/m
        self.damping = 2.0 * damping_ratio * omega * modal_mass      # D diagonal, N.s/m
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
        linear = (self.linear @ y).tolist()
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
        assembled = (np.array([
            1.0, c * s2 - s * ws - g_c * vs, -s * e * s2, g_t * s2 - g_t * vs, -ss * g_c * g_c,
            -ss * g_c * g_t, -ss * g_t * g_t,
            h_p + g_c * phi_s, h_t1 + g_t * phi_s, h_om + phi_v, h_th, h_e2, h_b, h_a,
        ]) @ self.assembly).tolist()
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
        z = (self.observation_rows @ y).tolist()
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


class MassMatrixError(ArithmeticError):
    """B(q) is not positive definite at the state: the step cannot be solved."""


SOLVE_SIZE = 2 + MAX_MODES  # the largest reduced system: theta1, theta2, link 1's modes
assert SOLVE_SIZE == 5, "cholesky_solve is written out for at most five unknowns"
_NOT_POSITIVE = ("the inertia matrix B(q) is not positive definite (deflections too large "
                 "for the first-order model)")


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


class TLFMAmm(Model):
    """The AMM model behind the flexlink_tlfm_amm FMU.

    Tolerance: a `tolerance` argument (the master's fmi2SetupExperiment tolerance, which
    pythonfmu 0.7.0 passes on to the slave) takes precedence; without one, the parameter
    relative_tolerance sets it.
    """

    interface = INTERFACE

    def validate(self):
        validate(self.parameters)

    def prepare(self):
        p, tolerance = self.parameters, self.tolerance
        if not usable_scales(p):
            return NOT_FINITE
        self.link1, self.link2 = modes(p)
        unusable = usable_constants(p, self.link1, self.link2)
        if unusable is not None:
            return unusable
        self.dynamics = Dynamics(p, self.link1, self.link2, p["modal_damping_ratio"])
        self.rtol = float(tolerance) if tolerance else float(p["relative_tolerance"])
        # absolute tolerance = relative tolerance in SI units (rad, m, rad/s, m/s)
        self.atol = np.full(2 * self.dynamics.n, self.rtol)
        self.max_steps = int(p["max_internal_steps"])
        self._next_step: float | None = None
        self._fsal = None  # (state bytes, force bytes, f(state)): saves one rhs per step
        self._observed_plan()
        return None

    # --- state layout ----------------------------------------------------------------

    def _modal_names(self, pattern: str) -> list[str]:
        return [pattern.format(i=i, j=j) for i, link in zip(LINKS, (self.link1, self.link2))
                for j in range(1, link.count + 1)]

    def initial_state(self):
        p = self.parameters
        q = [p["theta1_start"], p["theta2_start"]] + [p[n] for n in self._modal_names("delta{i}{j}_start")]
        q_dot = [p["theta1_dot_start"], p["theta2_dot_start"]] + [
            p[n] for n in self._modal_names("delta{i}{j}_dot_start")]
        return np.array(q + q_dot, dtype=float)

    # --- stepping --------------------------------------------------------------------

    def step(self, state, inputs, h):
        if not np.isfinite(state).all():
            raise StepError("the state at the start of the step is not finite")
        force = [float(u) for u in inputs] + [0.0] * (self.dynamics.n - 2)
        key = (state.tobytes(), force)
        f0 = self._fsal[2] if self._fsal is not None and self._fsal[:2] == key else None
        derivative = self.dynamics.derivative
        try:
            result = integrate(lambda y: derivative(y, force), state, h, rtol=self.rtol,
                               atol=self.atol, h_start=self._next_step,
                               h_min=min(MIN_INTERNAL_STEP, h), max_steps=self.max_steps, f0=f0)
        except (IntegrationError, MassMatrixError) as error:
            raise StepError(str(error)) from None
        # integrate accepts only finite states (a NaN or inf makes their sum non-finite)
        self._next_step = result.next_step
        self._fsal = (result.y.tobytes(), key[1], result.f_end)
        return result.y

    def get_memory(self):
        return [] if self._next_step is None else [self._next_step]

    def state_names(self):
        q = ["theta1", "theta2"] + self._modal_names("delta{i}{j}")
        return q + [f"{name}_dot" for name in q]

    def memory_problem(self, memory):
        if len(memory) > 1 or (memory and not (memory[0] == 0.0 or (
                math.isfinite(memory[0]) and memory[0] >= MIN_INTERNAL_STEP))):
            return "must be 0 (no step taken yet) or a finite step of at least 1e-12 s"
        return None

    def set_memory(self, memory):
        self._next_step = float(memory[0]) if memory else None
        self._fsal = None

    # --- outputs ---------------------------------------------------------------------

    def _observed_plan(self) -> None:
        """Where each observed value comes from, computed once: an index into the list
        `computed + state + constants` that `observed` fills."""
        d = self.dynamics
        n = d.n
        computed = ["theta1", "theta2", "theta1_dot", "theta2_dot", "alpha1", "alpha2",
                    "tip_angle1", "tip_angle2", "tip_x", "tip_y", "energy"]
        source = {name: k for k, name in enumerate(computed)}
        constants = [0.0]
        for i, link, flex in zip(LINKS, (self.link1, self.link2), (d.flex1, d.flex2)):
            for j in MODES:
                if j <= link.count:
                    source[f"delta{i}{j}"] = len(computed) + flex.start + j - 1
                    source[f"delta{i}{j}_dot"] = len(computed) + n + flex.start + j - 1
                    source[f"natural_frequency{i}{j}"] = len(computed) + 2 * n + len(constants)
                    constants.append(float(link.omega[j - 1]) / (2 * math.pi))
                else:
                    for name in (f"delta{i}{j}", f"delta{i}{j}_dot", f"natural_frequency{i}{j}"):
                        source[name] = len(computed) + 2 * n  # the constant 0.0
        self._observed_picks = [source[name] for name in self.observed_names()]
        self._observed_constants = constants

    def observed(self, state):
        d = self.dynamics
        n = d.n
        values = state.tolist()
        th1, th2 = values[0], values[1]
        w1e, slope1, w2e, energy = d.observation(state)
        l1, l2 = self.link1.length, self.link2.length
        alpha1, alpha2 = w1e / l1, w2e / l2
        tip_x, tip_y = tip_position(th1, th2, l1, w1e, slope1, l2, w2e)
        every = [th1, th2, values[n], values[n + 1], alpha1, alpha2, th1 + alpha1,
                 th1 + alpha1 + th2 + alpha2, tip_x, tip_y, energy]
        every += values
        every += self._observed_constants
        return [every[k] for k in self._observed_picks]


def tip_position(theta1, theta2, l1, w1e, slope1, l2, w2e) -> tuple[float, float]:
    """r3 = R(theta1) ([l1, w1e] + E1 R(theta2) [l2, w2e]), E1 linearised (seed 2.30)."""
    c2, s2 = math.cos(theta2), math.sin(theta2)
    ux, uy = c2 * l2 - s2 * w2e, s2 * l2 + c2 * w2e
    ax, ay = l1 + ux - slope1 * uy, w1e + uy + slope1 * ux
    c1, s1 = math.cos(theta1), math.sin(theta1)
    return c1 * ax - s1 * ay, s1 * ax + c1 * ay
