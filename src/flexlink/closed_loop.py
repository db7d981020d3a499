"""What a closed loop of a controller FMU and its plant is, apart from the code of either:
how each controller's joints, signals and parameters are named (law_of), and the metrics
a control engineer reads off one joint's step or move (joint_metrics), computed alike for
an FMU run, a sweep's run and the reference, from the samples at the communication
points. Both the harness and the sweep read it; it imports neither, nor the controller
package, so the closed-loop reference stays written apart from the controller FMUs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# ---- the wiring ------------------------------------------------------------------------------

# a joint's state x, and the names of its measurements and LQR gains: theta, gain_theta, ...
STATE = ("theta", "alpha", "theta_dot", "alpha_dot")


@dataclass(frozen=True)
class Joint:
    """How one joint's signals and parameters are named in a controller and its plant."""

    number: int | None         # None: the single-link controllers (no digit in the names)
    control: str               # the control output = the plant input, e.g. "V_m1"
    stage: str | None = None   # "shoulder"/"elbow": the TLFM's nominal-model prefix

    @property
    def digit(self) -> str:
        return "" if self.number is None else str(self.number)

    def measurement(self, what: str) -> str:
        """The plant output carrying theta, alpha, theta_dot or alpha_dot of this joint."""
        head, _, tail = what.partition("_")
        return f"{head}{self.digit}" + (f"_{tail}" if tail else "")

    def parameter(self, name: str) -> str:
        """A contract parameter name with this joint's number after its first word
        (setpoint_final -> setpoint1_final, gain_theta -> gain1_theta)."""
        head, _, tail = name.partition("_")
        return f"{head}{self.digit}_{tail}"

    def nominal(self, coefficient: str) -> str:
        stage = f"{self.stage}_" if self.stage else ""
        return f"nominal_{stage}{coefficient}"

    @property
    def reference_output(self) -> str:
        return f"theta{self.digit}_ref"

    @property
    def surface_output(self) -> str:
        return f"surface{self.digit}"


@dataclass(frozen=True)
class Law:
    """One controller FMU as the reference knows it."""

    kind: str                  # "lqr" or "smc"
    plant: str                 # the plant's model identifier
    joints: tuple[Joint, ...]
    limit: str                 # the saturation parameter: voltage_limit or torque_limit
    input_unit: str            # "volt" or "torque": the nominal model's b coefficients' suffix

    @property
    def outputs(self) -> tuple[str, ...]:
        """The controller's outputs in the contract's order."""
        names = [j.control for j in self.joints] + [j.reference_output for j in self.joints]
        if self.kind == "smc":
            names += [j.surface_output for j in self.joints]
        return tuple(names)

    @property
    def measurements(self) -> tuple[str, ...]:
        return tuple(j.measurement(w) for j in self.joints for w in STATE)


SINGLE = (Joint(None, "V_m"),)
TWO_MOTORS = (Joint(1, "V_m1", "shoulder"), Joint(2, "V_m2", "elbow"))
TWO_TORQUES = (Joint(1, "tau1", "shoulder"), Joint(2, "tau2", "elbow"))

LAWS = {
    "flexlink_slfm_lqr": Law("lqr", "flexlink_slfm", SINGLE, "voltage_limit", "volt"),
    "flexlink_slfm_smc": Law("smc", "flexlink_slfm", SINGLE, "voltage_limit", "volt"),
    "flexlink_tlfm_lqr": Law("lqr", "flexlink_tlfm_decoupled", TWO_MOTORS, "voltage_limit", "volt"),
    "flexlink_tlfm_smc": Law("smc", "flexlink_tlfm_decoupled", TWO_MOTORS, "voltage_limit", "volt"),
    "flexlink_tlfm_amm_lqr": Law("lqr", "flexlink_tlfm_amm", TWO_TORQUES, "torque_limit", "torque"),
    "flexlink_tlfm_amm_smc": Law("smc", "flexlink_tlfm_amm", TWO_TORQUES, "torque_limit", "torque"),
}


def law_name(identifier: str) -> str:
    """The controller a model identifier is (itself, or with a variant suffix such as
    _native); KeyError when it is none of them."""
    for name in LAWS:
        if identifier == name or identifier.startswith(name + "_") and identifier[len(name) + 1:].isalnum():
            return name
    raise KeyError(identifier)


def law_of(controller: str) -> Law:
    return LAWS[law_name(controller)]


# ---- the metrics of one joint's response -----------------------------------------------------

DEFAULT_SETTLING_BAND = 0.02   # of the move |final - initial|


@dataclass(frozen=True)
class LoopMetrics:
    joint: str               # the hub angle's name, e.g. "theta1"
    overshoot: float         # % of the move: how far theta passes the final set-point
    settling_time: float     # s after the move starts until theta stays inside the band (inf: never)
    steady_state_error: float  # rad, final set-point - theta at the stop time
    peak_deflection: float   # rad, max |alpha|
    peak_effort: float       # max |u| (V or N.m)
    rms_effort: float        # sqrt(mean(u^2))
    iae: float               # rad.s, integral of |r - theta| (trapezoid over the samples)


# (field, heading, unit, format) for reports
COLUMNS = (
    ("overshoot", "overshoot", "%", "{:.3g}"),
    ("settling_time", "settling time", "s", "{:.4g}"),
    ("steady_state_error", "steady-state error", "rad", "{:.2e}"),
    ("peak_deflection", "peak |alpha|", "rad", "{:.4g}"),
    ("peak_effort", "peak |u|", "", "{:.4g}"),
    ("rms_effort", "RMS u", "", "{:.4g}"),
    ("iae", "IAE", "rad.s", "{:.4g}"),
)


def joint_metrics(joint: str, t: np.ndarray, theta: np.ndarray, alpha: np.ndarray, u: np.ndarray,
                  r: np.ndarray, initial: float, final: float, move_start: float,
                  band: float = DEFAULT_SETTLING_BAND) -> LoopMetrics:
    """Metrics of one joint. `r` is the set-point at every sample; initial, final and
    move_start describe the move (overshoot and settling are relative to its size)."""
    move = final - initial
    size = abs(move)
    if size > 0:
        beyond = np.sign(move) * (theta - final)
        overshoot = 100.0 * max(0.0, float(np.max(beyond))) / size
        outside = np.flatnonzero(np.abs(theta - final) > band * size)
        if len(outside) == 0:
            settling = 0.0
        elif outside[-1] == len(t) - 1:
            settling = math.inf
        else:
            settling = max(0.0, float(t[outside[-1] + 1]) - move_start)
    else:
        overshoot, settling = 0.0, 0.0
    return LoopMetrics(joint, overshoot, settling, float(final - theta[-1]), float(np.max(np.abs(alpha))),
                       float(np.max(np.abs(u))), float(np.sqrt(np.mean(u**2))),
                       float(np.trapezoid(np.abs(r - theta), t)))
