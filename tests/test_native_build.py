"""The native FMUs as files: what a tool reads before it runs anything, their independence
from Python, recompilation from the shipped sources, and agreement with the pythonfmu
variant (reproducibility: tests/test_fmu_cache.py)."""
from __future__ import annotations

import re
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.build import build_platform_binary
from fmpy.validation import validate_fmu

from flexlink.catalog import CATALOG, MODELS
from flexlink.inputs.signals import input_table
from flexlink.build.native import native_identifier
from c_host import unpack
from pulse_cases import pulse_case

C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def simulate_pulse(fmu, model: str) -> np.ndarray:
    """fmpy on the harness's pulse scenario of the model."""
    scenario, _ = pulse_case(model)
    grid = scenario.grid
    return simulate_fmu(str(fmu), stop_time=grid.stop, output_interval=grid.step,
                        input=input_table(scenario.inputs_of(model), grid))


@pytest.mark.parametrize("model", sorted(MODELS))
def test_validates_and_describes_a_self_contained_fmu(model, native_fmus):
    fmu = native_fmus[model]
    assert validate_fmu(str(fmu)) == []
    description = read_model_description(str(fmu))
    cosim = description.coSimulation
    assert cosim.modelIdentifier == native_identifier(model) and C_IDENTIFIER.match(cosim.modelIdentifier)
    assert cosim.needsExecutionTool is False
    assert cosim.canBeInstantiatedOnlyOncePerProcess is False
    assert cosim.canGetAndSetFMUstate is True and cosim.canSerializeFMUstate is True
    assert float(description.defaultExperiment.stepSize) == MODELS[model].interface.default_step_size
    with zipfile.ZipFile(fmu) as archive:
        names = set(archive.namelist())
    sources = description.buildConfigurations[0].sourceFileSets[0].sourceFiles
    c_files = {name for name in CATALOG[model].native_sources if name.endswith(".c")}
    assert {"fmi2.c", "fmi2_me.c", "core.c", "interface.c", "linalg.c", *c_files} <= set(sources)
    assert "fmi3.c" not in sources
    assert {f"sources/{name}" for name in sources} <= names
    assert f"binaries/linux64/{cosim.modelIdentifier}.so" in names


@pytest.mark.parametrize("model", sorted(MODELS))
def test_same_variables_as_the_python_variant(model, native_fmus, python_fmus):
    native = read_model_description(str(native_fmus[model]))
    python = read_model_description(str(python_fmus[model]))

    def table(description):
        return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit, v.start, v.min,
                 v.max) for v in description.modelVariables]

    # the native variant adds the accelerations that Model Exchange needs, nothing else
    accelerations = {v.name for v in MODELS[model].interface.derivative_variables}
    assert [row for row in table(native) if row[0] not in accelerations] == table(python)
    assert {v.name for v in native.modelVariables} - {v.name for v in python.modelVariables} == accelerations
    assert native.coSimulation.modelIdentifier != python.coSimulation.modelIdentifier
    assert native.guid != python.guid


@pytest.mark.parametrize("model", sorted(MODELS))
def test_binary_needs_no_python(model, native_fmus, tmp_path):
    binary = unpack(native_fmus[model], tmp_path)[0]
    linked = subprocess.run(["ldd", str(binary)], capture_output=True, text=True, check=True).stdout
    assert "python" not in linked.lower()
    libraries = {line.split()[0] for line in linked.splitlines() if line.strip()}
    assert {name.split(".so")[0] for name in libraries} <= {"linux-vdso", "libm", "libc", "/lib64/ld-linux-x86-64"}


def test_guid_follows_the_sources(native_fmus, tmp_path):
    """The GUID in the generated header is the modelDescription's, so a binary refuses to be
    instantiated with another build's description."""
    for model, fmu in native_fmus.items():
        folder = tmp_path / model
        guid = unpack(fmu, folder)[1]
        assert f'#define MODEL_GUID "{guid}"' in (folder / "sources" / "interface.h").read_text()
    guids = {read_model_description(str(fmu)).guid for fmu in native_fmus.values()}
    assert len(guids) == len(native_fmus)


@pytest.mark.parametrize("model", sorted(MODELS))
@pytest.mark.slow  # compiles for every target
def test_recompiles_from_its_sources(model, native_fmus, tmp_path):
    """What `fmpy compile` does on another platform: CMake from sources/ alone."""
    folder = tmp_path / "fmu"
    binary = unpack(native_fmus[model], folder)[0]
    shipped = simulate_pulse(folder, model)
    binary.unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(folder, build_dir=tmp_path / "cmake")
    assert binary.exists()
    rebuilt = simulate_pulse(folder, model)
    for name in shipped.dtype.names:
        assert np.max(np.abs(rebuilt[name] - shipped[name])) < 1e-12, name


@pytest.mark.parametrize("model", sorted(MODELS))
@pytest.mark.slow  # runs both variants of every case
def test_native_and_python_variants_agree(model, native_fmus, python_fmus):
    """Within 1e-10 rad on the linear models (both step exactly), within the harness
    tolerance on the AMM (both integrate to the model's tolerance)."""
    native = simulate_pulse(native_fmus[model], model)
    python = simulate_pulse(python_fmus[model], model)
    scenario, _ = pulse_case(model)
    assert len(native) == len(python) == scenario.grid.count + 1
    linear = model != "flexlink_tlfm_amm"
    for variable in MODELS[model].interface.outputs:
        if linear:
            bound = 1e-10 if variable.unit == "rad" else 1e-9
        else:
            bound = scenario.tolerances[variable.name].max_abs
        assert np.max(np.abs(native[variable.name] - python[variable.name])) < bound, variable.name
    assert np.max(np.abs(native[MODELS[model].interface.outputs[0].name])) > 0.05
