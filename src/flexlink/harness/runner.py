"""Running cases: each in its own worker process, a few at a time, with a timeout.

A worker simulates its case with fmpy (debug logging on, every message to the case's log
file, together with anything the FMU prints on stdout/stderr; an open-loop FMI 2.0
co-simulation case on cs_master.py, fmpy's calls without its per-step overhead, a closed loop
on loop_master.py), computes the metrics and
writes the case's CSV and plot. An FMU that aborts or hangs takes down only its worker; the
parent turns that into a failed case with the log's tail.
"""
from __future__ import annotations

import faulthandler
import multiprocessing
import os
import signal
import sys
import time
import traceback
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from pathlib import Path

import numpy as np

from .cases import Case
from .report import discard_case_files
from .worker_server import worker_context

LOG_TAIL_LINES = 30
LOG_LINE_CHARS = 200


@dataclass
class CaseResult:
    case: Case
    status: str                      # "pass", "fail" or "error" (did not produce a result)
    message: str = ""
    outputs: list = field(default_factory=list)   # OutputMetrics, in scenario order
    wall_time: float = 0.0           # the whole case: worker start to result (s)
    folder: Path | None = None       # the case's report folder
    log: str = ""                    # tail of the FMU's log, kept when the case did not pass
    loop_metrics: list = field(default_factory=list)  # closed loop: (run, reference) LoopMetrics per joint

    @property
    def passed(self) -> bool:
        return self.status == "pass"

    def margins(self) -> dict[str, float]:
        """Per output: error / bound (the largest over the criteria checked; below 1 passes)."""
        from .metrics import margin
        bounds = self.case.bounds
        return {m.name: margin(m, bounds[m.name]) for m in self.outputs}

    def worst(self):
        """The output that came closest to (or went furthest past) its bound."""
        if not self.outputs:
            return None
        margins = self.margins()
        return max(self.outputs, key=lambda m: margins[m.name])


MODEL_EXCHANGE_TOLERANCE = 1e-10


def simulate(case: Case, log) -> np.ndarray:
    """The case's run, from the FMU unpacked within the archive limits (inputs/fmu_archive.py)."""
    import tempfile
    from ..inputs.fmu_archive import extract_fmu
    with tempfile.TemporaryDirectory(prefix="flexlink_case_") as folder:
        plant = extract_fmu(case.fmu.path, Path(folder) / "plant")
        if case.scenario.loop is not None:
            return _simulate_loop(case, plant, extract_fmu(case.controller.path, Path(folder) / "controller"), log)
        return _simulate(case, plant, log)


def _fmu_logger(log):
    def logger(environment, instance, status, category, message):
        text = message.decode(errors="replace") if isinstance(message, bytes) else str(message)
        category = category.decode(errors="replace") if isinstance(category, bytes) else category
        name = instance.decode(errors="replace") if isinstance(instance, bytes) else instance
        log.write(f"[{name}] [{category}] status {status}: {text}\n")
        log.flush()
    return logger


def _simulate_loop(case: Case, plant: Path, controller: Path, log) -> np.ndarray:
    from .loop_master import run_loop
    from .loop_metrics import recorded_signals
    loop = case.scenario.loop
    return run_loop(plant, loop.plant_parameters, controller, loop.controller_parameters, case.scenario.grid,
                    recorded_signals(loop), _fmu_logger(log))


