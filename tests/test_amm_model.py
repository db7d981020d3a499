"""The AMM model against the printed matrices (thesis section 2.5.4), the frequencies of the
De Luca-Siciliano worked example, an independent sympy derivation and energy physics."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from amm_reference import christoffel_h, lagrangian_model
from flexlink.runtime.amm import FIRST_ORDER, INTERFACE, UNTRUNCATED, TLFMAmm, tip_bodies
from flexlink.runtime.amm_modes import (ModeError, bisect, frequency_roots,
                                        link_modes)
from flexlink.runtime.errors import ParameterError, StepError

# Printed in thesis section 2.5.4.
PRINTED_B1 = [[0.6171, 0.1713], [0.1713, 0.1338]]
PRINTED_B2 = [[0.2401, 0.0532, 0.1181, 0.0307], [0.1018, -0.0588, 0.0575, 0.0071]]
PRINTED_B4 = [[0.1183, 0.0028, 0.0603, 0.0134], [0.0028, 0.0819, -0.0061, 0.0061],
              [0.0603, -0.0061, 0.1000, 0], [0.0134, 0.0061, 0, 0.1000]]
PRINTED_K = [0.9096, 12.7910, 18.7617, 999.3097]
PRINTED_D = [0.0954, 0.3576, 0.4331, 3.1612]
# the worked example: link 1 modes, then link 2 modes
FREQUENCIES_HZ = [0.4797, 1.7966, 2.1783, 15.9145]


def model(**changes) -> TLFMAmm:
    p = INTERFACE.defaults()
    p.update(changes)
    return TLFMAmm(p)


@pytest.fixture(scope="module")
def default_model():
    return model()


def test_printed_inertia_at_rest(default_model):
    b = default_model.dynamics.inertia(np.zeros(6))
    np.testing.assert_allclose(b[:2, :2], PRINTED_B1, rtol=0, atol=6e-4)
    np.testing.assert_allclose(b[:2, 2:], PRINTED_B2, rtol=0, atol=6e-4)
    np.testing.assert_allclose(b[2:, :2], np.transpose(PRINTED_B2), rtol=0, atol=6e-4)
    np.testing.assert_allclose(b[2:, 2:], PRINTED_B4, rtol=0, atol=6e-4)


def test_printed_stiffness_and_damping(default_model):
    np.testing.assert_allclose(default_model.dynamics.stiffness, PRINTED_K, rtol=5e-3)
    np.testing.assert_allclose(default_model.dynamics.damping, PRINTED_D, rtol=0, atol=1e-3)
    # the default damping ratio is exactly the printed rule D = 0.1 sqrt(K)
    np.testing.assert_allclose(default_model.dynamics.damping,
                               0.1 * np.sqrt(default_model.dynamics.stiffness), rtol=1e-12)


def test_natural_frequencies(default_model):
    hz = np.concatenate([default_model.link1.omega, default_model.link2.omega]) / (2 * math.pi)
    np.testing.assert_allclose(hz, FREQUENCIES_HZ, rtol=0, atol=0.002)


def printed_frequency_equation(z, mu, kappa):
    """Equation 2.46 exactly as printed, in z = beta l (not scaled)."""
    s, c, sh, ch = math.sin(z), math.cos(z), math.sinh(z), math.cosh(z)
    return ((1 + c * ch) - mu * z * (s * ch - c * sh) - kappa * z**3 * (s * ch + c * sh)
            + mu * kappa * z**4 * (1 - c * ch))


@pytest.mark.parametrize("count", [1, 2, 3])
def test_roots_and_boundary_conditions(count):
    p = INTERFACE.defaults()
    for link_index, tip in zip((1, 2), tip_bodies(p)):
        length, rho, ei = 0.5, 0.2, 1.0
        link = link_modes(count, length, rho, ei, tip)
        mu, kappa = tip.mass / (rho * length), tip.inertia / (rho * length**3)
        end = np.array([length])
        for j, z in enumerate(link.z):
            scale = 1 + mu * z + kappa * z**3 + mu * kappa * z**4
            assert abs(printed_frequency_equation(z, mu, kappa)) / (scale * math.cosh(z)) < 1e-12
            omega2 = link.omega[j] ** 2
            phi, d1, d2, d3 = (link.shape(end, k)[j, 0] for k in range(4))
            # clamped root, tip moment and shear balances
            assert abs(link.shape(np.array([0.0]), 0)[j, 0]) < 1e-14
            assert abs(link.shape(np.array([0.0]), 1)[j, 0]) < 1e-12
            assert abs(ei * d2 - tip.inertia * omega2 * d1) < 1e-9 * max(1, abs(ei * d2))
            assert abs(ei * d3 + tip.mass * omega2 * phi) < 1e-9 * max(1, abs(ei * d3))
        # no root skipped: the residual has exactly `count` sign changes below the last root
        grid = np.linspace(1e-3, link.z[-1] + 1e-9, 200001)
        values = [printed_frequency_equation(z, mu, kappa) for z in grid[::50]]
        assert np.count_nonzero(np.diff(np.sign(values))) == count


def test_normalisation_and_orthogonality_by_quadrature(default_model):
    for link in (default_model.link1, default_model.link2):
        n, l, end = link.count, link.length, np.array([link.length])

        def integral(f):
            return quad(f, 0, l, epsabs=1e-13, epsrel=1e-11, limit=200)[0]

        for j in range(n):
            phi_j = lambda x, j=j, k=0: link.shape(np.array([x]), k)[j, 0]
            assert integral(lambda x: link.density * phi_j(x)) > 0
            for k in range(n):
                phi_k = lambda x, k=k, d=0: link.shape(np.array([x]), d)[k, 0]
                mass = (integral(lambda x: link.density * phi_j(x) * phi_k(x))
                        + link.tip.mass * link.shape(end, 0)[j, 0] * link.shape(end, 0)[k, 0]
                        + link.tip.inertia * link.shape(end, 1)[j, 0] * link.shape(end, 1)[k, 0])
                stiffness = integral(lambda x: link.rigidity * phi_j(x, k=2) * phi_k(x, d=2))
                expected = link.density * l if j == k else 0.0
                assert abs(mass - expected) < 1e-10
                assert abs(stiffness - link.omega[j] ** 2 * expected) < 1e-7 * max(
                    1, link.omega[j] ** 2 * link.density * l)


@pytest.fixture(scope="module")
def native_derivative(tmp_path_factory):
    """native_derivative(parameters) -> f(y, tau) calling the native model's amm_derivative."""
    from native_probe import amm_probe
    return amm_probe(tmp_path_factory.mktemp("probe"))


