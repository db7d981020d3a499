"""Benchmark of Model Exchange (not a test):

- the median cost of one fmi2GetDerivatives of each native FMU in the C host
  (dev/host/host.c, me_bench mode: the state after initialisation, no Python);
- a whole run of the AMM pulse scenario (5 s, 1 ms output) through fmpy.simulate_fmu, as
  Model Exchange with fmpy's CVode and as co-simulation (the FMU's own DOPRI5), both at the
  relative tolerance 1e-8 of the AMM's DefaultExperiment: the median wall time of a few runs.

Prints two tables; `make bench` runs it.
"""
from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "dev"))

from flexlink.catalog import MODELS  # noqa: E402
from flexlink.build.native import build_native_fmu  # noqa: E402
from c_host import compile_host, unpack  # noqa: E402
from pulse_cases import pulse_case, pulse_scenario  # noqa: E402

RUNS = 5
TOLERANCE = 1e-8


def derivatives_ns(host: Path, model: str, fmu: Path, root: Path) -> float:
    scenario = pulse_scenario(model, *unpack(fmu, root / model)[:2])
    scenario.states = len(MODELS[model].interface.continuous_states)
    path = scenario.write(root / f"{model}.txt")
    run = subprocess.run([str(host), str(path), "me_bench"], capture_output=True, text=True, check=True)
    key, value = run.stdout.split()
    assert key == "get_derivatives_ns", run.stdout
    return float(value)


def whole_run_s(fmu: Path, model: str, fmi_type: str) -> float:
    """Median wall time of a simulate_fmu run of the pulse scenario."""
    scenario, _ = pulse_case(model)
    inputs = np.genfromtxt(scenario.folder / f"{model}_in.csv", delimiter=",", names=True)
    options = {"solver": "CVode", "record_events": False} if fmi_type == "ModelExchange" else {}
    times = []
    for _ in range(RUNS):
        start = time.perf_counter()
        simulate_fmu(str(fmu), fmi_type=fmi_type, relative_tolerance=TOLERANCE, input=inputs,
                     output_interval=scenario.grid.step, stop_time=scenario.grid.stop,
                     output=[v.name for v in MODELS[model].interface.outputs], **options)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="flexlink_bench_me_") as tmp:
        root = Path(tmp)
        host = compile_host(root / "host")
        print("median cost of one fmi2GetDerivatives in the C host")
        print(f"{'model':26s} {'ns':>9s}")
        fmus = {model: build_native_fmu(model, root / "native") for model in MODELS}
        for model, fmu in fmus.items():
            print(f"{model:26s} {derivatives_ns(host, model, fmu, root):9.0f}")
        model = "flexlink_tlfm_amm"
        fmu = fmus[model]
        print(f"\nwhole AMM pulse run (5 s, 1 ms output) in fmpy.simulate_fmu, tolerance {TOLERANCE:g}, "
              f"median of {RUNS}")
        for fmi_type, what in (("ModelExchange", "ME, fmpy CVode"), ("CoSimulation", "CS, the FMU's DOPRI5")):
            print(f"{what:26s} {whole_run_s(fmu, model, fmi_type):7.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
