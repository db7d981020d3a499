"""The controllers' laws, written a second time for the closed-loop reference.

This module is the reference solver's own reading of the controller contract (the set-point
profile, the LQR and the boundary-layer SMC, their timing and saturation), in plain Python
floats. It does not import the controller package or its C code: a closed-loop case is
only worth something if the FMU's law and this one were written apart and still agree.
How each controller's joints and signals are named is flexlink.closed_loop's law_of.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..closed_loop import STATE, Joint, Law, law_of


# ---- the set-point profile -----------------------------------------------------------------

@dataclass(frozen=True)
class SetPoint:
    initial: float   # rad
    final: float     # rad
    time: float      # s, t0
    duration: float  # s, T (0: a step)

    def at(self, t: float) -> tuple[float, float, float]:
        """(r, rdot, r2dot) at time t."""
        if self.duration == 0.0:
            return (self.initial if t < self.time else self.final), 0.0, 0.0
        tau = min(max((t - self.time) / self.duration, 0.0), 1.0)
        move = self.final - self.initial
        r = self.initial + move * tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        rdot = move / self.duration * 30.0 * tau**2 * (1.0 - tau)**2
        r2dot = move / self.duration**2 * 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
        return r, rdot, r2dot


def setpoint(parameters: dict[str, float], joint: Joint) -> SetPoint:
    p = lambda name: parameters[joint.parameter(name)]
    return SetPoint(p("setpoint_initial"), p("setpoint_final"), p("setpoint_time"), p("move_duration"))


# ---- the laws, per joint -------------------------------------------------------------------

def saturate(u: float, limit: float) -> float:
    return min(max(u, -limit), limit)


def lqr(x: tuple[float, float, float, float], r: float, rdot: float, gains, limit: float) -> float:
    """u = sat(-K (x - x_r)), x_r = (r, 0, rdot, 0)."""
    error = (x[0] - r, x[1], x[2] - rdot, x[3])
    return saturate(-sum(k * e for k, e in zip(gains, error)), limit)


@dataclass(frozen=True)
class SlidingSurface:
    slope: float            # surface_slope [1/s]
    deflection: float       # surface_deflection [1/s]
    deflection_rate: float  # surface_deflection_rate [1]
    switching_gain: float   # [rad/s2]
    boundary_layer: float   # [rad/s]
    hub: tuple[float, float, float, float]         # a_hr, a_hd, a_hdr, b_h
    deflection_model: tuple[float, float, float, float]  # a_dr, a_dd, a_ddr, b_d


def smc(x, r: float, rdot: float, r2dot: float, c: SlidingSurface, limit: float) -> tuple[float, float]:
    """(u, s) of the boundary-layer sliding-mode law on the nominal per-joint model."""
    theta, alpha, theta_dot, alpha_dot = x
    e, edot = theta - r, theta_dot - rdot
    s = c.slope * e + edot + c.deflection * alpha + c.deflection_rate * alpha_dot
    a_hr, a_hd, a_hdr, b_h = c.hub
    a_dr, a_dd, a_ddr, b_d = c.deflection_model
    gain = b_h + c.deflection_rate * b_d
    drift = (c.slope * edot - r2dot + c.deflection * alpha_dot
             + a_hr * theta_dot + a_hd * alpha + a_hdr * alpha_dot
             + c.deflection_rate * (a_dr * theta_dot + a_dd * alpha + a_ddr * alpha_dot))
    switching = c.switching_gain * min(max(s / c.boundary_layer, -1.0), 1.0)
    return saturate((-drift - switching) / gain, limit), s


def sliding_surface(parameters: dict[str, float], law: Law, joint: Joint) -> SlidingSurface:
    p = lambda name: parameters[joint.parameter(name)]
    n = lambda name: parameters[joint.nominal(name)]
    per_input = f"per_{law.input_unit}"
    surface = SlidingSurface(
        p("surface_slope"), p("surface_deflection"), p("surface_deflection_rate"),
        p("switching_gain"), p("boundary_layer"),
        (n("hub_acc_per_hub_rate"), n("hub_acc_per_deflection"), n("hub_acc_per_deflection_rate"),
         n(f"hub_acc_{per_input}")),
        (n("deflection_acc_per_hub_rate"), n("deflection_acc_per_deflection"),
         n("deflection_acc_per_deflection_rate"), n(f"deflection_acc_{per_input}")))
    if surface.hub[3] + surface.deflection_rate * surface.deflection_model[3] == 0.0:
        raise ValueError(f"{joint.parameter('surface_deflection_rate')}: the sliding surface's input gain is zero")
    return surface


class Controller:
    """A controller as the contract times it: doStep(t) reads the measurements at t and r(t)
    and publishes u for the next step; until the first step its output is zero."""

    def __init__(self, controller: str, parameters: dict[str, float]):
        self.law = law_of(controller)
        self.parameters = parameters
        self.setpoints = [setpoint(parameters, j) for j in self.law.joints]
        self.limit = parameters[self.law.limit]
        if self.law.kind == "lqr":
            self.gains = [tuple(parameters[j.parameter(f"gain_{g}")] for g in STATE) for j in self.law.joints]
        else:
            self.surfaces = [sliding_surface(parameters, self.law, j) for j in self.law.joints]

    def initial_outputs(self, t0: float) -> dict[str, float]:
        outputs = {name: 0.0 for name in self.law.outputs}
        for joint, profile in zip(self.law.joints, self.setpoints):
            outputs[joint.reference_output] = profile.at(t0)[0]
        return outputs

    def step(self, t: float, h: float, measured: dict[str, float]) -> dict[str, float]:
        """The outputs published after doStep(t, h): u from the measurements at t, r at t + h."""
        outputs = {}
        for i, (joint, profile) in enumerate(zip(self.law.joints, self.setpoints)):
            x = tuple(measured[joint.measurement(w)] for w in STATE)
            r, rdot, r2dot = profile.at(t)
            if self.law.kind == "lqr":
                outputs[joint.control] = lqr(x, r, rdot, self.gains[i], self.limit)
            else:
                outputs[joint.control], outputs[joint.surface_output] = smc(x, r, rdot, r2dot,
                                                                            self.surfaces[i], self.limit)
            outputs[joint.reference_output] = profile.at(t + h)[0]
        return outputs
