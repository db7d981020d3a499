"""The closed-loop cases as SSP 1.0 packages: valid against the SSP 1.0 schemas, holding the
case's FMUs, connections and parameter values, and run by three engines no one here wrote
(libcosim, ecos, fmpy's SSP master) to the case's reference within its strict bounds."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd, validate_tree
from lxml import etree

from flexlink.build import build_all, ssp_builders
from flexlink.build.native import native_identifier
from flexlink.catalog import CONTROLLERS, MODELS
from flexlink.inputs.csvio import read_csv
from flexlink.build import build_case_ssp
from flexlink.ssp import SSP_FOLDER, ssp_cases
from ssp_engines import run_ecos, run_fmpy, run_libcosim, unpack

CASES = ssp_cases()


@pytest.fixture(scope="module")
def packages(native_fmus, controller_fmus, tmp_path_factory) -> dict[str, Path]:
    """case name -> its .ssp, built from a dist/ of the session's native FMUs."""
    dist = tmp_path_factory.mktemp("ssp") / "dist"
    (dist / "native").mkdir(parents=True)
    for fmu in (*native_fmus.values(), *controller_fmus.values()):
        (dist / "native" / fmu.name).symlink_to(fmu)
    return {case.name: build_case_ssp(case, dist) for case in CASES}


def test_flexlink_build_writes_one_package_per_closed_loop_case(tmp_path):
    assert CASES and set(ssp_builders(tmp_path)) == {f"{SSP_FOLDER}/{c.name}" for c in CASES}
    with pytest.raises(ValueError, match="unknown model 'ssp/no_such_case'"):
        build_all(tmp_path, ["ssp/no_such_case"])


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_system_structure_is_valid_ssp_1_0(case, packages):
    """fmpy's SSP 1.0 schemas: the SSD, and every .ssv it binds (read_ssd validates both)."""
    with zipfile.ZipFile(packages[case.name]) as archive:
        root = etree.fromstring(archive.read("SystemStructure.ssd"))
        validate_tree(root, "SystemStructureDescription.xsd")
        for name in archive.namelist():
            if name.endswith(".ssv"):
                validate_tree(etree.fromstring(archive.read(name)), "SystemStructureParameterValues.xsd")
    description = read_ssd(str(packages[case.name]), validate=True)
    assert description.version == "1.0" and description.system.name == case.name


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_package_holds_the_fmus_connections_and_case_values(case, packages):
    ssp = packages[case.name]
    system = read_ssd(str(ssp)).system
    components = {c.name: c for c in system.elements}
    expected = {"plant": native_identifier(case.loop.plant), "controller": native_identifier(case.loop.controller)}
    assert {name: Path(c.source).stem for name, c in components.items()} == expected
    with zipfile.ZipFile(ssp) as archive:
        assert {f"resources/{stem}.fmu" for stem in expected.values()} <= set(archive.namelist())
    wired = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in system.connections}
    plant_inputs = {v.name for v in MODELS[case.loop.plant].interface.inputs}
    controller_inputs = {v.name for v in CONTROLLERS[case.loop.controller].interface.inputs}
    assert wired == ({("controller", n, "plant", n) for n in plant_inputs}
                     | {("plant", n, "controller", n) for n in controller_inputs})
    values = {p.name: float(p.value) for b in components["controller"].parameterBindings
              for s in b.parameterValues for p in s.parameters}
    assert values == case.loop.controller_parameters
    # some value differs from the FMU's default, so an engine that ignored the .ssv would miss the reference
    defaults = CONTROLLERS[case.loop.controller].interface.defaults()
    assert any(values[name] != defaults[name] for name in values)


ENGINES = {"libcosim": lambda ssp, folder, *a: run_libcosim(unpack(ssp, folder), *a),
           "ecos": lambda ssp, folder, *a: run_ecos(ssp, *a),
           "fmpy": lambda ssp, folder, *a: run_fmpy(ssp, *a)}


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
@pytest.mark.slow  # runs in outside engines
def test_engine_runs_the_package_to_the_reference(engine, case, packages, tmp_path):
    """The plant's outputs at every communication point the engine reports, against the
    case's reference within its strict bounds (the engines step the same FMUs at the same
    1 ms, Jacobi, so they agree to rounding)."""
    names = [v.name for v in MODELS[case.loop.plant].interface.outputs if v.name in case.tolerances]
    grid = case.grid
    result = ENGINES[engine](packages[case.name], tmp_path / "unpacked", grid.step, grid.count, names)
    reference = read_csv(case.folder / f"{case.loop.plant}_ref.csv")
    index = np.rint((result["time"] - grid.start) / grid.step).astype(int)
    assert np.max(np.abs(result["time"] - reference["time"][index])) < 1e-9  # its clock, within rounding
    assert index[-1] == grid.count and len(set(index)) == len(index) >= grid.count
    for name in names:
        error = float(np.max(np.abs(result[name] - reference[name][index])))
        assert error <= case.tolerances[name].max_abs, (engine, name, error)
