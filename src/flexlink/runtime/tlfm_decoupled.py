"""TLFM, decoupled: shoulder and elbow as two independent single-link models
(thesis sections 2.4.1 and 2.5).

Each stage i has states (theta_i, alpha_i, theta_i_dot, alpha_i_dot) and input V_mi:
    theta_i_ddot = a_hd alpha_i + a_hr theta_i_dot + a_hdr alpha_i_dot + b_h V_mi
    alpha_i_ddot = a_dd alpha_i + a_dr theta_i_dot + a_ddr alpha_i_dot + b_d V_mi
Table 2.2 does not give the stiffness and damping needed to rebuild these coefficients, so
the printed A1, b1, A2, b2 are the model's data. A2 carries link-rate terms (+28.4 and
-41.6, column alpha2_dot) that the generic form of equation 2.25 lacks; they are kept.
"""
from __future__ import annotations

import numpy as np

from .interface import (ANY, Bounds, ModelInterface, angle_display, input_, mechanical_states, output,
                        parameter)
from .model import LinearModel

STAGES = ("shoulder", "elbow")

# a positive link stiffness pulls the hub towards the tip and the tip back
STIFF_HUB = Bounds(0.0, low_open=True, why="positive link stiffness")
STIFF_TIP = Bounds(high=0.0, high_open=True, why="positive link stiffness")
DAMPED = Bounds(high=0.0, why="non-negative damping")

# (suffix, unit, description, rule, printed shoulder value (A1/b1), printed elbow value (A2/b2))
COEFFICIENTS = (
    ("hub_acc_per_deflection", "1/s2", "hub acceleration per unit tip deflection (A row 3, col 2)",
     STIFF_HUB, 628.89, 2271.7),
    ("hub_acc_per_hub_rate", "1/s", "hub acceleration per unit hub rate (A row 3, col 3)",
     DAMPED, -62.95, -496.8),
    ("hub_acc_per_deflection_rate", "1/s",
     "hub acceleration per unit deflection rate (A row 3, col 4)", ANY, 0.0, 28.4),
    ("deflection_acc_per_deflection", "1/s2",
     "deflection acceleration per unit tip deflection (A row 4, col 2)", STIFF_TIP, -863.33, -3336.2),
    ("deflection_acc_per_hub_rate", "1/s",
     "deflection acceleration per unit hub rate (A row 4, col 3)", ANY, 62.95, 496.8),
    ("deflection_acc_per_deflection_rate", "1/s",
     "deflection acceleration per unit deflection rate (A row 4, col 4)", ANY, 0.0, -41.6),
    ("hub_acc_per_volt", "rad/(s2.V)", "hub acceleration per volt (b row 3)", ANY, 140.47, 288.12),
    ("deflection_acc_per_volt", "rad/(s2.V)", "deflection acceleration per volt (b row 4)",
     ANY, -140.47, -288.12),
)
STATE_START = (("theta{i}_start", "rad", "Initial {stage} hub angle"),
               ("alpha{i}_start", "rad", "Initial {stage} tip deflection angle"),
               ("theta{i}_dot_start", "rad/s", "Initial {stage} hub rate"),
               ("alpha{i}_dot_start", "rad/s", "Initial {stage} deflection rate"))
OUTPUTS = (("theta{i}", "rad", "{Stage} hub (motor shaft) angle"),
           ("alpha{i}", "rad", "{Stage} tip deflection angle relative to the hub"),
           ("theta{i}_dot", "rad/s", "{Stage} hub angular rate"),
           ("alpha{i}_dot", "rad/s", "{Stage} tip deflection rate"))


def _stage_variables(i: int, stage: str) -> list:
    printed = "A1, b1" if i == 1 else "A2, b2"
    fmt = dict(i=i, stage=stage, Stage=stage.capitalize())
    variables = [input_(f"V_m{i}", i, "V", f"{stage.capitalize()} motor armature voltage")]
    variables += [output(name.format(**fmt), 10 * i + k, unit, text.format(**fmt),
                         display_unit=angle_display(unit))
                  for k, (name, unit, text) in enumerate(OUTPUTS)]
    variables += [parameter(f"{stage}_{suffix}", 100 * i + k, unit, f"{stage.capitalize()} {text}",
                            values[i - 1], bounds=rule, provenance=f"printed {printed}, thesis section 2.5")
                  for k, (suffix, unit, text, rule, *values) in enumerate(COEFFICIENTS)]
    variables += [parameter(name.format(**fmt), 100 * i + 50 + k, unit, text.format(**fmt), 0.0,
                            display_unit=angle_display(unit))
                  for k, (name, unit, text) in enumerate(STATE_START)]
    return variables


# Model Exchange: the shoulder's (theta1, alpha1, theta1_dot, alpha1_dot), then the elbow's.
STAGE_STATES = [mechanical_states(((f"theta{i}", "rad", 1.0, 1.0), (f"alpha{i}", "rad", 0.1, 1.0)),
                                  first_vr=300 + 2 * (i - 1)) for i in (1, 2)]

INTERFACE = ModelInterface(
    model_identifier="flexlink_tlfm_decoupled",
    model_name="TLFM, decoupled: two independent single flexible links",
    description="Two-link flexible manipulator (Quanser TLFM) by the decoupled approach, thesis "
                "section 2.4.1: shoulder and elbow as independent linear 4-state models. "
                "Inputs: motor voltages.",
    variables=tuple(_stage_variables(1, "shoulder") + _stage_variables(2, "elbow")),
    continuous_states=STAGE_STATES[0][0] + STAGE_STATES[1][0],
    derivative_variables=STAGE_STATES[0][1] + STAGE_STATES[1][1],
)


def stage_matrices(p: dict[str, float], stage: str) -> tuple[np.ndarray, np.ndarray]:
    c = {suffix: p[f"{stage}_{suffix}"] for suffix, *_ in COEFFICIENTS}
    a = np.array([
        [0, 0, 1, 0],
        [0, 0, 0, 1],
        [0, c["hub_acc_per_deflection"], c["hub_acc_per_hub_rate"], c["hub_acc_per_deflection_rate"]],
        [0, c["deflection_acc_per_deflection"], c["deflection_acc_per_hub_rate"],
         c["deflection_acc_per_deflection_rate"]],
    ], dtype=float)
    b = np.array([[0], [0], [c["hub_acc_per_volt"]], [c["deflection_acc_per_volt"]]], dtype=float)
    return a, b


def state_space(p: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """Block-diagonal A (8x8) and B (8x2): shoulder states first, then elbow."""
    a = np.zeros((8, 8))
    b = np.zeros((8, 2))
    for k, stage in enumerate(STAGES):
        a[4 * k:4 * k + 4, 4 * k:4 * k + 4], b[4 * k:4 * k + 4, k:k + 1] = stage_matrices(p, stage)
    return a, b


class TLFMDecoupled(LinearModel):
    interface = INTERFACE

    def state_space(self):
        return state_space(self.parameters)
