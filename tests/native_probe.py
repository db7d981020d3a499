"""The native AMM's right-hand side `amm_derivative`, called through ctypes: the model's C
sources and tests/amm_probe.c compiled into a library of their own (not an FMU)."""
from __future__ import annotations

import ctypes
import subprocess
import weakref
from pathlib import Path

import numpy as np

from flexlink.catalog import MODELS
from flexlink.build.native import FMI_HEADERS, stage_sources

MODEL = "flexlink_tlfm_amm"
PROBE = Path(__file__).with_name("amm_probe.c")


def amm_probe(folder: Path):
    sources = folder / "sources"
    _, c_files = stage_sources(MODEL, sources)
    library = folder / "amm_probe.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
                    f"-I{sources}", f"-I{FMI_HEADERS}", "-o", str(library),
                    *[str(sources / name) for name in c_files], str(PROBE), "-lm"],
                   check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(library))
    lib.probe_create.restype = ctypes.c_void_p
    lib.probe_create.argtypes = [np.ctypeslib.ndpointer(float), ctypes.c_int]
    lib.probe_derivative.argtypes = [ctypes.c_void_p] + [np.ctypeslib.ndpointer(float)] * 3
    lib.probe_free.argtypes = [ctypes.c_void_p]
    # the native variable table: every variable, the Model Exchange accelerations included
    variables = sorted(MODELS[MODEL].interface.model_exchange_variables(), key=lambda v: v.value_reference)

    def derivative_for(parameters: dict[str, float]):
        values = np.array([float(parameters.get(v.name, v.start or 0.0)) for v in variables])
        data = lib.probe_create(values, len(values))
        assert data, "model_initialize refused the parameters"

        def derivative(y, tau):
            y = np.ascontiguousarray(y, dtype=float)
            y_dot = np.zeros_like(y)
            assert lib.probe_derivative(data, y, np.ascontiguousarray(tau, dtype=float), y_dot) == 1
            return y_dot
        weakref.finalize(derivative, lib.probe_free, data)  # the model data lives as long as it
        return derivative

    return derivative_for
