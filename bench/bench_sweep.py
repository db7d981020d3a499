"""Benchmark of `flexlink sweep` against its floor (not a test), in one run:

- the floor: the same native FMU stepped through the FMI 2.0 API from C (bench/floor.c: one
  instance reset between runs, the inputs set and the outputs read at every communication
  point, nothing else), compiled as the C test host is;
- libcosim (libcosimpy) and ecos on the same FMU, per step and per run;
- the fast path bare (the sweep's batches in this process, no Dask), on Dask with 1 and with
  2 workers (each the median of ROUNDS rounds, the three modes in turn), and the general
  path bare (the Python FMI loop, a shorter sweep);
- Dask's share: the fast path on Dask with 1 worker against the same batches bare (a slice
  of the end-to-end sweep: its first runs, keeping the trajectories that sweep keeps), the
  median over the rounds of the two measured back to back (on this shared machine a round's
  time swings by 20 % either way, the same for both modes; the pair's ratio cancels it);
- end to end, as a user runs it: `flexlink sweep SPEC --out DIR --workers 2` (start-up, FMU
  build, runs, outputs and report), split into the runs (the closing screen's time) and the
  rest, with the peak memory of all its processes together (the sum of their proportional
  set sizes and of their resident sets, sampled as PeakMemory says), against the floor
  measured again just before and just after it (the machine is shared: the load of the
  first measurement may have changed); END_TO_END_ROUNDS of them, the median ratio.

Cases: the AMM pulse (5 s at 1 ms, default inertia model), 2000 Monte-Carlo runs of
payload_mass (goal: within 1.5x of the floor over 2 cores); the SLFM pulse (3 s at 1 ms),
100 000 runs of link_stiffness (goal: within 3x); peak memory <= 2 GiB in both. With
FLEXLINK_BENCH_MILLION=1 also a 10^6-run SLFM sweep end to end. FLEXLINK_BENCH_SCALE (default
1) divides every run count, for a quick look. Results also go to bench/results/sweep.txt.
"""
from __future__ import annotations

import math
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

import psutil

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "dev"))

from c_host import unpack  # noqa: E402
from flexlink.build.native import FMI_HEADERS, build_native_fmu  # noqa: E402
from flexlink.build.toolchain import compile_native  # noqa: E402
from flexlink.catalog import MODELS  # noqa: E402
from flexlink.harness.scenario import load_scenario  # noqa: E402
from flexlink.paths import HARNESS  # noqa: E402
from flexlink.sweep import NOMINAL, nominal_values, plan_of  # noqa: E402
from flexlink.sweep.cluster import Cluster, batches, run_in_process, run_on_dask  # noqa: E402
from flexlink.sweep.rows import kept_runs  # noqa: E402
from flexlink.sweep.spec import load_spec  # noqa: E402

SCALE = int(os.environ.get("FLEXLINK_BENCH_SCALE", "1"))
CORES = 2
CASES = {  # model -> scenario, parameter, distribution, runs end to end, goal (x the floor)
    "flexlink_tlfm_amm": ("tlfm_amm_pulse", "payload_mass", 'distribution = "uniform"\nlow = 0.08\nhigh = 0.12',
                          2000, 1.5),
    "flexlink_slfm": ("slfm_pulse", "link_stiffness", 'distribution = "uniform"\nlow = 0.6\nhigh = 1.0',
                      100_000, 3.0),
}
BARE_RUNS = {"flexlink_tlfm_amm": 150, "flexlink_slfm": 7000}  # fast path, bare and on Dask, a round
ROUNDS = 9  # of each mode, the modes in turn: the median
END_TO_END_ROUNDS = 3  # CLI sweeps of each case, each against its own floor: the median
GENERAL_RUNS = {"flexlink_tlfm_amm": 100, "flexlink_slfm": 300}      # the Python FMI loop
FLOOR_RUNS = {"flexlink_tlfm_amm": 100, "flexlink_slfm": 2000}       # per pass of floor.c
MILLION = 1_000_000
GIB = 2**30


