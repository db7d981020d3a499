"""TLFM, AMM: the two-link flexible manipulator by the assumed-mode method
(seed sections 2.5.1-2.5.4; De Luca and Siciliano, IEEE Trans. SMC 21(4), 1991).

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
"""
from __future__ import annotations

import math

import numpy as np

from .amm_modes import MAX_MODES, LinkModes, TipBody, link_modes
from .errors import ParameterError, StepError, require_finite, require_non_negative, require_positive
from .interface import ModelInterface, Variable, input_, local, output, parameter
from .model import Model
from .rk import IntegrationError, integrate

GUIDE = "GUIDE section 1 (De Luca-Siciliano worked example behind the printed B, K, D)"
DEFAULT_TOLERANCE = 1e-8
DEFAULT_DAMPING_RATIO = 0.05 / math.sqrt(0.1)  # the printed D = 0.1 sqrt(K), rho l = 0.1 kg
MAX_INTERNAL_STEPS = 10000
MIN_INTERNAL_STEP = 1e-12  # s
LINKS = (1, 2)
MODES = tuple(range(1, MAX_MODES + 1))


def _link_parameters() -> list[Variable]:
    rows = (("length", 100, "m", "length l{i}", 0.5, None),
            ("density", 102, "kg/m", "linear mass density rho{i}", 0.2, None),
            ("flexural_rigidity", 104, "N.m2", "flexural rigidity (EI){i}", 1.0, None))
    return [parameter(f"link{i}_{name}", vr + i - 1, unit, f"Link {i} {text.format(i=i)}", start,
                      min=0.0, provenance=GUIDE)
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


INTERFACE = ModelInterface(
    model_identifier="flexlink_tlfm_amm",
    model_name="TLFM, AMM: two-link flexible manipulator, assumed-mode method",
    description="Planar two-link flexible manipulator, Euler-Bernoulli links with clamped-mass "
                "modes, De Luca-Siciliano closed-form dynamics (seed sections 2.5.1-2.5.4). "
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
        output("tip_angle1", 16, "rad", "Seed's absolute tip angle of link 1, theta1 + alpha1",
               display_unit="deg"),
        output("tip_angle2", 17, "rad",
               "Seed's absolute tip angle of link 2, tip_angle1 + theta2 + alpha2",
               display_unit="deg"),
        output("tip_x", 18, "m", "End-effector (payload) x position in the base frame"),
        output("tip_y", 19, "m", "End-effector (payload) y position in the base frame"),
        local("energy", 20, "J", "Total mechanical energy T + U of the (truncated) model"),
        *_link_parameters(),
        parameter("hub1_inertia", 106, "kg.m2", "Hub 1 rotor inertia J_h1", 0.1, min=0.0,
                  provenance=GUIDE),
        parameter("hub2_inertia", 107, "kg.m2", "Hub 2 rotor inertia J_h2 (turns with link 2)",
                  0.1, min=0.0, provenance=GUIDE),
        parameter("hub2_mass", 108, "kg", "Hub 2 mass m_h2", 1.0, min=0.0, provenance=GUIDE),
        parameter("payload_mass", 109, "kg", "Payload mass m_p", 0.1, min=0.0, provenance=GUIDE),
        parameter("payload_inertia", 110, "kg.m2", "Payload inertia J_p", 0.0005, min=0.0,
                  provenance=GUIDE),
        parameter("modes_link1", 111, "1", "Number of assumed modes of link 1", 2, min=1,
                  max=MAX_MODES, type="Integer", provenance="seed section 2.5.3 (m_i = 2)"),
        parameter("modes_link2", 112, "1", "Number of assumed modes of link 2", 2, min=1,
                  max=MAX_MODES, type="Integer", provenance="seed section 2.5.3 (m_i = 2)"),
        parameter("modal_damping_ratio", 113, "1",
                  "Damping ratio zeta of every mode: D = diag(2 zeta omega_ij rho_i l_i)",
                  DEFAULT_DAMPING_RATIO, min=0.0,
                  provenance="reproduces the printed D = 0.1 sqrt(K): 0.05/sqrt(rho l)"),
        parameter("relative_tolerance", 114, "1",
                  "Relative tolerance of the internal DOPRI5 (absolute = the same, in SI "
                  "units); a master's fmi2SetupExperiment tolerance takes precedence",
                  DEFAULT_TOLERANCE, min=0.0,
                  provenance="gives < 1e-6 rad against a tight reference"),
        parameter("max_internal_steps", 115, "1",
                  "Most internal steps (accepted + rejected) in one doStep", MAX_INTERNAL_STEPS,
                  min=1, type="Integer", provenance="a 1 ms step needs 1-2; bound of a stuck step"),
        parameter("theta1_start", 200, "rad", "Initial joint 1 angle", 0.0, display_unit="deg"),
        parameter("theta2_start", 201, "rad", "Initial joint 2 angle", 0.0, display_unit="deg"),
        parameter("theta1_dot_start", 202, "rad/s", "Initial joint 1 rate", 0.0,
                  display_unit="deg/s"),
        parameter("theta2_dot_start", 203, "rad/s", "Initial joint 2 rate", 0.0,
                  display_unit="deg/s"),
        *_modal_variables(),
    ]),
)

