"""SLFM: a single flexible link on a geared DC motor (thesis section 2.2, equations 2.19-2.21).

States x = (theta, alpha, theta_dot, alpha_dot): hub angle and tip deflection angle (rad)
and their rates; input V_m (V).

The defaults reproduce the printed A and b (the thesis, end of section 2.3) to about 0.02 %.
Table 2.1 alone does not: it lacks the motor rotor inertia J_m, and its J_l and K_s are
inconsistent with the printed matrices (see the README's provenance table).
"""
from __future__ import annotations

import numpy as np

from .interface import (EFFICIENCY, NON_NEGATIVE, POSITIVE, ModelInterface, input_,
                        mechanical_states, output, parameter)
from .model import LinearModel

TABLE = "thesis Table 2.1"
# Model Exchange: x = (theta, alpha, theta_dot, alpha_dot), the order of A; nominals of a
# 1 V pulse's response (a few rad, tenths of a rad of deflection).
STATES, ACCELERATIONS = mechanical_states((("theta", "rad", 1.0, 1.0),
                                           ("alpha", "rad", 0.1, 1.0)), first_vr=300)

INTERFACE = ModelInterface(
    model_identifier="flexlink_slfm",
    model_name="SLFM: single flexible link on a geared DC motor",
    description="Single-link flexible manipulator (Quanser SLFM), linear 4-state model, "
                "thesis eq. 2.19-2.21. Input: motor voltage.",
    variables=(
        input_("V_m", 1, "V", "Motor armature voltage"),
        output("theta", 10, "rad", "Hub (motor shaft) angle", display_unit="deg"),
        output("alpha", 11, "rad", "Tip deflection angle relative to the hub", display_unit="deg"),
        output("theta_dot", 12, "rad/s", "Hub angular rate", display_unit="deg/s"),
        output("alpha_dot", 13, "rad/s", "Tip deflection rate", display_unit="deg/s"),
        parameter("gear_efficiency", 100, "1", "Gearbox efficiency eta_g", 0.9, bounds=EFFICIENCY,
                  provenance=TABLE),
        parameter("motor_efficiency", 101, "1", "Motor efficiency eta_m", 0.69, bounds=EFFICIENCY,
                  provenance=TABLE),
        parameter("gear_ratio", 102, "1", "Gear ratio K_g (motor turns per hub turn)", 70.0,
                  bounds=POSITIVE, provenance=TABLE),
        parameter("torque_constant", 103, "N.m/A", "Motor torque constant K_t", 0.00767,
                  bounds=POSITIVE, provenance=TABLE),
        parameter("back_emf_constant", 104, "V.s/rad", "Motor back-emf constant K_m", 0.00767,
                  bounds=POSITIVE, provenance="thesis Table 2.1; its unit V s/deg read as V s/rad, the "
                  "unit that reproduces the printed A"),
        parameter("viscous_damping", 105, "N.m.s/rad", "Equivalent viscous damping B_eq at the hub",
                  0.004, bounds=NON_NEGATIVE, provenance=TABLE),
        parameter("hub_inertia", 106, "kg.m2", "Equivalent hub inertia J_eq (without the rotor)",
                  0.002, bounds=POSITIVE, provenance=TABLE),
        parameter("rotor_inertia", 107, "kg.m2", "Motor rotor inertia J_m", 3.87e-7, bounds=NON_NEGATIVE,
                  provenance="not in Table 2.1; rotor inertia of the SRV02 motor, the value "
                  "that reproduces the printed A and b"),
        parameter("link_inertia", 108, "kg.m2", "Link moment of inertia J_l about the hub", 0.00195,
                  bounds=POSITIVE, provenance="fitted to the printed A (Table 2.1's 1.3978 does not "
                  "reproduce it)"),
        parameter("armature_resistance", 109, "Ohm", "Motor armature resistance R_m", 2.6,
                  bounds=POSITIVE, provenance=TABLE),
        parameter("link_stiffness", 110, "N.m/rad", "Torsional stiffness K_s of the link", 0.7883,
                  bounds=POSITIVE, provenance="fitted to the printed A (Table 2.1's 0.0057 N m/deg "
                  "does not reproduce it)"),
        parameter("theta_start", 200, "rad", "Initial hub angle", 0.0, display_unit="deg"),
        parameter("alpha_start", 201, "rad", "Initial tip deflection angle", 0.0, display_unit="deg"),
        parameter("theta_dot_start", 202, "rad/s", "Initial hub rate", 0.0, display_unit="deg/s"),
        parameter("alpha_dot_start", 203, "rad/s", "Initial deflection rate", 0.0,
                  display_unit="deg/s"),
    ),
    continuous_states=STATES,
    derivative_variables=ACCELERATIONS,
)


def coefficients(p: dict[str, float]) -> tuple[float, float, float, float]:
    """p1..p4 of equations 2.19-2.20 from the physical parameters."""
    eta_g, eta_m = p["gear_efficiency"], p["motor_efficiency"]
    k_g, k_t, k_m = p["gear_ratio"], p["torque_constant"], p["back_emf_constant"]
    r_m, k_s, j_l = p["armature_resistance"], p["link_stiffness"], p["link_inertia"]
    # the hub inertia seen at the link: J_eq plus the rotor reflected through the gearbox
    j_total = p["hub_inertia"] + p["rotor_inertia"] * k_g**2 * eta_g
    p1 = (eta_g * eta_m * k_t * k_m * k_g**2 + p["viscous_damping"] * r_m) / (j_total * r_m)
    p2 = k_s / j_total
    p3 = eta_g * eta_m * k_t * k_g / (j_total * r_m)
    p4 = k_s * (j_l + j_total) / (j_l * j_total)
    return p1, p2, p3, p4


def state_space(p: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """A (4x4) and B (4x1) of equation 2.21."""
    p1, p2, p3, p4 = coefficients(p)
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, p2, -p1, 0], [0, -p4, p1, 0]], dtype=float)
    b = np.array([[0], [0], [p3], [-p3]], dtype=float)
    return a, b


class SLFM(LinearModel):
    interface = INTERFACE

    def state_space(self):
        return state_space(self.parameters)
