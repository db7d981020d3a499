"""Benchmark of `flexlink sweep` (not a test): 1000 runs of the native AMM pulse (5 s at 1 ms)
and of the native SLFM pulse (3 s at 1 ms), each

- in a bare loop in this process (the sweep's batch code, no Dask),
- on a Dask LocalCluster with 1 worker process, and with 2,

with the same samples and batches, in five interleaved rounds of 200 runs per mode (so that
the load of a shared machine falls on every mode alike). Prints the median runs/s of each
mode, the Dask overhead at 1 worker (target at most 10 %) and the speed-up at 2 workers
(target at least 1.8x); the clusters' start-up is timed apart (a fixed cost per sweep). For each model it also splits a run into
the FMU's own doStep time (measured in the C host, no Python in the process) and the Python
stepping loop around it. Results also go to bench/results/sweep.txt.
"""
from __future__ import annotations

import os
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from bench_native import host_bench  # noqa: E402
from flexlink.native import build_native_fmu, compile_host, unpack  # noqa: E402
from flexlink.sweep import plan_of  # noqa: E402
from flexlink.sweep.cluster import Cluster, default_batch_size, run_in_process, run_on_dask  # noqa: E402
from flexlink.sweep.spec import load_spec  # noqa: E402
from native_support import pulse_scenario  # noqa: E402

RUNS = int(os.environ.get("FLEXLINK_BENCH_RUNS", "1000"))
ROUNDS = 5
CASES = {
    "flexlink_tlfm_amm": ("tlfm_amm_pulse", "payload_mass", 0.08, 0.1, ["theta1", "alpha2"]),
    "flexlink_slfm": ("slfm_pulse", "link_stiffness", 0.6, 1.0, ["theta", "alpha"]),
}


def spec_file(folder: Path, model: str, fmu: Path) -> Path:
    scenario, parameter, low, high, outputs = CASES[model]
    path = folder / f"{model}.toml"
    path.write_text(textwrap.dedent(f"""
        scenario = "{scenario}"
        [fmu]
        path = "{fmu}"
        [sampling]
        method = "lhs"
        count = {RUNS}
        seed = 1
        [parameters.{parameter}]
        distribution = "uniform"
        low = {low}
        high = {high}
        """) + "".join(f"[outputs.{name}]\n" for name in outputs))
    return path


def timed(function, *args):
    start = time.perf_counter()
    value = function(*args)
    return time.perf_counter() - start, value


def bench_model(model: str, folder: Path, host: Path) -> list[str]:
    fmu = build_native_fmu(model, folder / "native")
    spec = load_spec(spec_file(folder, model, fmu))
    plan = plan_of(spec)
    samples = [(run, tuple(row)) for run, row in enumerate(spec.samples.tolist())]
    size = default_batch_size(len(samples), 2)
    lines = [f"{model}: {RUNS} runs of {spec.scenario_name} ({spec.grid.count} steps each) per "
             f"mode, batches of {size}, in {ROUNDS} interleaved rounds (load on a shared machine "
             f"falls on every mode alike); rates are medians over the rounds"]
    start1, one = timed(Cluster, None, 1)
    start2, two = timed(Cluster, None, 2)
    lines.append(f"  cluster start-up: {start1:.1f} s with 1 worker, {start2:.1f} s with 2 (not in the rates)")
    modes = {"bare loop (no Dask)": lambda chunk: run_in_process(plan, chunk, size),
             "Dask, 1 worker": lambda chunk: run_on_dask(one.client, plan, chunk, size),
             "Dask, 2 workers": lambda chunk: run_on_dask(two.client, plan, chunk, size)}
    rates = {label: [] for label in modes}
    failed = 0
    with one, two:
        for chunk in (samples[i::ROUNDS] for i in range(ROUNDS)):
            for label, run in modes.items():
                wall, results = timed(run, chunk)
                rates[label].append(len(chunk) / wall)
                failed += sum(r.status != "ok" for r in results)
    rate = {label: statistics.median(values) for label, values in rates.items()}
    for label, value in rate.items():
        spread = ", ".join(f"{v:.1f}" for v in rates[label])
        lines.append(f"  {label:<22} {value:8.1f} runs/s  (rounds: {spread})")
    alone, single, double = rate["bare loop (no Dask)"], rate["Dask, 1 worker"], rate["Dask, 2 workers"]
    lines.append(f"  Dask overhead at 1 worker: {100 * (alone / single - 1):+.1f} % (target <= 10 %)")
    lines.append(f"  speed-up at 2 workers: {double / single:.2f}x over 1 worker, {double / alone:.2f}x over "
                 f"the bare loop (target >= 1.8x); {failed} runs failed")
    unpacked = unpack(fmu, folder / f"{model}_unpacked")
    step_ns = host_bench(host, pulse_scenario(model, *unpacked[:2]), folder)["do_step_ns"]
    run_s = 1.0 / alone
    fmu_s = step_ns * 1e-9 * spec.grid.count
    lines.append(f"  one run: {1e3 * run_s:.2f} ms, of which the FMU's doStep {1e3 * fmu_s:.3f} ms "
                 f"({100 * fmu_s / run_s:.1f} %; {step_ns:.0f} ns per step in the C host) and the "
                 f"Python stepping loop (ctypes calls, inputs, outputs, metrics) the rest")
    return lines


def main() -> None:
    lines = [f"flexlink sweep benchmark, {os.cpu_count()} cores"]
    with tempfile.TemporaryDirectory(prefix="flexlink_bench_sweep_") as tmp:
        folder = Path(tmp)
        host = compile_host(folder / "host")
        for model in CASES:
            block = bench_model(model, folder, host)
            print("\n".join(block), flush=True)
            lines += block
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    (results / "sweep.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