LENGTH_LIKE = ("link1_length", "link2_length", "link1_density", "link2_density",
               "link1_flexural_rigidity", "link2_flexural_rigidity")
MASS_LIKE = ("hub1_inertia", "hub2_inertia", "hub2_mass", "payload_mass", "payload_inertia",
             "modal_damping_ratio")


def validate(p: dict[str, float]) -> None:
    for v in INTERFACE.parameters:
        require_finite(v.name, p[v.name])
    for name in LENGTH_LIKE:
        require_positive(name, p[name])
    for name in MASS_LIKE:
        require_non_negative(name, p[name])
    require_positive("relative_tolerance", p["relative_tolerance"])
    for name in ("modes_link1", "modes_link2", "max_internal_steps"):
        if p[name] != int(p[name]) or p[name] < 1:
            raise ParameterError(name, p[name], "must be a whole number of at least 1")
    for i in LINKS:
        count = int(p[f"modes_link{i}"])
        if count > MAX_MODES:
            raise ParameterError(f"modes_link{i}", p[f"modes_link{i}"],
                                 f"at most {MAX_MODES} modes per link are supported")
        for j in range(count + 1, MAX_MODES + 1):
            for name in (f"delta{i}{j}_start", f"delta{i}{j}_dot_start"):
                if p[name] != 0.0:
                    raise ParameterError(name, p[name], f"link {i} has only {count} modes")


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
        m_p, j_p = p["payload_mass"], p["payload_inertia"]
        tip1 = link1.tip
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
        self.PT = np.stack([self.P, self.T1], axis=1)               # N x 2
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
        c, s = math.cos(y[1]), math.sin(y[1])
        return self.basis_h @ self._coriolis_coefficients(y, c, s, *self._scalars(y))

    def _coriolis_coefficients(self, y, c, s, w, e, ws, w_dot, e_dot, ws_dot):
        n, s2 = self.n, self.s2
        th1_dot, th2_dot = float(y[n]), float(y[n + 1])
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
        return np.array([
            u_dot_q,                                          # P
            wc * wq,                                          # T1
            p_dot * ua + th1_dot * wc * s2,                   # Om
            p_dot * ub + th1_dot * wc + p_dot * s * omega,    # S2
            p_dot * uc,                                       # Th
            -p_dot * gu - th1_dot * c * w * wq,               # E2
            p_dot * s * (sigma_dot + s2 * ths_dot),           # B_ext
            -th1_dot * s * wq,                                # A_ext
        ])

    # --- right-hand side and energy ----------------------------------------------------

    def rhs(self, y: np.ndarray, generalized_force: np.ndarray) -> np.ndarray:
        """y' for y = (q, q_dot); generalized_force = (tau1, tau2, 0, ...)."""
        c, s = math.cos(y[1]), math.sin(y[1])
        linear = self.linear @ y
        scalars = linear[:6].tolist()
        b = self._inertia(y, c, s, *scalars[:3])
        h = self.basis_h @ self._coriolis_coefficients(y, c, s, *scalars)
        force = generalized_force - h - linear[6:]
        return np.concatenate([y[self.n:], cholesky_solve(b, force)])

    def energy(self, y: np.ndarray) -> float:
        """T + U of the truncated model (what the equations conserve without damping)."""
        q, q_dot = y[:self.n], y[self.n:]
        with np.errstate(all="ignore"):  # an overflowing state reports inf, not a warning
            kinetic = 0.5 * q_dot @ self.inertia(q) @ q_dot
            return float(kinetic + 0.5 * self.stiffness @ q[2:] ** 2)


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
    pass


def cholesky_solve(b: np.ndarray, r: np.ndarray) -> list[float]:
    """Solve B x = r by Cholesky factorisation (LAPACK) and substitution in plain Python,
    which for N <= 8 is faster than two more numpy.linalg calls."""
    try:
        lower = np.linalg.cholesky(b).tolist()
    except np.linalg.LinAlgError:
        raise MassMatrixError("the inertia matrix B(q) is not positive definite "
                              "(deflections too large for the first-order model)") from None
    n = len(lower)
    rhs = r.tolist()
    y = [0.0] * n
    for i in range(n):
        row = lower[i]
        acc = rhs[i]
        for k in range(i):
            acc -= row[k] * y[k]
        y[i] = acc / row[i]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= lower[k][i] * y[k]
        y[i] = acc / lower[i][i]
    return y


