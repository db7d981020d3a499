"""Run every built FMU once on a short step input and print one line per FMU."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu


def smoke_fmu(path: Path, stop_time: float = 1.0, step: float = 1e-3) -> str:
    description = read_model_description(str(path))
    inputs = [v.name for v in description.modelVariables if v.causality == "input"]
    signals = np.array([(0.0,) + (0.1,) * len(inputs), (stop_time,) + (0.1,) * len(inputs)],
                       dtype=[("time", float)] + [(name, float) for name in inputs])
    start = time.perf_counter()
    result = simulate_fmu(str(path), stop_time=stop_time, output_interval=step, input=signals)
    elapsed = time.perf_counter() - start
    outputs = [n for n in result.dtype.names if n != "time"]
    finals = ", ".join(f"{n}={result[n][-1]:.4g}" for n in outputs[:4])
    return f"{path.name}: {len(result)} samples in {elapsed:.2f} s; {finals}"


def smoke_all(dist: Path) -> int:
    fmus = sorted(dist.rglob("*.fmu"))
    if not fmus:
        print(f"no FMUs under {dist}; run `flexlink build` first")
        return 2
    for fmu in fmus:
        print(smoke_fmu(fmu))
    return 0
