"""Independent reference solutions for the tests: the continuous model integrated by scipy,
never by the FMU's own stepping code."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def held_input_solution(rhs, x0, times: np.ndarray, inputs: np.ndarray, *, rtol=1e-12,
                        atol=1e-14, method="DOP853") -> np.ndarray:
    """States at `times` for x' = rhs(x, u) with inputs[k] held on [times[k], times[k+1]).

    Runs of equal input are integrated as one interval, so the solver restarts exactly at
    each discontinuity and nowhere else.
    """
    states = [np.asarray(x0, dtype=float)]
    k = 0
    while k < len(times) - 1:
        end = k + 1
        while end < len(times) - 1 and np.array_equal(inputs[end], inputs[k]):
            end += 1
        u = np.asarray(inputs[k], dtype=float)
        solution = solve_ivp(lambda t, x: rhs(x, u), (times[k], times[end]), states[-1],
                             method=method, rtol=rtol, atol=atol, t_eval=times[k + 1:end + 1])
        assert solution.success, solution.message
        states.extend(solution.y.T)
        k = end
    return np.array(states)


def linear_rhs(a: np.ndarray, b: np.ndarray):
    return lambda x, u: a @ x + b @ u