class TLFMAmm(Model):
    """The AMM model behind the flexlink_tlfm_amm FMU.

    Tolerance: pythonfmu 0.7.0 never passes the master's fmi2SetupExperiment tolerance to
    Python, so the parameter relative_tolerance sets it; an explicit `tolerance` argument
    (what the native variant receives from the master) takes precedence.
    """

    interface = INTERFACE

    def __init__(self, parameters, tolerance=None):
        super().__init__(parameters, tolerance)
        p = self.parameters
        validate(p)
        self.link1, self.link2 = modes(p)
        self.dynamics = Dynamics(p, self.link1, self.link2, p["modal_damping_ratio"])
        self.rtol = float(tolerance) if tolerance else float(p["relative_tolerance"])
        # absolute tolerance = relative tolerance in SI units (rad, m, rad/s, m/s)
        self.atol = np.full(2 * self.dynamics.n, self.rtol)
        self.max_steps = int(p["max_internal_steps"])
        self._next_step: float | None = None
        self._fsal = None  # (state bytes, force bytes, f(state)): saves one rhs per step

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
        if not np.all(np.isfinite(state)):
            raise StepError("the state at the start of the step is not finite")
        force = np.zeros(self.dynamics.n)
        force[:2] = inputs
        key = (state.tobytes(), force.tobytes())
        f0 = self._fsal[2] if self._fsal is not None and self._fsal[:2] == key else None
        try:
            result = integrate(lambda y: self.dynamics.rhs(y, force), state, h, rtol=self.rtol,
                               atol=self.atol, h_start=self._next_step,
                               h_min=min(MIN_INTERNAL_STEP, h), max_steps=self.max_steps, f0=f0)
        except (IntegrationError, MassMatrixError) as error:
            raise StepError(str(error)) from None
        if not np.all(np.isfinite(result.y)):
            raise StepError("the integrated state is not finite")
        self._next_step = result.next_step
        self._fsal = (result.y.tobytes(), force.tobytes(), result.f_end)
        return result.y

    def get_memory(self):
        return [] if self._next_step is None else [self._next_step]

    def set_memory(self, memory):
        self._next_step = float(memory[0]) if memory else None
        self._fsal = None

    # --- outputs ---------------------------------------------------------------------

    def observed(self, state):
        d = self.dynamics
        n = d.n
        th1, th2 = float(state[0]), float(state[1])
        d1, d2 = state[d.flex1], state[d.flex2]
        w1e = float(self.link1.tip_value @ d1)
        slope1 = float(self.link1.tip_slope @ d1)
        w2e = float(self.link2.tip_value @ d2)
        alpha1, alpha2 = w1e / self.link1.length, w2e / self.link2.length
        tip_x, tip_y = tip_position(th1, th2, self.link1.length, w1e, slope1,
                                    self.link2.length, w2e)
        values = {
            "theta1": th1, "theta2": th2, "theta1_dot": float(state[n]),
            "theta2_dot": float(state[n + 1]), "alpha1": alpha1, "alpha2": alpha2,
            "tip_angle1": th1 + alpha1, "tip_angle2": th1 + alpha1 + th2 + alpha2,
            "tip_x": tip_x, "tip_y": tip_y, "energy": d.energy(state),
        }
        for i, link, flex in zip(LINKS, (self.link1, self.link2), (d.flex1, d.flex2)):
            rates = state[n:][flex]
            for j in MODES:
                used = j <= link.count
                values[f"delta{i}{j}"] = float(state[flex][j - 1]) if used else 0.0
                values[f"delta{i}{j}_dot"] = float(rates[j - 1]) if used else 0.0
                values[f"natural_frequency{i}{j}"] = (float(link.omega[j - 1]) / (2 * math.pi)
                                                      if used else 0.0)
        return [values[name] for name in self.observed_names()]


def tip_position(theta1, theta2, l1, w1e, slope1, l2, w2e) -> tuple[float, float]:
    """r3 = R(theta1) ([l1, w1e] + E1 R(theta2) [l2, w2e]), E1 linearised (seed 2.30)."""
    c2, s2 = math.cos(theta2), math.sin(theta2)
    ux, uy = c2 * l2 - s2 * w2e, s2 * l2 + c2 * w2e
    ax, ay = l1 + ux - slope1 * uy, w1e + uy + slope1 * ux
    c1, s1 = math.cos(theta1), math.sin(theta1)
    return c1 * ax - s1 * ay, s1 * ax + c1 * ay
