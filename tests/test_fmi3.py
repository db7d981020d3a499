"""FMI 3.0 variants of the native FMUs (dist/fmi3): the same models, names and value
references as FMI 2.0, as co-simulation and as Model Exchange. (That every case meets its
bounds in both interfaces is test_harness_run.py's full validation, which runs them all.)"""
from __future__ import annotations

import re
import zipfile
from ctypes import POINTER, c_double

import numpy as np
import pytest

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu
from pulse_cases import assert_matches_reference, pulse_scenario
from host_support import (AARCH64_SYSROOT, MACHO_LINKER_SYMBOLS, exports, llvm, mach_header, run,
                          run_host, table)
from shared_cases import CASES, cvode_errors

from flexlink.catalog import MODELS
from flexlink.harness.cases import dist_fmus
from flexlink.build.native import FMI_HEADERS, native_identifier
from c_host import unpack
from flexlink.build.toolchain import TARGETS


@pytest.mark.parametrize("model", sorted(MODELS))
def test_validate_fmu_reports_nothing(model, fmi3_fmus):
    assert validate_fmu(str(fmi3_fmus[model])) == []


@pytest.mark.parametrize("model", sorted(MODELS))
def test_same_variables_as_fmi2_and_the_declared_capabilities(model, fmi3_fmus, native_fmus):
    fmi3 = read_model_description(str(fmi3_fmus[model]))
    fmi2 = read_model_description(str(native_fmus[model]))
    names = lambda d: {v.name: (v.valueReference, v.causality, v.variability, v.unit, v.start)  # noqa: E731
                       for v in d.modelVariables}
    assert names(fmi3) == names(fmi2) | {"time": (0, "independent", "continuous", "s", None)}
    assert fmi3.coSimulation.canHandleVariableCommunicationStepSize and not fmi3.coSimulation.hasEventMode
    for interface in (fmi3.coSimulation, fmi3.modelExchange):
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate  # fmpy keeps the FMI 2.0 names
    types = {v.name: v.type for v in fmi3.modelVariables}
    interface = MODELS[model].interface
    assert {types[v.name] for v in interface.variables if v.type == "Real"} == {"Float64"}
    assert [d.variable.name for d in fmi3.derivatives] == [s.derivative for s in interface.continuous_states]
    assert [d.variable.derivative.name for d in fmi3.derivatives] == [s.name for s in interface.continuous_states]
    assert {u.variable.name for u in fmi3.outputs} == {v.name for v in interface.outputs}
    assert float(fmi3.defaultExperiment.stepSize) == interface.default_step_size
    angles = [v for v in fmi3.modelVariables if v.unit == "rad" and v.displayUnit == "deg"]
    assert angles and all(v.declaredType is None for v in angles)


@pytest.mark.parametrize("model, name", CASES)
def test_model_exchange_cvode_matches_the_reference(model, name, fmi3_fmus):
    errors, bounds = cvode_errors(fmi3_fmus[model], model, name)
    assert all(errors[n] <= bounds[n] for n in errors), {n: (errors[n], bounds[n]) for n in errors}


def test_a_one_percent_change_fails_the_model_exchange_bound(fmi3_fmus):
    model = "flexlink_tlfm_amm"
    changed = {"payload_inertia": MODELS[model].interface["payload_inertia"].start * 1.01}
    errors, bounds = cvode_errors(fmi3_fmus[model], model, "tlfm_amm_pulse", changed)
    assert max(errors[n] / bounds[n] for n in errors) > 3.0


def opened(kind, fmu, messages):
    description = read_model_description(str(fmu))
    instance = kind(guid=description.instantiationToken, unzipDirectory=extract(str(fmu)),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="instance")
    instance.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    return instance, {v.name: v.valueReference for v in description.modelVariables}


def pointer(array: np.ndarray):
    return array.ctypes.data_as(POINTER(c_double))


def refused(call, messages) -> str:
    before = len(messages)
    with pytest.raises(FMICallException):
        call()
    assert len(messages) > before
    return messages[-1]


def test_cosimulation_bad_input_is_an_error_and_keeps_the_state(fmi3_fmus):
    messages = []
    slave, vr = opened(FMU3Slave, fmi3_fmus["flexlink_slfm"], messages)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.setFloat64([vr["V_m"]], [1.0])
    slave.doStep(0.0, 0.01)
    before = slave.getFloat64([vr["theta"], vr["V_m"], vr["time"]])
    assert "not finite" in refused(lambda: slave.setFloat64([vr["V_m"]], [float("nan")]), messages)
    assert "step size" in refused(lambda: slave.doStep(0.01, -1e-3), messages)
    assert "does not match" in refused(lambda: slave.doStep(0.5, 1e-3), messages)
    assert "independent variable" in refused(lambda: slave.setFloat64([vr["time"]], [1.0]), messages)
    assert slave.getFloat64([vr["theta"], vr["V_m"], vr["time"]]) == before == [before[0], 1.0, 0.01]
    slave.terminate()
    slave.freeInstance()


