"""Benchmark of the native FMUs (not a test): the median cost of one doStep

- in the C host (dev/host/host.c, no Python in the process): doStep alone, and a full
  master cycle (set inputs, doStep, get outputs);
- in fmpy (raw FMI calls through ctypes from Python, no recording): doStep alone;
- side by side, the pythonfmu variant in the same C host, with libpython preloaded and
  numpy on PYTHONPATH.

Each model runs its harness pulse scenario at 1 ms; the AMM twice, with the first-order
inertia model (the default) and the untruncated one (inertia_model = 1). Prints one table;
`make bench` runs it.
"""
from __future__ import annotations

import functools
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "dev"))

from flexlink.build.python_fmu import build_python_fmu  # noqa: E402
from flexlink.catalog import MODELS  # noqa: E402
from flexlink.build.native import build_native_fmu  # noqa: E402
from c_host import HostScenario, compile_host, unpack  # noqa: E402
from pulse_cases import pulse_scenario, pythonfmu_host_environment  # noqa: E402

PYTHONFMU_STEPS = 1000  # the pythonfmu variant is slow: a shorter run of the same scenario
# (label, model, Integer parameters): every model, and the AMM with the untruncated inertia
ROWS = [(model, model, {}) for model in MODELS] + [
    ("flexlink_tlfm_amm untruncated", "flexlink_tlfm_amm", {"inertia_model": 1})]
FMPY_REPEATS = 7


def host_bench(host: Path, scenario: HostScenario, folder: Path, env=None) -> dict[str, float]:
    path = scenario.write(folder / "bench.txt")
    run = subprocess.run([str(host), str(path), "bench"], capture_output=True, text=True, env=env)
    result = {key: float(value) for key, value in (line.split() for line in run.stdout.splitlines())}
    if set(result) != {"do_step_ns", "cycle_ns"}:
        raise RuntimeError(f"the host failed on {scenario.library.name}: {run.stderr[-2000:]}")
    if run.returncode != 0:
        raise RuntimeError(f"the host exited with {run.returncode} after measuring {scenario.library.name}: "
                           f"{run.stderr[-2000:]}")
    return result


def fmpy_step_ns(folder: Path, scenario: HostScenario) -> float:
    """Median over repeats of the mean doStep cost through fmpy's ctypes wrapper."""
    description_guid, identifier = scenario.guid, scenario.library.stem
    slave = FMU2Slave(guid=description_guid, unzipDirectory=str(folder), modelIdentifier=identifier,
                      instanceName="bench")
    slave.instantiate()
    results = []
    for _ in range(FMPY_REPEATS):
        slave.reset()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setInteger(list(scenario.integer_parameters), list(scenario.integer_parameters.values()))
        slave.exitInitializationMode()
        slave.setReal(scenario.inputs, [1e-3] * len(scenario.inputs))
        start = time.perf_counter()
        for k in range(scenario.steps):
            slave.doStep(currentCommunicationPoint=k * scenario.step, communicationStepSize=scenario.step)
        results.append((time.perf_counter() - start) / scenario.steps * 1e9)
    slave.terminate()
    slave.freeInstance()
    return statistics.median(results)


@functools.cache
def unpacked(model: str, variant: str, root: Path) -> tuple[Path, str, str]:
    """The model's FMU of one variant, built and unpacked once (rows share it)."""
    build = build_native_fmu if variant == "native" else build_python_fmu
    return unpack(build(model, root / variant), root / f"{model}_{variant}")


def bench_model(model: str, host: Path, root: Path, integers: dict[str, int]) -> dict[str, float]:
    interface = MODELS[model].interface
    integer_parameters = {interface[name].value_reference: value for name, value in integers.items()}
    native = unpacked(model, "native", root)
    scenario = pulse_scenario(model, *native[:2])
    scenario.integer_parameters = integer_parameters
    result = host_bench(host, scenario, root)
    result["fmpy_ns"] = fmpy_step_ns(root / f"{model}_native", scenario)
    folder = root / f"{model}_python"
    binary, guid, _ = unpacked(model, "python", root)
    python = pulse_scenario(model, binary, guid)
    python.integer_parameters = integer_parameters
    python.steps = PYTHONFMU_STEPS
    python.resources = (folder / "resources").as_uri()
    python_result = host_bench(host, python, root, env=pythonfmu_host_environment())
    result["python_do_step_ns"] = python_result["do_step_ns"]
    result["python_cycle_ns"] = python_result["cycle_ns"]
    return result


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="flexlink_bench_native_") as tmp:
        root = Path(tmp)
        host = compile_host(root / "host")
        print("median cost per 1 ms doStep, pulse scenario (ns; cycle = set inputs + doStep + get outputs)")
        print(f"{'model':30s} {'C host':>9s} {'C cycle':>9s} {'fmpy':>9s} {'pythonfmu':>11s} {'ratio':>7s}")
        for label, model, integers in ROWS:
            r = bench_model(model, host, root, integers)
            ratio = r["python_do_step_ns"] / r["do_step_ns"]
            print(f"{label:30s} {r['do_step_ns']:9.0f} {r['cycle_ns']:9.0f} {r['fmpy_ns']:9.0f} "
                  f"{r['python_do_step_ns']:11.0f} {ratio:6.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