def _simulate(case: Case, unzipped: Path, log) -> np.ndarray:
    from fmpy import read_model_description, simulate_fmu
    from ..inputs.signals import input_table
    from .cs_master import applies, run_cs
    grid = case.scenario.grid
    logger = _fmu_logger(log)
    table = input_table(case.scenario.inputs_of(case.model), grid)
    outputs = list(case.scenario.tolerances)
    description = read_model_description(str(unzipped), validate=True)  # as simulate_fmu reads it
    # co-simulation: the harness's master makes fmpy's calls without its per-step overhead
    # (cs_master.py), where it gives what simulate_fmu would
    if case.fmu.interface == "CoSimulation" and applies(description, table, grid, outputs):
        return run_cs(unzipped, description, grid, table, dict(case.scenario.start_values), outputs, logger)
    # Model Exchange: fmpy's CVode, tight enough for the co-simulation bounds; one sample per
    # communication point, as in co-simulation
    solver = ({"solver": "CVode", "relative_tolerance": MODEL_EXCHANGE_TOLERANCE, "record_events": False}
              if case.fmu.interface == "ModelExchange" else {})
    return simulate_fmu(str(unzipped), fmi_type=case.fmu.interface, start_time=grid.start, stop_time=grid.stop,
                        output_interval=grid.step, input=table, model_description=description,
                        start_values=dict(case.scenario.start_values), output=outputs,
                        debug_logging=True, logger=logger, **solver)


def evaluate(case: Case, result: np.ndarray) -> tuple[str, str, list]:
    from .metrics import compare
    grid = case.scenario.grid
    t = np.asarray(result["time"], dtype=float)
    if len(t) == 0 or t[-1] < grid.stop - 0.5 * grid.step:
        last = t[-1] if len(t) else grid.start
        return "fail", f"the simulation stopped at t = {last:g} s before stop = {grid.stop:g} s", []
    ref = case.reference.data
    metrics = [compare(name, t, np.asarray(result[name], dtype=float), ref["time"], ref[name], tolerance)
               for name, tolerance in case.bounds.items()]
    failed = [m for m in metrics if not m.passed]
    message = "; ".join(f"{m.name}: {', '.join(m.reasons)}" for m in failed)
    return ("fail" if failed else "pass"), message, metrics


def execute(case: Case, folder: Path, log) -> CaseResult:
    """Everything a worker does for one case; runs inside the worker process."""
    from .report import write_case_files
    from ..inputs.errors import InputError
    try:
        result = simulate(case, log)
    except InputError as error:  # the FMU could not be unpacked within the limits
        return CaseResult(case, "error", str(error), folder=folder)
    except Exception as error:
        log.write(traceback.format_exc())
        log.flush()
        return CaseResult(case, "error", f"fmpy: {type(error).__name__}: {error}", folder=folder)
    status, message, metrics = evaluate(case, result)
    write_case_files(case, result, folder)
    outcome = CaseResult(case, status, message, metrics, folder=folder)
    if case.scenario.loop is not None:
        from .loop_metrics import compared_metrics
        outcome.loop_metrics = compared_metrics(case.scenario.loop, result, case.reference.data)
    return outcome


def _worker(case: Case, folder: Path, connection, environment: dict[str, str]) -> None:
    # the caller's environment as it is now: the server the worker forked from holds the one
    # of its own start (a limit or the figure store set since would not reach the case)
    os.environ.clear()
    os.environ.update(environment)
    folder.mkdir(parents=True, exist_ok=True)
    log = open(folder / "fmu.log", "w", buffering=1)
    # the FMU's own prints and a C library's abort message land in the case log
    os.dup2(log.fileno(), 1)
    os.dup2(log.fileno(), 2)
    sys.stdout = sys.stderr = log  # Python-level prints too, whatever the parent had there
    # no Python stack dump on a fatal signal (pytest enables one on its own copy of stderr):
    # the log's tail should show the FMU's last messages, not a page of harness frames
    faulthandler.disable()
    try:
        outcome = execute(case, folder, log)
    except BaseException as error:  # a harness bug must still come back as a result
        log.write(traceback.format_exc())
        outcome = CaseResult(case, "error", f"harness: {type(error).__name__}: {error}", folder=folder)
    log.flush()
    # the parent has the case already; sending it back would copy the reference data
    outcome.case = None
    connection.send(outcome)
    connection.close()
    # skip interpreter teardown: pythonfmu FMUs can abort at exit, and the
    # result is already safe with the parent
    os._exit(0)


def log_tail(folder: Path) -> str:
    try:
        lines = (folder / "fmu.log").read_text(errors="replace").splitlines()
    except OSError:
        return ""
    return "\n".join(line if len(line) <= LOG_LINE_CHARS else line[:LOG_LINE_CHARS] + " ..."
                     for line in lines[-LOG_TAIL_LINES:])


