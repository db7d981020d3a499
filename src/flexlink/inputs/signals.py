"""Input signals described by shape, and the piecewise-constant input fmpy applies.

Convention: every edge lies on a communication point t_k = start + k * step, and the value
after an edge holds from that point on, over [t_k, t_k+1). fmpy samples inputs at each
communication point and, at a repeated time stamp, takes the value after the event; so the
table given to fmpy repeats the time of every edge, first with the old and then with the new
value. The reference solver uses `sampled_inputs`, fmpy's own sampling of that table.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError, at_key
from .limits import check
from .toml_file import number, positive

# How far (in steps) an edge may sit from a communication point and still count as on it.
GRID_TOLERANCE = 1e-6

SHAPES = {
    "constant": {"required": ("value",), "optional": {}},
    "step": {"required": ("time", "value"), "optional": {"initial": 0.0}},
    "pulse": {"required": ("amplitude", "width"), "optional": {"start": 0.0, "offset": 0.0}},
    "doublet": {"required": ("amplitude", "width"), "optional": {"start": 0.0, "offset": 0.0}},
    "square": {"required": ("amplitude", "frequency"),
               "optional": {"start": 0.0, "offset": 0.0, "first": "high"}},
    "table": {"required": ("file",), "optional": {"column": None}},
}


@dataclass(frozen=True)
class Grid:
    start: float
    stop: float
    step: float

    @property
    def count(self) -> int:
        """Number of communication steps."""
        return int(round((self.stop - self.start) / self.step))

    def time(self, k: int) -> float:
        # the same expression fmpy uses for its k-th communication point
        return self.start + k * self.step

    def times(self) -> np.ndarray:
        return np.array([self.time(k) for k in range(self.count + 1)])

    def index(self, t: float) -> int | None:
        k = (t - self.start) / self.step
        return int(round(k)) if abs(k - round(k)) <= GRID_TOLERANCE else None


@dataclass(frozen=True)
class Signal:
    """One input: value[i] holds from grid index edges[i] until the next edge."""

    name: str
    edges: tuple[int, ...]
    values: tuple[float, ...]

    def value_at_index(self, k: int) -> float:
        i = int(np.searchsorted(self.edges, k, side="right")) - 1
        return self.values[max(i, 0)]


def read_grid(path: Path, data: dict) -> Grid:
    """The time grid of a scenario or inline sweep spec: start (default 0), stop and step, with
    a whole number of steps, no more of them than the time-point limit."""
    start = number(path, data, "", "start", 0.0)
    stop = number(path, data, "", "stop")
    step = positive(path, data, "", "step")
    if stop <= start:
        raise InputError(at_key(path, "", "stop"), f"stop {stop!r} must be after start {start!r}")
    count = (stop - start) / step   # inf for a subnormal step
    if not math.isfinite(count):
        raise InputError(at_key(path, "", "step"), f"{step!r} s gives more steps than a number can hold")
    check("time_points", math.ceil(count), at_key(path, "", "step"))
    if abs(count - round(count)) > 1e-9 * max(1.0, count):
        raise InputError(at_key(path, "", "step"),
                         f"stop - start = {stop - start!r} s is not a whole number of steps {step!r}")
    return Grid(start, stop, step)


def parse_signal(name: str, spec: dict, grid: Grid, scenario: Path) -> Signal:
    table = f"inputs.{name}"
    shape = spec.get("shape")
    if shape not in SHAPES:
        known = ", ".join(SHAPES)
        raise InputError(at_key(scenario, table, "shape"),
                         f"unknown signal shape {shape!r} (known: {known})")
    rules = SHAPES[shape]
    for key in spec:
        if key != "shape" and key not in rules["required"] and key not in rules["optional"]:
            raise InputError(at_key(scenario, table, key), f"unknown key for shape {shape!r}")
    for key in rules["required"]:
        if key not in spec:
            raise InputError(at_key(scenario, table), f"shape {shape!r} needs key {key!r}")
    p = {**rules["optional"], **spec}
    for key, value in p.items():
        if key not in ("shape", "file", "column", "first") and not _is_number(value):
            raise InputError(at_key(scenario, table, key), f"{value!r} is not a finite number")
    breakpoints = _BUILDERS[shape](p, grid, scenario, name)
    return _on_grid(name, breakpoints, grid, scenario)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _constant(p, grid, scenario, name):
    return [(grid.start, p["value"])]


def _step(p, grid, scenario, name):
    return [(grid.start, p["initial"]), (p["time"], p["value"])]


def _pulse(p, grid, scenario, name):
    _require_positive(p, "width", scenario, name)
    return [(grid.start, p["offset"]), (p["start"], p["offset"] + p["amplitude"]),
            (p["start"] + p["width"], p["offset"])]


def _doublet(p, grid, scenario, name):
    _require_positive(p, "width", scenario, name)
    t0, w, a, c = p["start"], p["width"], p["amplitude"], p["offset"]
    return [(grid.start, c), (t0, c + a), (t0 + w, c - a), (t0 + 2 * w, c)]


def _square(p, grid, scenario, name):
    _require_positive(p, "frequency", scenario, name)
    if p["first"] not in ("high", "low"):
        raise InputError(at_key(scenario, f"inputs.{name}", "first"),
                         f"{p['first']!r} must be 'high' or 'low'")
    half = 0.5 / p["frequency"]
    if half < grid.step * (1 - GRID_TOLERANCE):
        # edges closer than a step cannot all lie on communication points
        raise InputError(at_key(scenario, f"inputs.{name}", "frequency"),
                         f"{p['frequency']!r} Hz: a half period of {half!r} s is shorter than the step {grid.step!r} s")
    sign = 1.0 if p["first"] == "high" else -1.0
    points = [(grid.start, p["offset"])]
    # from the last edge at or before the grid's start: earlier ones are overwritten by it
    before = (grid.start - p["start"]) / half
    if not math.isfinite(before):
        raise InputError(at_key(scenario, f"inputs.{name}", "start"), f"{p['start']!r} s is too far from the grid")
    n = max(0, math.floor(before))
    while p["start"] + n * half < grid.stop:
        # edge n from start + n * half, computed by multiplication so that it does not drift
        points.append((p["start"] + n * half, p["offset"] + sign * (-1) ** n * p["amplitude"]))
        n += 1
    return points


def _table(p, grid, scenario, name):
    from .csvio import read_csv
    column = p["column"] or name
    data = read_csv(Path(scenario).parent / p["file"], required=[column])
    # a repeated time is an edge: the later row holds from that time on
    return [(grid.start, float(data[column][0]))] + list(zip(data["time"].tolist(),
                                                             data[column].tolist()))


_BUILDERS = {"constant": _constant, "step": _step, "pulse": _pulse, "doublet": _doublet,
             "square": _square, "table": _table}


def _require_positive(p, key, scenario, name):
    if p[key] <= 0:
        raise InputError(at_key(scenario, f"inputs.{name}", key), f"{p[key]!r} must be positive")


def _on_grid(name, breakpoints, grid, scenario) -> Signal:
    edges: list[int] = []
    values: list[float] = []
    for t, value in breakpoints:
        k = grid.index(t)
        if k is None:
            raise InputError(at_key(scenario, f"inputs.{name}"),
                             f"edge at t = {t!r} s is not on a communication point "
                             f"(start {grid.start!r} + k * step {grid.step!r})")
        k = min(max(k, 0), grid.count)
        if edges and k == edges[-1]:
            values[-1] = float(value)
        elif edges and k < edges[-1]:
            raise InputError(at_key(scenario, f"inputs.{name}"),
                             f"edge at t = {t!r} s comes before an earlier edge")
        else:
            edges.append(k)
            values.append(float(value))
    return Signal(name, tuple(edges), tuple(values))


def input_table(signals: list[Signal], grid: Grid) -> np.ndarray:
    """The structured array for fmpy (and `<Model>_in.csv`): one row at the start, two rows
    (old value, new value) at every edge, one row at the stop."""
    edges = sorted({k for s in signals for k in s.edges if 0 < k < grid.count})
    rows = [(grid.time(0),) + tuple(s.value_at_index(0) for s in signals)]
    for k in edges:
        rows.append((grid.time(k),) + tuple(s.value_at_index(k - 1) for s in signals))
        rows.append((grid.time(k),) + tuple(s.value_at_index(k) for s in signals))
    rows.append((grid.time(grid.count),) + tuple(s.value_at_index(grid.count) for s in signals))
    return np.array(rows, dtype=[("time", float)] + [(s.name, float) for s in signals])


def sampled_inputs(table: np.ndarray, grid: Grid) -> np.ndarray:
    """u[k, j]: the value of input j that fmpy sets at communication point k and the FMU holds
    over [t_k, t_k+1). Computed with fmpy's own interpolation, so it is exactly what the FMU
    sees."""
    from fmpy.simulation import Input
    names = [n for n in table.dtype.names if n != "time"]
    values = np.stack([table[n] for n in names]) if names else np.zeros((0, len(table)))
    t = np.asarray(table["time"], dtype=float)
    return np.array([Input.interpolate(grid.time(k), t, values, after_event=True)[0]
                     for k in range(grid.count)]).reshape(grid.count, len(names))


def reference_at(t: np.ndarray, t_ref: np.ndarray, y_ref: np.ndarray) -> np.ndarray:
    """The reference at the FMU's sample times. On the same grid (our reference data) this is
    the reference itself; a measured set on another grid is interpolated linearly."""
    if len(t) == len(t_ref) and np.array_equal(t, t_ref):
        return y_ref
    return np.interp(t, t_ref, y_ref)
