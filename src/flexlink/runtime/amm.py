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

The dynamics (B(q), h(q, q_dot), the right-hand side) are in amm_dynamics (first order
in the deflections, the default) and amm_untruncated; the modes in amm_modes. This module
holds the interface, the parameter checks, the model and its outputs.
"""
from __future__ import annotations

import math

import numpy as np

from .amm_dynamics import Dynamics, constant_inertia, modal_stiffness_damping
from .amm_untruncated import UntruncatedDynamics
from .amm_modes import MAX_MODES, LinkModes, TipBody, link_modes
from .errors import NOT_FINITE, SINGULAR_INERTIA, SMALLEST_PIVOT, ParameterError, StepError
from .interface import (NON_NEGATIVE, POSITIVE, Bounds, ModelInterface, Variable, input_, local,
                        mechanical_states, output, parameter, whole)
from .model import Model
from .rk import IntegrationError, integrate

WORKED_EXAMPLE = ("De Luca-Siciliano 1991 worked example, the data behind the thesis's printed B, K, D "
         "(thesis section 2.5.4)")
DEFAULT_TOLERANCE = 1e-8
DEFAULT_DAMPING_RATIO = 0.05 / math.sqrt(0.1)  # the printed D = 0.1 sqrt(K), rho l = 0.1 kg
MAX_INTERNAL_STEPS = 10000
# The most max_internal_steps may be: a doStep then costs at most about 1e6 right-hand
# sides x 7 stages (seconds in C, minutes in Python), never unbounded.
MAX_INTERNAL_STEPS_LIMIT = 1_000_000
MIN_INTERNAL_STEP = 1e-12  # s
# The loosest relative tolerance: beyond about 0.3 the DOPRI5 error control accepts steps
# that carry the state out of the small-deflection range where B(q) is positive definite
# (a 1 s step fails at 0.5), so 0.1 keeps a margin. A looser master tolerance is tightened
# to it.
MAX_TOLERANCE = 0.1
# How far DOPRI5's stability region reaches along the negative real axis, in units of its
# step size: an explicit integrator cannot take internal steps longer than this over the
# model's fastest rate.
DOPRI5_STABILITY = 3.3
# inertia_model values: the De Luca-Siciliano closed form, B(q) to first order in the
# deflections (reproduces the printed matrices), or the untruncated kinetic energy
FIRST_ORDER, UNTRUNCATED = 0, 1
DYNAMICS = {FIRST_ORDER: Dynamics, UNTRUNCATED: UntruncatedDynamics}
# B(q) counts as near-singular when its smallest eigenvalue has fallen below this fraction of
# its value at rest (q = 0): the accelerations then grow stiff enough to stall the integrator
NEAR_SINGULAR_FRACTION = 0.01
LINKS = (1, 2)
MODES = tuple(range(1, MAX_MODES + 1))


def _link_parameters() -> list[Variable]:
    rows = (("length", 100, "m", "length l{i}", 0.5, None),
            ("density", 102, "kg/m", "linear mass density rho{i}", 0.2, None),
            ("flexural_rigidity", 104, "N.m2", "flexural rigidity (EI){i}", 1.0, None))
    return [parameter(f"link{i}_{name}", vr + i - 1, unit, f"Link {i} {text.format(i=i)}", start,
                      bounds=POSITIVE, provenance=WORKED_EXAMPLE)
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
        local("energy", 20, "J", "Total mechanical energy T + U of the selected inertia model"),
        output("alpha1_dot", 21, "rad/s", "Link 1 tip deflection rate y1_dot(l1)/l1", display_unit="deg/s"),
        output("alpha2_dot", 22, "rad/s", "Link 2 tip deflection rate y2_dot(l2)/l2", display_unit="deg/s"),
        *_link_parameters(),
        parameter("hub1_inertia", 106, "kg.m2", "Hub 1 rotor inertia J_h1", 0.1, bounds=NON_NEGATIVE,
                  provenance=WORKED_EXAMPLE),
        parameter("hub2_inertia", 107, "kg.m2", "Hub 2 rotor inertia J_h2 (turns with link 2)",
                  0.1, bounds=NON_NEGATIVE, provenance=WORKED_EXAMPLE),
        parameter("hub2_mass", 108, "kg", "Hub 2 mass m_h2", 1.0, bounds=NON_NEGATIVE, provenance=WORKED_EXAMPLE),
        parameter("payload_mass", 109, "kg", "Payload mass m_p", 0.1, bounds=NON_NEGATIVE, provenance=WORKED_EXAMPLE),
        parameter("payload_inertia", 110, "kg.m2", "Payload inertia J_p", 0.0005, bounds=NON_NEGATIVE,
                  provenance=WORKED_EXAMPLE),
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
                  DEFAULT_TOLERANCE,
                  bounds=Bounds(0.0, MAX_TOLERANCE, low_open=True,
                                why="a looser one lets the error control carry the state out of "
                                    "the small-deflection range; a master's looser tolerance is "
                                    "tightened to 0.1"),
                  provenance="gives < 1e-6 rad against a tight reference"),
        parameter("max_internal_steps", 115, "1",
                  "Most internal steps (accepted + rejected) in one doStep", MAX_INTERNAL_STEPS,
                  bounds=whole(1, MAX_INTERNAL_STEPS_LIMIT), type="Integer",
                  provenance="a 1 ms step needs 1-2; bound of a stuck step. At most 1e6, so "
                  "that one doStep stays bounded in time"),
        parameter("inertia_model", 116, "1",
                  "Inertia model: 0 = B(q) to first order in the deflections (the De "
                  "Luca-Siciliano closed form of the thesis, valid for small deflections), 1 = "
                  "the untruncated kinetic energy of the same kinematics (positive definite "
                  "for every deflection)", FIRST_ORDER, bounds=whole(FIRST_ORDER, UNTRUNCATED),
                  type="Integer", provenance="first order reproduces the printed B (thesis 2.5.4)"),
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
    arrays = [b0, *modal_stiffness_damping(link1, link2, p["modal_damping_ratio"])]
    for link in (link1, link2):
        arrays += [link.omega, link.tip_value, link.tip_slope, link.mass_integral, link.moment_integral]
    if not all(np.isfinite(a).all() for a in arrays):
        return NOT_FINITE
    pivots = np.diag(np.linalg.cholesky(b0)) ** 2
    if pivots.min() < SMALLEST_PIVOT * np.diag(b0).max():
        return SINGULAR_INERTIA
    return too_stiff(fastest_rate(b0, *arrays[1:3]), p["max_internal_steps"])


def fastest_rate(b0: np.ndarray, stiffness: np.ndarray, damping: np.ndarray) -> float:
    """A bound on the fastest rate (1/s, the largest |eigenvalue|) of the model linearised at
    rest, B0 q'' + D q' + K q = 0 with the diagonal K and D over the modal coordinates:
    sqrt(largest eigenvalue of B0^-1 K) + largest eigenvalue of B0^-1 D (tlfm_amm.c computes
    the same)."""
    inverse = np.linalg.inv(b0)

    def largest(diagonal):
        root = np.sqrt(np.concatenate([[0.0, 0.0], diagonal]))
        scaled = root[:, None] * inverse * root[None, :]
        return np.linalg.eigvalsh(scaled).max() if np.isfinite(scaled).all() else math.inf

    return math.sqrt(max(largest(stiffness), 0.0)) + max(largest(damping), 0.0)


def too_stiff(rate: float, max_steps: float) -> str | None:
    """Why a model whose fastest rate is `rate` cannot be integrated, or None: an explicit
    integrator needs internal steps below DOPRI5_STABILITY / rate, so a default communication
    step would need more than max_internal_steps of them (tlfm_amm.c words it the same)."""
    limit = DOPRI5_STABILITY * max_steps / INTERFACE.default_step_size
    if rate <= limit:
        return None
    return (f"makes the model too stiff: its fastest rate at rest is {rate:.3g} 1/s, more than the "
            f"{limit:.3g} 1/s that max_internal_steps = {max_steps:.0f} explicit steps per {INTERFACE.default_step_size:g} s "
            f"step can follow (DOPRI5 steps at most {DOPRI5_STABILITY:g} / rate)")


def tip_bodies(p: dict[str, float]) -> tuple[TipBody, TipBody]:
    """Tip loads of the two clamped-mass links (as in the De Luca-Siciliano worked example): link 1 carries hub 2, link 2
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


