"""The values a sweep runs: grids (every combination) and distributions (Latin hypercube or
Monte Carlo draws, truncated to a physical range).

Random draws are uniform numbers u in [0, 1) per parameter, mapped through the inverse CDF of
the distribution truncated to [min, max]: x = F^-1(F(min) + u (F(max) - F(min))). The same
seed gives the same samples on any machine, whatever runs them later.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..inputs.errors import InputError, at_key
from ..inputs.limits import check
from ..inputs.toml_file import table_at

DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("median", "sigma")}
GRID_KEYS = ("values", "linspace")
TRUNCATION_KEYS = ("min", "max")
MIN_MASS = 1e-9  # a truncation range holding less probability than this is a typo
SAMPLING_KEYS = {"method", "count", "seed"}
METHODS = ("lhs", "montecarlo")
DEFAULT_TRAJECTORY_POINTS = 500   # samples kept per trajectory for the envelopes


@dataclass(frozen=True)
class Parameter:
    name: str
    values: tuple[float, ...] = ()           # a grid
    distribution: str | None = None
    arguments: tuple[float, float] = (0.0, 0.0)
    low: float = -math.inf                   # truncation range of a distribution
    high: float = math.inf

    @property
    def is_random(self) -> bool:
        return self.distribution is not None

    def extremes(self) -> list[float]:
        """The smallest and largest value this parameter can take."""
        return [self.low, self.high] if self.is_random else [min(self.values), max(self.values)]

    def frozen(self):
        from scipy import stats
        a, b = self.arguments
        if self.distribution == "uniform":
            return stats.uniform(loc=a, scale=b - a)
        if self.distribution == "normal":
            return stats.norm(loc=a, scale=b)
        return stats.lognorm(s=b, scale=a)  # median a, log-standard deviation b

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        if self.distribution == "uniform":
            # scipy.stats.uniform(loc=a, scale=b - a).ppf(u), the same expression and bits,
            # without the second that importing scipy.stats takes
            a, b = self.arguments
            return np.clip(u * (b - a) + a, self.low, self.high)
        dist = self.frozen()
        lo, hi = dist.cdf(self.low), dist.cdf(self.high)
        return np.clip(dist.ppf(lo + u * (hi - lo)), self.low, self.high)


def _finite(path, table, key, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(at_key(path, table, key), f"{value!r} is not a finite number")
    return float(value)


def parse_parameter(path, table, name, spec: dict, valid_min, valid_max) -> Parameter:
    kinds = [k for k in (*GRID_KEYS, "distribution") if k in spec]
    if len(kinds) != 1:
        raise InputError(at_key(path, table), "give exactly one of 'values', 'linspace' and 'distribution'")
    if kinds[0] == "values":
        _only(path, table, spec, {"values"})
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise InputError(at_key(path, table, "values"), "must be a non-empty list of numbers")
        return Parameter(name, tuple(_finite(path, table, "values", v) for v in values))
    if kinds[0] == "linspace":
        _only(path, table, spec, {"linspace"})
        return Parameter(name, _linspace(path, table, spec["linspace"]))
    return _distribution(path, table, name, spec, valid_min, valid_max)


def _only(path, table, spec, allowed) -> None:
    for key in spec:
        if key not in allowed:
            raise InputError(at_key(path, table, key), f"unknown key here (expected: {', '.join(sorted(allowed))})")


def _linspace(path, table, value) -> tuple[float, ...]:
    where = at_key(path, table, "linspace")
    if not isinstance(value, list) or len(value) != 3:
        raise InputError(where, f"{value!r} must be [first, last, count]")
    first, last = (_finite(path, table, "linspace", v) for v in value[:2])
    count = value[2]
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise InputError(where, f"count {count!r} must be a positive integer")
    check("runs", count, where)  # every point is at least one run
    return tuple(float(v) for v in np.linspace(first, last, count))


def _distribution(path, table, name, spec, valid_min, valid_max) -> Parameter:
    kind = spec["distribution"]
    if kind not in DISTRIBUTIONS:
        raise InputError(at_key(path, table, "distribution"),
                         f"unknown distribution {kind!r} (known: {', '.join(DISTRIBUTIONS)})")
    keys = DISTRIBUTIONS[kind]
    _only(path, table, spec, {"distribution", *keys, *TRUNCATION_KEYS})
    for key in keys:
        if key not in spec:
            raise InputError(at_key(path, table), f"distribution {kind!r} needs key {key!r}")
    a, b = (_finite(path, table, k, spec[k]) for k in keys)
    if kind == "uniform":
        if not a < b:
            raise InputError(at_key(path, table, "high"), f"high {b!r} must exceed low {a!r}")
        if "min" in spec or "max" in spec:
            raise InputError(at_key(path, table), "a uniform distribution is bounded by low and high; "
                             "min and max do not apply")
        low, high = a, b
    else:
        if b <= 0:
            raise InputError(at_key(path, table, keys[1]), f"{b!r} must be positive")
        if kind == "lognormal" and a <= 0:
            raise InputError(at_key(path, table, "median"), f"{a!r} must be positive")
        # truncated to the spec's range, else to the FMU's valid range (lognormal: above 0)
        default_low = valid_min if valid_min is not None else (0.0 if kind == "lognormal" else -math.inf)
        default_high = valid_max if valid_max is not None else math.inf
        low = _finite(path, table, "min", spec["min"]) if "min" in spec else default_low
        high = _finite(path, table, "max", spec["max"]) if "max" in spec else default_high
        if not low < high:
            raise InputError(at_key(path, table, "max"), f"max {high!r} must exceed min {low!r}")
    parameter = Parameter(name, distribution=kind, arguments=(a, b), low=low, high=high)
    if kind == "uniform":  # all of its probability lies in [low, high]
        return parameter
    dist = parameter.frozen()
    if dist.cdf(high) - dist.cdf(low) < MIN_MASS:
        raise InputError(at_key(path, table), f"the range [{low:g}, {high:g}] holds almost none "
                         f"of the {kind} distribution's probability")
    return parameter


def unit_draws(method: str, count: int, dimensions: int, seed: int) -> np.ndarray:
    """count x dimensions numbers in [0, 1)."""
    if method == "lhs":
        from scipy.stats import qmc
        return qmc.LatinHypercube(d=dimensions, seed=np.random.default_rng(seed)).random(count)
    return np.random.default_rng(seed).random((count, dimensions))


def run_count(parameters: list[Parameter], count: int) -> int:
    """How many rows `sample_table` gives, computed without making them."""
    return math.prod(len(p.values) for p in parameters if not p.is_random) * count


def sample_table(parameters: list[Parameter], method: str, count: int, seed: int | None) -> np.ndarray:
    """One row per run, one column per parameter (in spec order): every grid combination,
    each with the same `count` random draws."""
    grid = [p for p in parameters if not p.is_random]
    random = [p for p in parameters if p.is_random]
    combinations = list(itertools.product(*(p.values for p in grid))) or [()]
    if random:
        u = unit_draws(method, count, len(random), seed)
        draws = np.column_stack([p.from_unit(u[:, j]) for j, p in enumerate(random)])
    else:
        draws = np.zeros((1, 0))
    # each grid combination with every draw, the combinations in order: the same numbers as
    # a row by row loop, without one Python list per run
    combos = np.array(combinations, dtype=float).reshape(len(combinations), len(grid))
    columns = {p.name: np.repeat(combos[:, i], len(draws)) for i, p in enumerate(grid)}
    columns.update({p.name: np.tile(draws[:, j], len(combinations)) for j, p in enumerate(random)})
    runs = len(combinations) * len(draws)
    return np.column_stack([columns[p.name] for p in parameters]) if parameters else np.zeros((runs, 0))


def check_size(path, parameters, count, points, outputs) -> None:
    """Before any sample is drawn: the runs (every grid combination times the draws, and the
    nominal run) and the trajectories kept for the envelopes, against their limits."""
    runs = run_count(parameters, count) + 1
    where = at_key(path, "sampling", "count") if any(p.is_random for p in parameters) else at_key(path, "parameters")
    check("runs", runs, where)
    from .rows import ENVELOPE_RUNS
    kept = min(runs, ENVELOPE_RUNS + 1)  # the envelopes' runs and the nominal one
    check("trajectory_values", kept * points * outputs, at_key(path, "", "trajectory_points"))


def read_sampling(path, data, parameters) -> tuple[str, int, int | None]:
    table = table_at(path, data, "sampling")
    for key in table:
        if key not in SAMPLING_KEYS:
            raise InputError(at_key(path, "sampling", key), f"unknown key (known: {', '.join(sorted(SAMPLING_KEYS))})")
    random = [p.name for p in parameters if p.is_random]
    if not random:
        if table:
            raise InputError(at_key(path, "sampling"), "no parameter has a distribution: "
                             "a [sampling] table has nothing to sample")
        return "grid", 1, None
    method = table.get("method", "lhs")
    if method not in METHODS:
        raise InputError(at_key(path, "sampling", "method"), f"{method!r} must be one of {', '.join(METHODS)}")
    for key in ("count", "seed"):
        if key not in table:
            raise InputError(at_key(path, "sampling"), f"missing key {key!r} (needed by "
                             f"{', '.join(random)}, which have distributions)")
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < (1 if key == "count" else 0):
            raise InputError(at_key(path, "sampling", key), f"{value!r} must be a "
                             f"{'positive' if key == 'count' else 'non-negative'} integer")
    return method, table["count"], table["seed"]


def read_trajectory_points(path, data) -> int:
    value = data.get("trajectory_points", DEFAULT_TRAJECTORY_POINTS)
    if isinstance(value, bool) or not isinstance(value, int) or value < 2:
        raise InputError(at_key(path, "", "trajectory_points"), f"{value!r} must be an integer of at least 2")
    return value