@pytest.fixture(scope="module")
def sympy_model(default_model):
    return lagrangian_model(INTERFACE.defaults(), default_model.link1, default_model.link2)


@pytest.mark.slow  # a sympy derivation
def test_closed_form_agrees_with_sympy_lagrangian(default_model, sympy_model):
    rng = np.random.default_rng(20240503)
    dynamics = default_model.dynamics
    worst_b = worst_h = 0.0
    for _ in range(120):
        q = np.concatenate([rng.uniform(-math.pi, math.pi, 2), rng.uniform(-0.03, 0.03, 4)])
        q_dot = np.concatenate([rng.uniform(-10, 10, 2), rng.uniform(-1, 1, 4)])
        b_ref = np.array(sympy_model.inertia_truncated(q), dtype=float)
        h_ref = christoffel_h(sympy_model, q, q_dot)
        b = dynamics.inertia(q)
        assert np.allclose(b, b.T, rtol=0, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(b) > 0)
        worst_b = max(worst_b, np.abs(b - b_ref).max())
        worst_h = max(worst_h, np.abs(dynamics.coriolis(np.concatenate([q, q_dot])) - h_ref).max())
    assert worst_b < 1e-9
    assert worst_h < 1e-9


def random_states(rng, n: int, count: int, deflection: float):
    """States (q, q_dot) over every angle, deflections up to `deflection` m."""
    for _ in range(count):
        yield np.concatenate([rng.uniform(-math.pi, math.pi, 2),
                              rng.uniform(-deflection, deflection, n - 2),
                              rng.uniform(-10, 10, 2), rng.uniform(-1, 1, n - 2)])


