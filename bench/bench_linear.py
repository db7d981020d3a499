"""Cost per doStep of the linear pythonfmu FMUs, beside an identical FMU whose model does
nothing (issue 2). Run: `make bench` or `.venv/bin/python bench/bench_linear.py`.

Reports medians; the machines are shared and noisy, so compare the ratios within one run.
"""
from __future__ import annotations

import importlib.util
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu

from flexlink.build.python_fmu import build_python_fmu
from raw_fmi import lockstep_step_costs

HERE = Path(__file__).resolve().parent


def _load_empty_models():
    """empty_models.py as a module of the runtime package, as it will be inside the FMU."""
    spec = importlib.util.spec_from_file_location("flexlink.runtime.empty_models",
                                                  HERE / "empty_models.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


empty_models = _load_empty_models()

STOP, STEP = 5.0, 1e-3
STEPS = int(round(STOP / STEP))
VARIANTS = {"flexlink_slfm": empty_models.EmptySLFM,
            "flexlink_tlfm_decoupled": empty_models.EmptyTLFMDecoupled}


def square(t: float) -> float:
    return 1.0 if int(np.floor(2 * t + 1e-9)) % 2 == 0 else -1.0


def simulate_costs(fmus: list[Path], repeats: int = 5) -> list[float]:
    """Median seconds per communication step of whole fmpy.simulate_fmu runs, the FMUs
    taking turns so that the machine's load falls on all of them alike."""
    walls = [[] for _ in fmus]
    for _ in range(repeats):
        for fmu, samples in zip(fmus, walls):
            names = [v.name for v in read_model_description(str(fmu)).modelVariables
                     if v.causality == "input"]
            times = np.arange(STEPS + 1) * STEP
            signal = np.array([(t,) + (square(t),) * len(names) for t in times],
                              dtype=[("time", float)] + [(n, float) for n in names])
            start = time.perf_counter()
            simulate_fmu(str(fmu), stop_time=STOP, output_interval=STEP, input=signal)
            samples.append((time.perf_counter() - start) / STEPS)
    return [statistics.median(samples) for samples in walls]


def measure(model: str, out: Path) -> dict:
    real = build_python_fmu(model, out)
    empty = build_python_fmu(f"{model}_empty", out, model=VARIANTS[model],
                             extra_runtime_modules=[HERE / "empty_models.py"])
    row = {}
    raw_model, raw_empty = lockstep_step_costs([real, empty], square, STEPS, STEP)
    row["raw_model_us"] = 1e6 * statistics.median(raw_model)
    row["raw_empty_us"] = 1e6 * statistics.median(raw_empty)
    row["simulate_model_us"], row["simulate_empty_us"] = (
        1e6 * cost for cost in simulate_costs([real, empty]))
    row["raw_overhead_pct"] = 100 * (row["raw_model_us"] / row["raw_empty_us"] - 1)
    row["simulate_overhead_pct"] = 100 * (row["simulate_model_us"] / row["simulate_empty_us"] - 1)
    return row


def main() -> int:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for model in VARIANTS:
            results[model] = measure(model, Path(tmp))
    print(f"median cost per doStep, {STOP:g} s at {STEP * 1e3:g} ms ({STEPS} steps), pythonfmu FMUs")
    print(f"{'FMU':26s} {'raw FMI':>9s} {'empty':>9s} {'model +':>8s}   "
          f"{'simulate_fmu':>12s} {'empty':>9s} {'model +':>8s}")
    for model, r in results.items():
        print(f"{model:26s} {r['raw_model_us']:7.1f}us {r['raw_empty_us']:7.1f}us "
              f"{r['raw_overhead_pct']:7.1f}%   {r['simulate_model_us']:10.1f}us "
              f"{r['simulate_empty_us']:7.1f}us {r['simulate_overhead_pct']:7.1f}%")
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "linear.json").write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
