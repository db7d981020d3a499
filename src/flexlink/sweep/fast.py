"""The fast path of a sweep: a whole batch of runs of a native FMU stepped in C.

The runner (runner.c beside this module) is compiled once per sweep for the machine the sweep
starts on, with the FMUs' own toolchain (flexlink.build.toolchain), and its bytes travel with the
run plan; each worker process loads it once through ctypes beside the unpacked FMU. It makes
the general path's FMI calls in the general path's order (see runner.c), so a batch gives the
same outputs bit for bit on either path; the metrics of both come from flexlink.sweep.metrics.

A worker that cannot load the runner (another platform than the client's) runs the general
path instead: the rows are the same, only slower.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np


RUNNER_SOURCE = Path(__file__).with_name("runner.c")
MESSAGE_SIZE = 2048  # runner.c's, fmpy's logger proxy's
# outcome.call: runner.c's enum, in its order (0: the run completed)
CALLS = (None, "fmi2Instantiate", "fmi2Reset", "fmi2SetupExperiment", "fmi2SetReal", "fmi2SetInteger",
         "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2GetReal")

_uint_p = ctypes.POINTER(ctypes.c_uint)
_double_p = ctypes.POINTER(ctypes.c_double)


class _Plan(ctypes.Structure):
    _fields_ = [("start", ctypes.c_double), ("step", ctypes.c_double), ("steps", ctypes.c_long),
                ("tolerance_defined", ctypes.c_int), ("tolerance", ctypes.c_double),
                ("n_inputs", ctypes.c_size_t), ("n_changes", ctypes.c_size_t), ("n_reals", ctypes.c_size_t),
                ("n_integers", ctypes.c_size_t), ("n_outputs", ctypes.c_size_t),
                ("input_vr", _uint_p), ("change_step", ctypes.POINTER(ctypes.c_long)),
                ("change_values", _double_p), ("real_vr", _uint_p), ("integer_vr", _uint_p),
                ("output_vr", _uint_p)]


class _Outcome(ctypes.Structure):
    _fields_ = [("call", ctypes.c_int), ("status", ctypes.c_int), ("step", ctypes.c_long),
                ("logged", ctypes.c_int), ("message", ctypes.c_char * MESSAGE_SIZE)]


def host_target() -> str | None:
    """This machine's key in flexlink's TARGETS, or None for a machine it has none for."""
    machine = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(
        platform.machine().lower())
    system = {"linux": "linux", "win32": "windows", "darwin": "darwin"}.get(sys.platform)
    return f"{machine}-{system}" if machine and system else None


@functools.cache
def runner_binary() -> bytes | None:
    """The runner compiled for this machine (once per process), or None when it cannot be
    (no compiler, an unknown platform): the sweep then takes the general path."""
    from ..build.native import FMI_HEADERS
    from ..build.toolchain import TARGETS, CompileError, compile_native
    target = host_target()
    if target is None:
        return None
    with tempfile.TemporaryDirectory(prefix="flexlink_runner_") as folder:
        out = Path(folder) / f"runner{TARGETS[target].library_suffix}"
        try:
            return compile_native(target, [RUNNER_SOURCE], out, [FMI_HEADERS], libraries=("dl",)).read_bytes()
        except CompileError:
            return None


def _array(values, ctype):
    return (ctype * max(1, len(values)))(*values)


class Runner:
    """The runner loaded in this process with one FMU's binary, and the plan in C form."""

    def __init__(self, plan, folder: Path):
        from fmpy import platform as fmi_platform, sharedLibraryExtension
        digest = hashlib.sha256(plan.runner).hexdigest()[:16]
        library = folder / f"flexlink_runner_{digest}{Path(sharedLibraryExtension).suffix or '.so'}"
        if not library.exists():
            library.write_bytes(plan.runner)
        self.dll = ctypes.CDLL(str(library))  # ctypes releases the GIL for the batch
        self.dll.runner_load.restype = ctypes.c_void_p
        self.dll.runner_load.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t]
        self.dll.runner_batch.restype = ctypes.c_long
        self.dll.runner_batch.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p,
                                          ctypes.POINTER(_Plan), ctypes.c_size_t, _double_p,
                                          ctypes.POINTER(ctypes.c_int), _double_p, ctypes.POINTER(_Outcome)]
        binary = folder / "binaries" / fmi_platform / f"{plan.identifier}{sharedLibraryExtension}"
        error = ctypes.create_string_buffer(1024)
        self.handle = self.dll.runner_load(str(binary).encode(), error, len(error))
        if not self.handle:
            raise OSError(error.value.decode(errors="replace"))
        self.guid = plan.guid.encode()
        self.resources = (folder / "resources").as_uri().encode()
        self.use(plan)

    def use(self, plan) -> None:
        """Take this plan for the next batches: one loaded FMU serves every sweep of it in
        this process, each with its own parameters, inputs and outputs."""
        self.plan = plan
        self._c_plan, self._keep = self._plan_struct(plan)

    @staticmethod
    def _plan_struct(plan):
        changes = [k for k, _ in plan.input_changes]
        values = [v for _, row in plan.input_changes for v in row]
        settings = list(plan.fixed) + [(r, None, i) for r, i in zip(plan.parameter_refs, plan.parameter_integer)]
        arrays = dict(input_vr=_array(plan.input_refs, ctypes.c_uint),
                      change_step=_array(changes, ctypes.c_long), change_values=_array(values, ctypes.c_double),
                      real_vr=_array([r for r, _, i in settings if not i], ctypes.c_uint),
                      integer_vr=_array([r for r, _, i in settings if i], ctypes.c_uint),
                      output_vr=_array(plan.output_refs, ctypes.c_uint))
        c_plan = _Plan(start=plan.start, step=plan.step, steps=plan.steps,
                       tolerance_defined=int(plan.tolerance is not None), tolerance=plan.tolerance or 0.0,
                       n_inputs=len(plan.input_refs), n_changes=len(changes),
                       n_reals=sum(not i for _, _, i in settings), n_integers=sum(bool(i) for _, _, i in settings),
                       n_outputs=len(plan.output_refs),
                       **{name: ctypes.cast(array, field) for (name, array), field in zip(
                           arrays.items(), (_uint_p, ctypes.POINTER(ctypes.c_long), _double_p, _uint_p, _uint_p,
                                            _uint_p))})
        return c_plan, arrays

    def settings(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each run's Real and Integer settings (the fixed ones, then the sampled ones), in
        the order of the general path's one fmi2SetReal and one fmi2SetInteger call."""
        plan = self.plan
        runs = len(values)
        columns = [(np.full(runs, v), i) for _, v, i in plan.fixed]
        columns += [(values[:, j], i) for j, i in enumerate(plan.parameter_integer)]
        reals = np.column_stack([c for c, i in columns if not i] or [np.zeros(runs)])
        integers = np.column_stack([np.array([int(v) for v in c], dtype=np.intc) for c, i in columns if i]
                                   or [np.zeros(runs, dtype=np.intc)])
        return np.ascontiguousarray(reals, dtype=float), np.ascontiguousarray(integers, dtype=np.intc)

    def run(self, values: np.ndarray):
        """Outputs (runs x outputs x points; unset past a failure) and outcomes of a batch."""
        runs = len(values)
        reals, integers = self.settings(values)
        outputs = np.empty((runs, len(self.plan.output_refs), self.plan.steps + 1))
        outcomes = (_Outcome * runs)()
        done = self.dll.runner_batch(self.handle, self.guid, self.resources, ctypes.byref(self._c_plan), runs,
                                     reals.ctypes.data_as(_double_p),
                                     integers.ctypes.data_as(ctypes.POINTER(ctypes.c_int)),
                                     outputs.ctypes.data_as(_double_p), outcomes)
        if done < 0:
            raise ValueError(f"the runner refused the plan ({len(self.plan.output_refs)} outputs)")
        return outputs, outcomes


_RUNNERS: dict[str, Runner | None] = {}  # per worker process: FMU digest -> its runner (None: unusable)


def runner_for(plan, folder: Path) -> Runner | None:
    if plan.digest not in _RUNNERS:
        try:
            _RUNNERS[plan.digest] = Runner(plan, folder)
        except OSError:  # a worker on another platform than the client: the general path
            _RUNNERS[plan.digest] = None
    runner = _RUNNERS[plan.digest]
    if runner is not None and runner.plan is not plan:
        runner.use(plan)
    return runner