class TLFMAmm(Model):
    """The AMM model behind the flexlink_tlfm_amm FMU.

    Tolerance: a `tolerance` argument (the master's fmi2SetupExperiment tolerance, which
    pythonfmu 0.7.0 passes on to the slave) takes precedence; without one, the parameter
    relative_tolerance sets it.
    """

    interface = INTERFACE

    def validate(self):
        """An unused mode slot must start at rest (the parameter rules are checked before)."""
        p = self.parameters
        for i in LINKS:
            count = int(p[f"modes_link{i}"])
            for j in range(count + 1, MAX_MODES + 1):
                for name in (f"delta{i}{j}_start", f"delta{i}{j}_dot_start"):
                    if p[name] != 0.0:
                        raise ParameterError(name, p[name], f"link {i} has only {count} modes")

    def prepare(self):
        p, tolerance = self.parameters, self.tolerance
        if not usable_scales(p):
            return NOT_FINITE
        self.link1, self.link2 = modes(p)
        unusable = usable_constants(p, self.link1, self.link2)
        if unusable is not None:
            return unusable
        self.inertia_model = int(p["inertia_model"])
        self.dynamics = DYNAMICS[self.inertia_model](p, self.link1, self.link2,
                                                     p["modal_damping_ratio"])
        self.rtol = min(float(tolerance), MAX_TOLERANCE) if tolerance else float(p["relative_tolerance"])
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
        except IntegrationError as error:
            raise StepError(f"{error}{self._inertia_diagnosis(error)}") from None
        # integrate accepts only finite states (a NaN or inf makes their sum non-finite)
        # a tiny step must not poison the next, nor an infinite one (a step of 1e308 from
        # rest grows it past the largest double) make the saved state unreadable
        if MIN_INTERNAL_STEP <= result.next_step < math.inf:
            self._next_step = result.next_step
        self._fsal = (result.y.tobytes(), key[1], result.f_end)
        return result.y

    def _inertia_diagnosis(self, error: IntegrationError) -> str:
        """Why the integrator failed, when B(q) is the cause: B at the last accepted state
        is near-singular, or trial stages left the region where it is positive definite."""
        n = self.dynamics.n
        try:
            with np.errstate(all="ignore"):
                eigenvalues = np.linalg.eigvalsh(self.dynamics.inertia(error.y[:n]))
                at_rest = float(np.linalg.eigvalsh(self.dynamics.inertia(np.zeros(n)))[0])
        except np.linalg.LinAlgError:  # a B(q) that is not even finite says nothing more
            return ""
        smallest, largest = float(eigenvalues[0]), float(eigenvalues[-1])
        condition = largest / smallest if smallest > 0.0 else math.inf
        indefinite = error.last_failure is not None and "positive definite" in error.last_failure
        if smallest <= 0.0:
            state = "is not positive definite"
        elif smallest < NEAR_SINGULAR_FRACTION * at_rest:
            state = "is near-singular"
        elif indefinite:
            state = "is positive definite, but not at trial stages beyond it"
        else:
            return ""
        text = (f"; B(q) at the last accepted state {state}: smallest eigenvalue "
                f"{smallest:.3g} ({at_rest:.3g} at rest), largest {largest:.3g}, condition "
                f"number {condition:.3g}")
        if self.inertia_model == FIRST_ORDER:
            text += (" (the deflections are too large for the first-order inertia model; "
                     f"inertia_model = {UNTRUNCATED}, the untruncated kinetic energy, stays "
                     "positive definite)")
        return text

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
                    "tip_angle1", "tip_angle2", "tip_x", "tip_y", "energy", "alpha1_dot", "alpha2_dot"]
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
        # the tip deflection rates: phi_i(l_i) . delta_i_dot / l_i
        rates = state[n:]
        alpha1_dot = float(self.link1.tip_value.dot(rates[d.flex1])) / l1
        alpha2_dot = float(self.link2.tip_value.dot(rates[d.flex2])) / l2
        every = [th1, th2, values[n], values[n + 1], alpha1, alpha2, th1 + alpha1,
                 th1 + alpha1 + th2 + alpha2, tip_x, tip_y, energy, alpha1_dot, alpha2_dot]
        every += values
        every += self._observed_constants
        return [every[k] for k in self._observed_picks]


def tip_position(theta1, theta2, l1, w1e, slope1, l2, w2e) -> tuple[float, float]:
    """r3 = R(theta1) ([l1, w1e] + E1 R(theta2) [l2, w2e]), E1 linearised (thesis eq. 2.30)."""
    c2, s2 = math.cos(theta2), math.sin(theta2)
    ux, uy = c2 * l2 - s2 * w2e, s2 * l2 + c2 * w2e
    ax, ay = l1 + ux - slope1 * uy, w1e + uy + slope1 * ux
    c1, s1 = math.cos(theta1), math.sin(theta1)
    return c1 * ax - s1 * ay, s1 * ax + c1 * ay