def _died(case: Case, folder: Path, exitcode: int | None, wall: float) -> CaseResult:
    if exitcode is not None and exitcode < 0:
        how = f"killed by {signal.Signals(-exitcode).name}"
    else:
        how = f"exited with status {exitcode}"
    return CaseResult(case, "error", f"worker process {how} without a result", wall_time=wall, folder=folder)


@dataclass
class _Running:
    case: Case
    process: multiprocessing.Process
    connection: object
    started: float
    deadline: float


def expected_cost(case: Case) -> float:
    """Relative run time: communication steps, times ten for our pythonfmu variant of a model
    that integrates with error control inside each step (the AMM in Python: 0.5-1 ms a step,
    against 0.05-0.15 ms for every other case, fmpy's master included). Our pythonfmu FMUs
    carry the model's identifier itself, the native ones a suffix."""
    from ..catalog import MODELS
    model = MODELS.get(case.model)
    python_amm = (model is not None and model.interface.needs_tolerance
                  and case.fmu.identifier == case.model)
    return (10.0 if python_amm else 1.0) * case.scenario.grid.count


def run_cases(cases: list[Case], report: Path, jobs: int = 2, timeout: float | None = None,
              progress=None) -> list[CaseResult]:
    """Results in the order of `cases`. `timeout` overrides each scenario's own."""
    context = worker_context()
    # longest first, so that a slow case does not start last and leave a core idle
    pending = sorted(enumerate(cases), key=lambda item: -expected_cost(item[1]))
    running: dict[int, _Running] = {}
    results: dict[int, CaseResult] = {}
    while pending or running:
        while pending and len(running) < max(1, jobs):
            index, case = pending.pop(0)
            running[index] = _start(context, case, report, timeout)
        _collect(running, results, report, progress)
    return [results[i] for i in range(len(cases))]


def _start(context, case, report, timeout) -> _Running:
    receive, send = context.Pipe(duplex=False)
    process = context.Process(target=_worker, args=(case, report / case.slug, send, dict(os.environ)),
                              daemon=True)
    sys.stdout.flush()
    sys.stderr.flush()
    process.start()
    send.close()
    now = time.monotonic()
    return _Running(case, process, receive, now, now + (timeout or case.scenario.timeout))


def _collect(running, results, report, progress) -> None:
    waitables = [r.connection for r in running.values()] + [r.process.sentinel for r in running.values()]
    next_deadline = min(r.deadline for r in running.values())
    wait(waitables, timeout=max(0.0, next_deadline - time.monotonic()))
    for index, item in list(running.items()):
        result = _poll(item, report)
        if result is not None:
            results[index] = result
            del running[index]
            if progress:
                progress(result)


def _poll(item: _Running, report: Path) -> CaseResult | None:
    result = _outcome(item, report)
    if result is not None:
        result.case = item.case
        result.wall_time = time.monotonic() - item.started
        if not result.passed:
            result.log = log_tail(report / item.case.slug)
        if result.status == "error":  # no result: nothing of an earlier run may stand for it
            discard_case_files(report / item.case.slug)
    return result


def _outcome(item: _Running, report: Path) -> CaseResult | None:
    folder = report / item.case.slug
    wall = time.monotonic() - item.started
    if item.connection.poll():
        try:
            result = item.connection.recv()
        except EOFError:
            result = None
        item.process.join(5)
        if item.process.is_alive():
            item.process.kill()
        if result is not None:
            return result
        return _died(item.case, folder, item.process.exitcode, wall)
    if not item.process.is_alive():
        item.process.join()
        return _died(item.case, folder, item.process.exitcode, wall)
    if time.monotonic() >= item.deadline:
        item.process.kill()
        item.process.join()
        return CaseResult(item.case, "error", f"timed out after {wall:.1f} s (limit "
                          f"{item.deadline - item.started:g} s); worker killed", wall_time=wall,
                          folder=folder)
    return None
