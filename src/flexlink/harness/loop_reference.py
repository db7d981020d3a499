"""Closed-loop reference: the continuous plant under the sampled controller.

The plant is the open-loop reference's continuous model (reference.continuous_model: the
linear models' state space, the AMM's equations of motion), integrated by scipy's solve_ivp
over each communication step with the control output held, exactly as a master applies it.
The controller is control_laws.Controller, the reference's own writing of the contract's
laws and timing: on [t_k, t_k+1] the plant sees u_0 = 0 and, for k >= 1, the law evaluated
on the measurements and set-point at t_k-1. No FMU code and no controller package code runs.
"""
from __future__ import annotations

import numpy as np

from ..catalog import MODELS
from ..inputs.signals import Grid
from .control_laws import Controller
from .reference import ContinuousModel, continuous_model


def _step(plant: ContinuousModel, t0: float, t1: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    from scipy.integrate import solve_ivp  # not at import: see reference.integrate_held
    solution = solve_ivp(plant.rhs, (t0, t1), x, method=plant.method, args=(u,), rtol=plant.rtol,
                         atol=plant.atol)
    if not solution.success:
        raise RuntimeError(f"closed-loop reference integration failed on [{t0}, {t1}]: {solution.message}")
    return solution.y[:, -1]


def simulate_loop(plant: ContinuousModel, inputs: tuple[str, ...], controller: Controller,
                  grid: Grid) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """(times, rows, names): at every communication point the plant's outputs, then the
    controller's outputs as a master reads them there."""
    names = plant.output_names + controller.law.outputs
    times = grid.times()
    rows = np.empty((len(times), len(names)))
    x = np.asarray(plant.initial_state, dtype=float)
    published = controller.initial_outputs(times[0])
    for k in range(len(times)):
        y = plant.outputs(x)
        rows[k] = np.concatenate([y, [published[n] for n in controller.law.outputs]])
        if k == len(times) - 1:
            break
        held = np.array([published[n] for n in inputs])     # u_k, over [t_k, t_k+1]
        published = controller.step(times[k], grid.step, dict(zip(plant.output_names, y)))
        x = _step(plant, times[k], times[k + 1], x, held)
    return times, rows, names


def loop_reference(plant: str, plant_parameters: dict[str, float], controller: str,
                   controller_parameters: dict[str, float], grid: Grid) -> np.ndarray:
    """The reference table (time, plant outputs, controller outputs) as a structured array in
    the cross-check layout."""
    model = continuous_model(plant, plant_parameters)
    inputs = tuple(v.name for v in MODELS[plant].interface.inputs)
    times, rows, names = simulate_loop(model, inputs, Controller(controller, controller_parameters), grid)
    table = np.empty(len(times), dtype=[("time", float)] + [(n, float) for n in names])
    table["time"] = times
    for j, name in enumerate(names):
        table[name] = rows[:, j]
    return table