def test_model_exchange_bad_input_is_an_error_and_keeps_the_state(fmi3_fmus):
    messages = []
    model, vr = opened(FMU3Model, fmi3_fmus["flexlink_tlfm_amm"], messages)
    n = model.getNumberOfContinuousStates()
    assert n == 16 and model.getNumberOfEventIndicators() == 0
    model.enterInitializationMode()
    model.exitInitializationMode()
    model.updateDiscreteStates()
    model.enterContinuousTimeMode()
    x = (np.arange(n) + 1.0) * 1e-3
    model.setContinuousStates(pointer(x), n)
    kept = np.zeros(n)
    model.getContinuousStates(pointer(kept), n)
    # theta1, theta2 and the two used modes of each link are taken; delta13, delta23 stay 0
    assert np.array_equal(kept != 0, [True] * 4 + [False] + [True] * 2 + [False] + [True] * 4 + [False]
                          + [True] * 2 + [False])
    bad = kept.copy()
    bad[3] = np.nan
    assert "not finite" in refused(lambda: model.setContinuousStates(pointer(bad), n), messages)
    assert "nx = 15" in refused(lambda: model.setContinuousStates(pointer(kept), n - 1), messages)
    model.enterEventMode()
    assert "event mode" in refused(lambda: model.setContinuousStates(pointer(kept), n), messages)
    now = np.zeros(n)
    model.getContinuousStates(pointer(now), n)
    assert np.array_equal(now, kept)
    model.terminate()
    model.freeInstance()


def test_the_harness_runs_fmi3_in_both_interfaces(fmi3_fmus, tmp_path):
    (tmp_path / "fmi3").mkdir()
    (tmp_path / "fmi3" / fmi3_fmus["flexlink_slfm"].name).symlink_to(fmi3_fmus["flexlink_slfm"])
    fmus = dist_fmus(tmp_path)
    assert [(f.label, f.interface) for f in fmus] == [
        ("fmi3/flexlink_slfm_native FMI 3.0 CS", "CoSimulation"),
        ("fmi3/flexlink_slfm_native FMI 3.0 ME", "ModelExchange")]


# --- every FMI 3.0 platform tuple (the checks of test_platforms.py) -----------------------

def fmi3_functions() -> set[str]:
    """Every function fmi3Functions.h declares: the standard's list."""
    return set(re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", (FMI_HEADERS / "fmi3Functions.h").read_text()))


def expected_fmi3_exports() -> set[str]:
    """The FMI 3.0 functions and nothing else: no fmi2 symbol, no framework function."""
    return fmi3_functions()


def test_an_fmi3_fmu_carries_every_platform_tuple(fmi3_fmus):
    """`flexlink build` builds every model so; the test session only the AMM."""
    model = "flexlink_tlfm_amm"
    identifier = native_identifier(model)
    with zipfile.ZipFile(fmi3_fmus[model]) as archive:
        binaries = {n for n in archive.namelist() if n.startswith("binaries/")}
    assert binaries == {f"binaries/{t}/{identifier}{TARGETS[t].library_suffix}" for t in TARGETS}
    assert set(TARGETS) == {"x86_64-linux", "aarch64-linux", "x86_64-windows", "x86_64-darwin", "aarch64-darwin"}


@pytest.mark.parametrize("target, kind", [("x86_64-linux", "linux64"), ("aarch64-linux", "linux64"),
                                          ("x86_64-windows", "win64")])
def test_elf_and_pe_binaries_export_the_fmi_functions(target, kind, fmi3_fmus, tmp_path):
    binary = unpack(fmi3_fmus["flexlink_tlfm_amm"], tmp_path, target)[0]
    assert exports(binary, kind) == expected_fmi3_exports()


@pytest.mark.parametrize("target, arch, cputype", [("x86_64-darwin", "x86_64", "X86_64"),
                                                   ("aarch64-darwin", "arm64", "ARM64")])
def test_darwin_dylibs_export_the_fmi_functions_and_use_only_libsystem(target, arch, cputype, fmi3_fmus, tmp_path):
    dylib = unpack(fmi3_fmus["flexlink_tlfm_amm"], tmp_path, target)[0]
    assert run(["file", "-b", str(dylib)]).startswith(f"Mach-O 64-bit {arch} dynamically linked shared library")
    cpu, filetype, *flags = mach_header(dylib, arch)
    assert (cpu, filetype) == (cputype, "DYLIB") and "TWOLEVEL" in flags
    trie = llvm("objdump", "--macho", "--exports-trie", f"--arch={arch}", str(dylib))
    exported = {line.split()[-1] for line in trie.splitlines() if line.startswith("0x")}
    assert {name.removeprefix("_") for name in exported - MACHO_LINKER_SYMBOLS} == expected_fmi3_exports()
    used = llvm("objdump", "--macho", "--dylibs-used", f"--arch={arch}", str(dylib)).splitlines()
    assert [line.split()[0] for line in used[1:]] == [dylib.name, "/usr/lib/libSystem.B.dylib"]


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(MODELS))
def test_c_host_drives_the_fmi3_functions_under_valgrind(model, fmi3_fmus, host, tmp_path):
    """The C host's fmi3 mode: instantiate, initialise, step the pulse, then replay a rollback,
    a deserialised state and a reset, all through fmi3 calls, memcheck-clean."""
    library, token, _ = unpack(fmi3_fmus[model], tmp_path / "fmu", "x86_64-linux")
    times, outputs = table(run_host(host, pulse_scenario(model, library, token), "fmi3", tmp_path), model)
    assert_matches_reference(model, times, outputs)


@pytest.mark.slow
def test_aarch64_binary_in_the_aarch64_host_under_qemu(fmi3_fmus, aarch64_host, tmp_path):
    model = "flexlink_tlfm_amm"
    library, token, _ = unpack(fmi3_fmus[model], tmp_path / "fmu", "aarch64-linux")
    assert run(["file", "-b", str(library)]).startswith("ELF 64-bit LSB shared object, ARM aarch64")
    scenario = pulse_scenario(model, library, token).write(tmp_path / "run.txt")
    times, outputs = table(run(["qemu-aarch64", "-L", AARCH64_SYSROOT, str(aarch64_host), str(scenario), "fmi3"]),
                           model)
    assert_matches_reference(model, times, outputs)
