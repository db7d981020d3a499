"""Reference outputs from an independent solver path.

The continuous model (state_space for the linear models, the continuous right-hand side for
the AMM) is integrated with scipy's solve_ivp at tight tolerance, one interval at a time
between the input's edges, with exactly the sampled input the FMU sees. No FMU stepping code
(matrix exponential, embedded Runge-Kutta of the FMU) is used.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..catalog import MODELS
from ..runtime.amm import TLFMAmm
from ..runtime.model import LinearModel
from .scenario import Scenario
from ..inputs.signals import input_table, sampled_inputs


@dataclass(frozen=True)
class ContinuousModel:
    """x' = rhs(t, x, u); outputs(x) gives the model's outputs in `output_names` order."""

    output_names: tuple[str, ...]
    initial_state: np.ndarray
    rhs: Callable[[float, np.ndarray, np.ndarray], np.ndarray]
    outputs: Callable[[np.ndarray], np.ndarray]
    method: str
    rtol: float
    atol: float
    jacobian: Callable | None = None


def _linear(model_class, parameters) -> ContinuousModel:
    a, b = model_class(parameters).state_space()
    names = tuple(v.name for v in model_class.interface.outputs)
    if len(names) != a.shape[0]:
        raise ValueError(f"{model_class.interface.model_identifier}: outputs are not the states")
    x0 = np.array([parameters[n] for n in model_class.interface.state_starts], dtype=float)
    return ContinuousModel(names, x0, lambda t, x, u: a @ x + b @ u, lambda x: x,
                           method="DOP853", rtol=1e-12, atol=1e-14, jacobian=lambda t, x, u: a)


def _tlfm_amm(parameters):
    """The AMM's equations of motion (2.48) assembled densely, B(q) q_ddot = [tau; 0] - h -
    [0; K delta + D delta_dot] with the model's B(q) and h(q, q_dot) (the functions the
    tests check against a sympy Lagrangian) and numpy's solver, for the inertia model the
    parameters select. Neither the FMU's integrator (runtime/rk.py) nor its reduced
    right-hand side (the `derivative` the FMUs step) is used."""
    model = TLFMAmm(parameters)
    dynamics = model.dynamics
    observed = model.observed_names()
    names = tuple(v.name for v in TLFMAmm.interface.outputs)
    picks = [observed.index(n) for n in names]
    n = dynamics.n

    def rhs(t, y, u):
        q, q_dot = y[:n], y[n:]
        force = -dynamics.coriolis(y)
        force[:2] += u
        force[2:] -= dynamics.stiffness * q[2:] + dynamics.damping * q_dot[2:]
        return np.concatenate([q_dot, np.linalg.solve(dynamics.inertia(q), force)])

    return ContinuousModel(names, model.initial_state(), rhs,
                           lambda y: np.asarray(model.observed(y))[picks],
                           method="DOP853", rtol=1e-11, atol=1e-13)


def continuous_model(model: str, start_values: dict[str, float]) -> ContinuousModel:
    """The catalog's model as equations for solve_ivp: a linear model's state space, or the
    AMM's equations of motion."""
    model_class = MODELS[model]
    parameters = {**model_class.interface.defaults(), **start_values}
    if issubclass(model_class, LinearModel):
        return _linear(model_class, parameters)
    if issubclass(model_class, TLFMAmm):
        return _tlfm_amm(parameters)
    raise ValueError(f"{model}: the reference solver has no equations for {model_class.__name__}")


def _segments(u: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) communication indices of each run of constant input; the run covers
    [t_first, t_last]."""
    changes = [0] + [k for k in range(1, len(u)) if not np.array_equal(u[k], u[k - 1])] + [len(u)]
    return list(zip(changes[:-1], changes[1:]))


def integrate_held(rhs, x0, times: np.ndarray, u: np.ndarray, *, method: str = "DOP853",
                   rtol: float = 1e-12, atol: float = 1e-14) -> np.ndarray:
    """States at every time of x' = rhs(t, x, u) with u[k] held over [times[k], times[k+1]).

    Each run of constant input is one solve_ivp call, so the solver restarts exactly at each
    discontinuity and nowhere else."""
    # imported here: scipy.integrate takes a second to import, and a validation run that
    # only reads the committed references never needs it
    from scipy.integrate import solve_ivp
    states = np.empty((len(times), len(x0)))
    states[0] = x0
    for first, last in _segments(u):
        solution = solve_ivp(rhs, (times[first], times[last]), states[first], method=method,
                             t_eval=times[first:last + 1], args=(u[first],), rtol=rtol, atol=atol)
        if not solution.success:
            raise RuntimeError(f"reference integration failed on [{times[first]}, {times[last]}]: "
                               f"{solution.message}")
        states[first + 1:last + 1] = solution.y.T[1:]
    return states


def integrate(model: ContinuousModel, times: np.ndarray, u: np.ndarray) -> np.ndarray:
    """States of a model at every communication point; u[k] is held over [times[k], times[k+1])."""
    return integrate_held(model.rhs, model.initial_state, times, u, method=model.method,
                          rtol=model.rtol, atol=model.atol)


def reference_result(scenario: Scenario, model: str) -> tuple[np.ndarray, np.ndarray]:
    """(input table, reference table) for one model of a scenario, as structured arrays
    in the cross-check layout (the reference holds every output of the model)."""
    grid = scenario.grid
    table = input_table(scenario.inputs_of(model), grid)
    u = sampled_inputs(table, grid)
    continuous = continuous_model(model, scenario.start_values)
    times = grid.times()
    states = integrate(continuous, times, u)
    outputs = np.array([continuous.outputs(x) for x in states])
    names = ("time",) + continuous.output_names
    reference = np.empty(len(times), dtype=[(n, float) for n in names])
    reference["time"] = times
    for j, name in enumerate(continuous.output_names):
        reference[name] = outputs[:, j]
    return table, reference
