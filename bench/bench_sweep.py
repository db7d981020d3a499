"""Benchmark of `flexlink sweep` (not a test): 1000 runs of the native AMM pulse (5 s at 1 ms)
and of the native SLFM pulse (3 s at 1 ms), each

- in a bare loop in this process (the sweep's batch code, no Dask),
- on a Dask LocalCluster with 1 worker process, and with 2,

with the same samples and batches. Prints runs/s, the Dask overhead at 1 worker (target at
most 10 %) and the speed-up at 2 workers (target at least 1.8x); the cluster's start-up is
timed apart (a fixed cost per sweep, not per run). For each model it also splits a run into
the FMU's own doStep time (measured in the C host, no Python in the process) and the Python
stepping loop around it. Results also go to bench/results/sweep.txt.
"""
from __future__ import annotations

import os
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
from flexlink.sweep.execute import Cluster, default_batch_size, run_in_process, run_on_dask  # noqa: E402
from flexlink.sweep.sampling import sample_table  # noqa: E402
from flexlink.sweep.spec import load_spec  # noqa: E402
from native_support import pulse_scenario  # noqa: E402

RUNS = int(os.environ.get("FLEXLINK_BENCH_RUNS", "1000"))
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
    values = sample_table(spec.parameters, spec.method, spec.count, spec.seed)
    samples = [(run, tuple(row)) for run, row in enumerate(values.tolist())]
    size = default_batch_size(len(samples), 2)
    bare, results = timed(run_in_process, plan, samples, size)
    failed = sum(r.status != "ok" for r in results)
    lines = [f"{model}: {RUNS} runs of {spec.scenario_name} ({spec.grid.count} steps each), "
             f"batches of {size}; {failed} runs failed"]
    rates = {"bare loop (no Dask)": RUNS / bare}
    for workers in (1, 2):
        start, cluster = timed(Cluster, None, workers)
        with cluster:
            wall, _ = timed(run_on_dask, cluster.client, plan, samples, size)
        rates[f"Dask, {workers} worker{'s' if workers > 1 else ''}"] = RUNS / wall
        lines.append(f"  cluster start-up with {workers} worker(s): {start:.1f} s (not in the rates)")
    for label, rate in rates.items():
        lines.append(f"  {label:<22} {rate:8.1f} runs/s")
    one, two, alone = rates["Dask, 1 worker"], rates["Dask, 2 workers"], rates["bare loop (no Dask)"]
    lines.append(f"  Dask overhead at 1 worker: {100 * (alone / one - 1):+.1f} % (target <= 10 %)")
    lines.append(f"  speed-up at 2 workers: {two / one:.2f}x over 1 worker, {two / alone:.2f}x over the "
                 "bare loop (target >= 1.8x)")
    unpacked = unpack(fmu, folder / f"{model}_unpacked")
    step_ns = host_bench(host, pulse_scenario(model, *unpacked[:2]), folder)["do_step_ns"]
    run_s = bare / RUNS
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