def spec_file(folder: Path, model: str, runs: int, fmu: Path | None = None) -> Path:
    scenario, parameter, distribution, _, _ = CASES[model]
    source = f'path = "{fmu}"' if fmu else f'model = "{model}"\nvariant = "native"'
    path = folder / f"{model}_{runs}.toml"
    path.write_text(f'scenario = "{scenario}"\n[fmu]\n{source}\n[sampling]\nmethod = "montecarlo"\n'
                    f'count = {runs}\nseed = 1\n[parameters.{parameter}]\n{distribution}\n')
    return path


def floor_scenario(model: str, binary: Path, guid: str, path: Path) -> Path:
    """floor.c's scenario: the harness case's grid and input edges, the swept parameter over
    the range the sweep draws from."""
    name, parameter, distribution, _, _ = CASES[model]
    case = load_scenario(HARNESS / name / "scenario.toml")
    interface = MODELS[model].interface
    low, high = (float(line.split("=")[1]) for line in distribution.splitlines()[1:])
    lines = [f"library {binary}", f"guid {guid}", f"step {case.grid.step!r}", f"steps {case.grid.count}",
             f"runs {FLOOR_RUNS[model] // SCALE or 1}",
             f"vary {interface[parameter].value_reference} {low!r} {high!r}"]
    lines += [f"input {v.value_reference}" for v in interface.inputs]
    lines += [f"output {v.value_reference}" for v in interface.outputs]
    lines += [f"at {k} {interface[signal.name].value_reference} {signal.value_at_index(k)!r}"
              for signal in case.inputs_of(model) for k in sorted({0, *signal.edges}) if k < case.grid.count]
    path.write_text("\n".join(lines) + "\n")
    return path


def floor_run_seconds(model: str, fmu: Path, folder: Path) -> float:
    """floor.c's median cost of one run."""
    program = compile_native("x86_64-linux", [HERE / "floor.c"], folder / "floor", [FMI_HEADERS], shared=False,
                             libraries=("dl",))
    binary, guid, _ = unpack(fmu, folder / f"{model}_unpacked")
    scenario = floor_scenario(model, binary, guid, folder / f"{model}_floor.txt")
    out = subprocess.run([str(program), str(scenario)], capture_output=True, text=True, check=True).stdout
    return float(dict(line.split() for line in out.splitlines())["run_ns"]) * 1e-9


def rate(function) -> tuple[float, object]:
    start = time.perf_counter()
    value = function()
    return time.perf_counter() - start, value


class PeakMemory:
    """The largest sums over a process and its children of their resident set sizes (RSS: a
    page that several processes share counts in each, so the sum bounds the memory they use
    together from above; /proc/PID/statm, every 50 ms) and of their proportional set sizes
    (PSS: a page that n processes share counts 1/n in each, so the sum is the memory they use
    together; every PSS_INTERVAL, and when the RSS sum reaches a new peak, at most every
    PSS_GAP). PSS is dear: the kernel walks each process's page tables for it, about 2 ms a
    process; taken every 50 ms it cost a sixth of a core, which a sweep on two busy cores
    lost. The list of children is taken once a second (walking every process of the machine
    at each sample took a tenth of a core)."""

    PSS_INTERVAL, PSS_GAP = 1.0, 0.5

    def __init__(self, pid: int):
        self.root, self.peak, self.peak_rss, self._stop = psutil.Process(pid), 0, 0, threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()

    def _sample(self):
        processes, listed, measured = [self.root], -math.inf, -math.inf
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if now - listed >= 1.0:
                    processes, listed = [self.root, *self.root.children(recursive=True)], now
                rss = sum(p.memory_info().rss for p in processes)
                if (now - measured >= self.PSS_INTERVAL
                        or (rss > self.peak_rss and now - measured >= self.PSS_GAP)):
                    self.peak = max(self.peak, sum(p.memory_full_info().pss for p in processes))
                    measured = now
                self.peak_rss = max(self.peak_rss, rss)
            except psutil.Error:
                listed = -math.inf  # a process ended: take the list again at once
            self._stop.wait(0.05)

    def stop(self) -> tuple[int, int]:
        """The peaks of the PSS and of the RSS sums (bytes)."""
        self._stop.set()
        self._thread.join()
        return self.peak, self.peak_rss


