"""The linear models against the thesis's printed matrices and an independent exponential."""
import numpy as np
import pytest
import scipy.linalg

from flexlink.runtime import slfm, tlfm_decoupled
from flexlink.runtime.linear import LinearStepper, expm

# Printed in the thesis, end of section 2.3 (SLFM) and section 2.5 (TLFM, decoupled).
PRINTED_SLFM_A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                           [0, 212.7091, -19.6573, 0], [0, -616.9655, 19.6573, 0]])
PRINTED_SLFM_B = np.array([[0], [0], [34.6024], [-34.6024]])
PRINTED_A1 = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 628.89, -62.95, 0], [0, -863.33, 62.95, 0]])
PRINTED_B1 = np.array([[0], [0], [140.47], [-140.47]])
PRINTED_A2 = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                       [0, 2271.7, -496.8, 28.4], [0, -3336.2, 496.8, -41.6]])
PRINTED_B2 = np.array([[0], [0], [288.12], [-288.12]])


def relative_entry_errors(actual, printed):
    nonzero = printed != 0
    assert np.all(actual[~nonzero] == 0), "entries printed as zero must be exactly zero"
    return np.abs(actual[nonzero] - printed[nonzero]) / np.abs(printed[nonzero])


def test_slfm_defaults_reproduce_printed_matrices_to_0_05_percent():
    a, b = slfm.state_space(slfm.INTERFACE.defaults())
    assert relative_entry_errors(a, PRINTED_SLFM_A).max() < 5e-4
    assert relative_entry_errors(b, PRINTED_SLFM_B).max() < 5e-4


def test_slfm_table_2_1_alone_does_not_reproduce_printed_matrices():
    # Why the defaults differ from Table 2.1: with J_l = 1.3978, K_s = 0.0057 N m/deg and no
    # rotor inertia the printed A is far off.
    table = dict(slfm.INTERFACE.defaults(), link_inertia=1.3978, rotor_inertia=0.0,
                 link_stiffness=0.0057 * 180 / np.pi)
    a, _ = slfm.state_space(table)
    assert relative_entry_errors(a, PRINTED_SLFM_A).max() > 0.1


def test_decoupled_defaults_are_the_printed_matrices():
    a, b = tlfm_decoupled.state_space(tlfm_decoupled.INTERFACE.defaults())
    expected_a = scipy.linalg.block_diag(PRINTED_A1, PRINTED_A2)
    expected_b = np.zeros((8, 2))
    expected_b[:4, :1], expected_b[4:, 1:] = PRINTED_B1, PRINTED_B2
    np.testing.assert_array_equal(a, expected_a)
    np.testing.assert_array_equal(b, expected_b)


@pytest.mark.parametrize("scale", [1e-3, 0.3, 5.0, 60.0])
def test_expm_matches_scipy(scale):
    rng = np.random.default_rng(7)
    m = rng.normal(size=(6, 6)) * scale
    reference = scipy.linalg.expm(m)
    assert np.max(np.abs(expm(m) - reference)) <= 1e-12 * max(1.0, np.max(np.abs(reference)))


def test_stepper_is_the_exact_solution_of_the_held_input_problem():
    # x' = -x + u from x=0, u=1 held: x(h) = 1 - exp(-h), for any h
    stepper = LinearStepper(np.array([[-1.0]]), np.array([[1.0]]))
    for h in (1e-4, 0.37, 3.0):
        x = stepper.step(np.array([0.0]), np.array([1.0]), h)
        assert x[0] == pytest.approx(1 - np.exp(-h), rel=1e-14)


@pytest.mark.parametrize("name, value", [
    ("gear_efficiency", 0.0), ("gear_efficiency", 1.2), ("motor_efficiency", -0.1),
    ("gear_ratio", 0.0), ("hub_inertia", -1e-3), ("link_inertia", 0.0),
    ("armature_resistance", 0.0), ("link_stiffness", -1.0), ("torque_constant", float("nan")),
])
def test_slfm_rejects_unphysical_parameters_naming_them(name, value):
    with pytest.raises(ValueError, match=name):
        slfm.SLFM(dict(slfm.INTERFACE.defaults(), **{name: value}))


@pytest.mark.parametrize("name, value", [
    ("shoulder_hub_acc_per_deflection", -1.0), ("elbow_deflection_acc_per_deflection", 5.0),
    ("elbow_hub_acc_per_hub_rate", 3.0), ("shoulder_hub_acc_per_volt", float("inf")),
])
def test_decoupled_rejects_unphysical_parameters_naming_them(name, value):
    with pytest.raises(ValueError, match=name):
        tlfm_decoupled.TLFMDecoupled(dict(tlfm_decoupled.INTERFACE.defaults(), **{name: value}))