def equation_residual(sympy_model, y, force, q_ddot, stiffness, damping, truncated):
    """|B q_ddot + h + [0; K delta + D delta_dot] - force| with the sympy B and h: the
    backward error of a computed q_ddot (rounding-level whatever the condition of B), and
    the size of the largest term (|B| |q_ddot| for the inertia term), to scale it."""
    n = sympy_model.n
    q, q_dot = y[:n], y[n:]
    b = np.array((sympy_model.inertia_truncated if truncated else sympy_model.inertia_full)(q),
                 dtype=float)
    h = christoffel_h(sympy_model, q, q_dot, truncated)
    elastic = np.concatenate([[0.0, 0.0], stiffness * q[2:] + damping * q_dot[2:]])
    scale = max(float((np.abs(b) @ np.abs(q_ddot)).max()),
                *(float(np.abs(term).max()) for term in (h, elastic, force)))
    return np.abs(b @ q_ddot + h + elastic - force).max(), scale


@pytest.mark.parametrize("inertia_model", [FIRST_ORDER, UNTRUNCATED])
@pytest.mark.slow  # a sympy derivation
def test_production_derivative_satisfies_the_sympy_lagrangian(default_model, sympy_model,
                                                              native_derivative, inertia_model):
    """The right-hand side the FMUs integrate (Python `derivative` and C `amm_derivative`),
    not a second path: its accelerations satisfy the sympy equations of motion to rounding,
    for both inertia models, over random states. The untruncated B and h are also checked
    against the sympy ones entry by entry."""
    truncated = inertia_model == FIRST_ORDER
    p = INTERFACE.defaults() | {"inertia_model": inertia_model}
    dynamics = TLFMAmm(p).dynamics
    native = native_derivative(p)
    rng = np.random.default_rng(20260 + inertia_model)
    worst = {"python": 0.0, "C": 0.0, "B": 0.0, "h": 0.0}
    for y in random_states(rng, 6, 100, 0.03):
        force = np.concatenate([rng.uniform(-1, 1, 2), np.zeros(4)])
        for variant, y_dot in (("python", np.asarray(dynamics.derivative(y, force.tolist()))),
                               ("C", native(y, force[:2]))):
            assert np.array_equal(y_dot[:6], y[6:])
            residual, scale = equation_residual(sympy_model, y, force, y_dot[6:],
                                                dynamics.stiffness, dynamics.damping, truncated)
            worst[variant] = max(worst[variant], residual / scale)
        if not truncated:
            q, q_dot = y[:6], y[6:]
            worst["B"] = max(worst["B"], np.abs(
                dynamics.inertia(q) - np.array(sympy_model.inertia_full(q), dtype=float)).max())
            worst["h"] = max(worst["h"], np.abs(
                dynamics.coriolis(y) - christoffel_h(sympy_model, q, q_dot, False)).max())
    assert worst["python"] < 1e-13 and worst["C"] < 1e-13, worst
    assert worst["B"] < 1e-13 and worst["h"] < 1e-12, worst


@pytest.mark.slow  # long AMM integrations
def test_untruncated_model_with_other_mode_counts(native_derivative):
    """One mode on link 1, two on link 2, other masses: the indexing of both links' modal
    rows in the untruncated B and h, Python and C, against a sympy Lagrangian of its own."""
    p = INTERFACE.defaults() | dict(modes_link1=1, modes_link2=2, payload_mass=0.25,
                                    hub2_mass=0.8, payload_inertia=0.002,
                                    inertia_model=UNTRUNCATED)
    m = TLFMAmm(p)
    reference = lagrangian_model(p, m.link1, m.link2)
    native = native_derivative(p)
    rng = np.random.default_rng(5)
    worst = 0.0
    for y in random_states(rng, 5, 30, 0.1):
        force = np.concatenate([rng.uniform(-1, 1, 2), np.zeros(3)])
        for y_dot in (np.asarray(m.dynamics.derivative(y, force.tolist())), native(y, force[:2])):
            residual, scale = equation_residual(reference, y, force, y_dot[5:],
                                                m.dynamics.stiffness, m.dynamics.damping, False)
            worst = max(worst, residual / scale)
    assert worst < 1e-13