def end_to_end(spec: Path, out: Path) -> tuple[float, float, int, int]:
    """Wall time, the runs' part of it (the closing screen's time: from the end of the build
    to the last row, start-up of the cluster included) and peak memory (bytes, every process:
    PSS and RSS sums, PeakMemory) of the CLI, as a user runs it."""
    flexlink = Path(sys.executable).with_name("flexlink")
    start = time.perf_counter()
    process = subprocess.Popen([str(flexlink), "sweep", str(spec), "--out", str(out), "--workers", str(CORES)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    memory = PeakMemory(process.pid)
    stdout, stderr = process.communicate()
    wall = time.perf_counter() - start
    peak, peak_rss = memory.stop()
    if process.returncode != 0:
        raise RuntimeError(f"flexlink sweep failed ({process.returncode}): {stderr[-2000:]}")
    runs = float(re.search(r" in ([0-9.]+) s on ", stdout).group(1))
    return wall, runs, peak, peak_rss


@dataclass(frozen=True)
class EndToEnd:
    """One CLI sweep against the floor measured just before and just after it (their mean:
    the machine is shared, and its speed may change between the block of bench_model and
    this sweep)."""
    runs: int        # the samples, besides the nominal run
    wall: float
    running: float   # the runs (the closing screen's time)
    before: float    # the floor's cost of one run, just before and just after
    after: float
    peak: int        # PSS sum, bytes
    peak_rss: int    # RSS sum, bytes

    @property
    def floor(self) -> float:
        return (self.before + self.after) / 2

    @property
    def floor_wall(self) -> float:
        """The floor's time for every run, the nominal one included, over CORES cores."""
        return (self.runs + 1) * self.floor / CORES

    @property
    def ratio(self) -> float:
        return self.wall / self.floor_wall


def end_to_end_round(model: str, runs: int, fmu: Path, folder: Path) -> EndToEnd:
    before = floor_run_seconds(model, fmu, folder)
    wall, running, peak, peak_rss = end_to_end(spec_file(folder, model, runs), folder / f"{model}_{runs}_out")
    after = floor_run_seconds(model, fmu, folder)
    return EndToEnd(runs, wall, running, before, after, peak, peak_rss)


def end_to_end_line(model: str, runs: int, fmu: Path, folder: Path, goal: float | None, rounds: int) -> str:
    """`rounds` CLI sweeps in turn, each against its own floor; the verdict on the median of
    their ratios (a single sweep's ratio moved by 0.1x-0.2x between runs minutes apart),
    the memory the largest of the rounds."""
    done = [end_to_end_round(model, runs, fmu, folder) for _ in range(rounds)]
    middle = sorted(done, key=lambda e: e.ratio)[len(done) // 2]
    peak, peak_rss = max(e.peak for e in done), max(e.peak_rss for e in done)
    verdict = f"goal {goal}x: {'met' if middle.ratio <= goal else 'NOT met'}; " if goal else ""
    each = "; ".join(f"{e.wall:.1f} s = {e.ratio:.2f}x (floor {1e3 * e.before:.3f} / {1e3 * e.after:.3f} ms, "
                     f"runs {e.running:.1f} s, the rest {e.wall - e.running:.1f} s)" for e in done)
    return (f"  end to end, flexlink sweep --workers {CORES}, {runs} runs, median of {rounds}: {middle.wall:.1f} s = "
            f"{middle.ratio:.2f}x the floor over {CORES} cores ({middle.floor_wall:.1f} s at {1e3 * middle.floor:.3f} ms "
            f"per run; {verdict}runs {middle.running:.1f} s, the rest {middle.wall - middle.running:.1f} s: start-up, "
            f"build, outputs and report); peak memory {peak / GIB:.2f} GiB (PSS, all processes; goal <= 2 GiB: "
            f"{'met' if peak <= 2 * GIB else 'NOT met'}; their RSS summed {peak_rss / GIB:.2f} GiB)\n"
            f"    each (the floor just before / after): {each}")


def _process_seconds() -> float:
    return time.process_time()


def cpu_seconds(client) -> float:
    """CPU time (user and system) of this process and, with a client, of its workers."""
    workers = sum(client.run(_process_seconds).values()) if client is not None else 0.0
    return time.process_time() + workers


def samples_of(spec):
    return [(NOMINAL, nominal_values(spec))] + [(run, tuple(row)) for run, row in enumerate(spec.samples.tolist())]


def bench_model(model: str, folder: Path, one: Cluster, two: Cluster) -> tuple[list[str], Path]:
    """The lines of everything but the end-to-end runs, and the FMU they ran."""
    scenario, parameter, *_ = CASES[model]
    fmu = build_native_fmu(model, folder / "native", targets=["x86_64-linux"])  # as the sweep builds it
    floor = floor_run_seconds(model, fmu, folder)
    lines = [f"{model}: {scenario}, runs of {parameter}; floor (bench/floor.c, C, FMI 2.0): "
             f"{1e3 * floor:.3f} ms per run, {1 / floor:.0f} runs/s per core"]
    bare = load_spec(spec_file(folder, model, BARE_RUNS[model] // SCALE, fmu))
    # a slice of the end-to-end sweep: its first runs, with the trajectories it keeps for the
    # envelopes (rows.kept_runs of its run count: 2000 of 100 000 SLFM runs, 2 %), not those of
    # a sweep of the slice's length (2000 of 7000, 29 %, each sent from the worker to the client)
    plan, samples = replace(plan_of(bare), kept_runs=kept_runs(CASES[model][3] // SCALE) | {NOMINAL}), samples_of(bare)
    modes = {"fast path, bare (no Dask)": (lambda: run_in_process(plan, samples), 1),
             "fast path, Dask 1 worker": (lambda: run_on_dask(one.client, plan, samples, workers=1), 1),
             "fast path, Dask 2 workers": (lambda: run_on_dask(two.client, plan, samples, workers=2), 2)}
    clients = {"fast path, bare (no Dask)": None, "fast path, Dask 1 worker": one.client,
               "fast path, Dask 2 workers": two.client}
    rounds = {label: [] for label in modes}
    cpu = {label: [] for label in modes}
    for _ in range(ROUNDS):  # the modes in turn, so that a change of the machine's load hits each
        for label, (function, _) in modes.items():
            before = cpu_seconds(clients[label])
            rounds[label].append(rate(function)[0])
            cpu[label].append(cpu_seconds(clients[label]) - before)
    walls = {label: statistics.median(times) for label, times in rounds.items()}
    for label, (_, cores) in modes.items():
        per_run = walls[label] / len(samples)
        lines.append(f"  {label:<28} {len(samples) / walls[label]:9.0f} runs/s  ({len(samples)} runs, "
                     f"{len(batches(samples, None, cores, plan))} batches, median of {ROUNDS}; "
                     f"{per_run * cores / floor:.2f}x the floor per core)")
    lines.append(share_line(rounds["fast path, Dask 1 worker"], rounds["fast path, bare (no Dask)"],
                            cpu["fast path, Dask 1 worker"], cpu["fast path, bare (no Dask)"]))
    lines += engines(model, fmu, floor, folder)
    general = load_spec(spec_file(folder, model, GENERAL_RUNS[model] // SCALE, fmu))
    general_samples = samples_of(general)
    wall, _ = rate(lambda: run_in_process(plan_of(general, "general"), general_samples, 20))
    lines.append(f"  {'general path, bare':<28} {len(general_samples) / wall:9.0f} runs/s  "
                 f"({len(general_samples)} runs; {wall / len(general_samples) / floor:.1f}x the floor)")
    return lines, fmu


def share_line(dask: list[float], bare: list[float], dask_cpu: list[float], bare_cpu: list[float]) -> str:
    """Dask's share: the median over the rounds of Dask 1 worker against bare, each pair
    measured back to back, with the quartiles of those ratios and the ratio of the medians."""
    ratios = [d / b - 1 for d, b in zip(dask, bare)]
    cpu_ratios = [d / b - 1 for d, b in zip(dask_cpu, bare_cpu)]
    share = statistics.median(ratios)
    low, _, high = statistics.quantiles(ratios, n=4)
    of_medians = statistics.median(dask) / statistics.median(bare) - 1
    return (f"  Dask's share: 1 worker against bare, the median of {len(ratios)} back-to-back pairs "
            f"{100 * share:+.1f} % (goal <= 10 %: {'met' if share <= 0.10 else 'NOT met'}; quartiles "
            f"{100 * low:+.1f} % and {100 * high:+.1f} %; the ratio of the medians {100 * of_medians:+.1f} %); in CPU "
            f"time (the worker's and this process's, which holds the scheduler and the nannies, against this "
            f"process's bare) {100 * statistics.median(cpu_ratios):+.1f} %")


def end_to_end_lines(model: str, fmu: Path, folder: Path) -> list[str]:
    """The sweeps as a user runs them (with no other cluster of the benchmark alive)."""
    _, _, _, runs, goal = CASES[model]
    lines = [end_to_end_line(model, runs // SCALE, fmu, folder, goal, END_TO_END_ROUNDS)]
    if model == "flexlink_slfm" and os.environ.get("FLEXLINK_BENCH_MILLION") == "1":
        lines.append(end_to_end_line(model, MILLION // SCALE, fmu, folder, None, 1))
    return lines


def engines(model: str, fmu: Path, floor: float, folder: Path) -> list[str]:
    """Existing engines on the same FMU: libcosim (libcosimpy: a new execution per run, stepped
    by simulate_until with a last-value observer) and ecos (its command-line program, one
    process per run). Per-step cost from a run of the scenario's length and one 10 times as
    long; the rest is the cost per run."""
    import shutil
    import ecospy
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.ERROR)
    case = load_scenario(HARNESS / CASES[model][0] / "scenario.toml").grid
    lengths = (case.stop, 10 * case.stop)

    def libcosim(stop: float) -> float:
        start = time.perf_counter()
        execution = CosimExecution.from_step_size(step_size=round(case.step * 1e9))
        execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmu), instance_name="bench"))
        execution.add_observer(observer=CosimObserver.create_last_value())
        execution.simulate_until(target_time=round(stop * 1e9))
        return time.perf_counter() - start

    ecos = folder / "ecos"
    shutil.copy(Path(ecospy.__file__).parent / "binaries" / "ecos", ecos)
    ecos.chmod(0o755)

    def ecos_run(stop: float) -> float:
        start = time.perf_counter()
        subprocess.run([str(ecos), "simulate", "--path", str(fmu), "--stepSize", repr(case.step), "--stopTime",
                        repr(stop + case.step / 2), "--noParallel"], cwd=folder, check=True, capture_output=True)
        return time.perf_counter() - start

    lines = []
    floor_step = floor / case.count
    for name, function in (("libcosim (libcosimpy)", libcosim), ("ecos (command line)", ecos_run)):
        short, long = (min(function(stop) for _ in range(3)) for stop in lengths)
        per_step = (long - short) / (9 * case.count)
        lines.append(f"  {name:<28} {1e6 * per_step:7.2f} us per step ({per_step / floor_step:.0f}x the floor's), "
                     f"{1e3 * (short - per_step * case.count):.1f} ms more per run: a run costs "
                     f"{short / floor:.0f}x the floor")
    return lines


def main() -> None:
    lines = [f"flexlink sweep benchmark, {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC, "
             f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average "
             f"{os.getloadavg()[0]:.1f} at the start"]
    with tempfile.TemporaryDirectory(prefix="flexlink_bench_sweep_") as tmp:
        folder = Path(tmp)
        blocks, fmus = {}, {}
        with Cluster(None, 1) as one, Cluster(None, 2) as two:
            for model in CASES:
                blocks[model], fmus[model] = bench_model(model, folder, one, two)
                print("\n".join(blocks[model]), flush=True)
        for model, block in blocks.items():
            ends = end_to_end_lines(model, fmus[model], folder)
            print(f"{model}:\n" + "\n".join(ends), flush=True)
            lines += block + ends
    lines.append(f"load average at the end {os.getloadavg()[0]:.1f}")
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    (results / "sweep.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