def test_untruncated_inertia_stays_positive_definite_where_first_order_fails():
    """A kinetic energy: B(q) = sum of J^T J is positive definite at any deflection; the
    first-order B is not at a modal deflection of 1 m with theta2 = 90 deg."""
    q = np.array([0.3, math.pi / 2, 1.0, 0.0, 1.0, 0.0])
    assert np.linalg.eigvalsh(model().dynamics.inertia(q)).min() < 0
    rng = np.random.default_rng(3)
    untruncated = model(inertia_model=UNTRUNCATED).dynamics
    for _ in range(50):
        q = np.concatenate([rng.uniform(-math.pi, math.pi, 2), rng.uniform(-2, 2, 4)])
        assert np.linalg.eigvalsh(untruncated.inertia(q)).min() > 0


@pytest.mark.slow  # a sympy derivation
def test_truncation_drops_only_second_order_terms(sympy_model):
    """The untruncated kinetic energy differs from the De Luca-Siciliano B(q) by terms of
    second and higher order in delta: scaling the deflections by 1/10 scales the difference by
    about 1/100. At deflections of 0.01 m the difference stays below 1e-4."""
    rng = np.random.default_rng(11)
    for _ in range(5):
        angles, direction = rng.uniform(-math.pi, math.pi, 2), rng.uniform(-1, 1, 4)

        def gap(size):
            q = np.concatenate([angles, size * direction])
            return np.abs(np.array(sympy_model.inertia_full(q), dtype=float)
                          - np.array(sympy_model.inertia_truncated(q), dtype=float)).max()

        assert 0 < gap(0.01) < 1e-4
        assert 90 < gap(0.01) / gap(0.001) < 110


def test_h_vanishes_at_rest_configuration(default_model):
    y = np.concatenate([[0.7, 0.0, 0, 0, 0, 0], [3.0, -2.0, 0.5, 0.1, -0.4, 0.2]])
    assert np.abs(default_model.dynamics.coriolis(y)).max() < 1e-15


def energy_history(m: TLFMAmm, steps: int, h: float) -> np.ndarray:
    y = m.initial_state()
    energies = [m.dynamics.energy(y)]
    for _ in range(steps):
        y = m.step(y, np.zeros(2), h)
        energies.append(m.dynamics.energy(y))
    return np.array(energies)


DEFLECTED = dict(delta11_start=0.02, delta21_start=0.01, delta12_start=-0.003,
                 theta1_dot_start=1.0, theta2_dot_start=-2.0, theta2_start=0.4)


@pytest.mark.parametrize("inertia_model", [FIRST_ORDER, UNTRUNCATED])
@pytest.mark.slow  # long AMM integrations
def test_energy_conserved_without_damping(inertia_model):
    m = model(modal_damping_ratio=0.0, inertia_model=inertia_model, **DEFLECTED)
    energies = energy_history(m, 200, 0.01)
    assert np.abs(energies - energies[0]).max() / energies[0] < 1e-8


def test_energy_never_increases_with_damping():
    energies = energy_history(model(**DEFLECTED), 1000, 0.002)
    assert np.all(np.diff(energies) <= 1e-14 * energies[0])
    assert energies[-1] < energies[0]


def test_modal_outputs_and_unused_modes():
    m = model(modes_link1=1, modes_link2=3, delta11_start=0.01, delta23_start=1e-4)
    values = dict(zip(m.observed_names(), m.observed(m.initial_state())))
    assert values["delta11"] == 0.01 and values["delta12"] == 0.0 and values["delta13"] == 0.0
    assert values["delta23"] == 1e-4
    assert values["natural_frequency12"] == 0.0 and values["natural_frequency23"] > 15.9
    assert values["alpha1"] == pytest.approx(0.01 * m.link1.tip_value[0] / 0.5, rel=1e-15)
    assert values["tip_x"] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("name, value", [
    ("link1_length", 0.0), ("link2_length", -1.0), ("link1_density", 0.0),
    ("link2_flexural_rigidity", 0.0), ("modes_link1", 0), ("modes_link2", 4),
    ("modes_link1", 1.5), ("payload_mass", -0.1), ("hub1_inertia", -1e-3),
    ("relative_tolerance", 0.0), ("hub2_mass", math.nan), ("delta13_start", 0.01),
    ("inertia_model", 2), ("inertia_model", 0.5), ("inertia_model", -1),
])
def test_invalid_parameters_are_named(name, value):
    with pytest.raises(ParameterError, match=name):
        model(**{name: value})


def test_root_finding_failure_is_a_parameter_error():
    # a density this small makes the dimensionless tip loads overflow equation 2.46
    with pytest.raises(ModeError, match="link1_density"):
        model(link1_density=1e-310)
    # the clamped-free beam (no tip load) has the textbook roots 1.8751, 4.6941, 7.8548
    np.testing.assert_allclose(frequency_roots(3, 0.0, 0.0), [1.8751041, 4.6940911, 7.8547574],
                               atol=1e-7)
    assert bisect(lambda z: z - 1.5, 1.0, 2.0) == 1.5


def test_step_faults_keep_nothing():
    m = model()
    state = m.initial_state()
    with pytest.raises(StepError, match="not finite"):
        m.step(np.full_like(state, np.nan), np.zeros(2), 1e-3)
    with pytest.raises(StepError, match="internal steps"):
        model(max_internal_steps=3).step(state, np.array([0.2, 0.2]), 0.5)
    # spinning at 1e100 rad/s and bent at the elbow, the centrifugal terms overflow every trial
    spinning = dict(theta1_dot_start=1e100, theta2_start=0.5)
    with pytest.raises(StepError, match="minimum"):
        model(**spinning).step(model(**spinning).initial_state(), np.zeros(2), 1e-3)
    assert np.all(state == 0.0)


def test_a_tiny_first_step_does_not_poison_later_steps():
    """A first step far below the 1e-12 s minimum internal step is taken, and the controller
    does not carry it over: the following 1 ms steps run as they would without it."""
    torque = np.array([0.42, 0.42])
    tiny, plain = model(), model()
    y_tiny = tiny.step(tiny.initial_state(), torque, 1e-13)
    y_plain = plain.initial_state()
    for _ in range(50):
        y_tiny = tiny.step(y_tiny, torque, 1e-3)
        y_plain = plain.step(y_plain, torque, 1e-3)
    assert np.abs(y_tiny - y_plain).max() < 1e-9
    assert tiny.get_memory()[0] > 1e-4


def test_a_near_singular_inertia_matrix_is_named():
    """The first-order B(q) turns singular in the 0.3 kg pulse at t = 0.33 s (an independent
    tight scipy run of the same equations fails there too): the error names B(q), its
    smallest eigenvalue and the untruncated model, not only the step-size underflow."""
    m = model(payload_mass=0.3)
    y = m.initial_state()
    with pytest.raises(StepError) as failure:
        for k in range(500):
            y = m.step(y, np.full(2, 0.42), 1e-3)
    assert 320 <= k <= 335
    message = str(failure.value)
    assert "near-singular" in message and "smallest eigenvalue" in message
    assert "inertia_model = 1" in message
    smallest = float(message.split("smallest eigenvalue ")[1].split()[0])
    assert 0 < smallest < 1e-6  # against 8.2e-5 at rest


def test_tolerance_argument_takes_precedence():
    assert model().rtol == 1e-8
    p = INTERFACE.defaults()
    assert TLFMAmm(p, tolerance=1e-6).rtol == 1e-6
