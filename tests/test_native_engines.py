"""Real co-simulation engines outside Python run each native FMU on its pulse scenario and
match the harness reference data: the ecos command-line program (C++, from ecospy) and
libcosim (C++, driven through libcosimpy)."""
from __future__ import annotations

import csv
import shutil
import stat
import subprocess
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, tostring

import ecospy
import numpy as np
import pytest
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from flexlink.catalog import MODELS
from flexlink.build.native import native_identifier
from pulse_cases import assert_matches_reference, input_events, pulse_case

ECOS_NAMESPACE = "http://github.com/Ecos-platform/libecos/resources/schema/ScenarioConfig"
# ecos names the single model of `ecos simulate --path X.fmu` like this
ECOS_INSTANCE = "instance"
# ecos writes its CSV with six decimals: half of the last digit on top of the tolerance
ECOS_RESOLUTION = 5e-7


@pytest.fixture(scope="session")
def ecos(tmp_path_factory) -> Path:
    """The ecos program; the wheel ships it without the executable bit."""
    program = tmp_path_factory.mktemp("ecos") / "ecos"
    shutil.copy(Path(ecospy.__file__).parent / "binaries" / "ecos", program)
    program.chmod(program.stat().st_mode | stat.S_IXUSR)
    return program


def ecos_scenario(model: str, path: Path) -> Path:
    """The input's edges as an ecos scenario: values set when the engine reaches time t."""
    grid = pulse_case(model)[0].grid
    root = Element("ecos:Scenario", {"xmlns:ecos": ECOS_NAMESPACE})
    actions: dict[int, Element] = {}
    for k, name, value in input_events(model):
        if k not in actions:
            actions[k] = SubElement(root, "ecos:action", t=repr(grid.time(k)))
        variable = SubElement(actions[k], "ecos:variable", id=f"{ECOS_INSTANCE}::{name}")
        SubElement(variable, "ecos:real", value=repr(value))
    path.write_bytes(tostring(root, xml_declaration=True, encoding="UTF-8"))
    return path


@pytest.mark.parametrize("model", sorted(MODELS))
@pytest.mark.slow  # an outside engine
def test_ecos_command_line(model, native_fmus, ecos, tmp_path):
    grid = pulse_case(model)[0].grid
    scenario = ecos_scenario(model, tmp_path / "scenario.xml")
    # ecos accumulates its time: half a step more makes sure it reaches the stop time
    subprocess.run([str(ecos), "simulate", "--path", str(native_fmus[model]), "--stepSize", repr(grid.step),
                    "--stopTime", repr(grid.stop + grid.step / 2), "--noParallel", "--scenarioConfig", str(scenario)],
                   cwd=tmp_path, check=True, capture_output=True, text=True, timeout=300)
    with open(tmp_path / f"{native_identifier(model)}.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    header = [name.strip() for name in rows[0]]
    table = np.array(rows[1:grid.count + 2], dtype=float)
    column = {name.split("::")[-1].split("[")[0]: j for j, name in enumerate(header)}
    outputs = {v.name: table[:, column[v.name]] for v in MODELS[model].interface.outputs}
    assert_matches_reference(model, table[:, column["time"]], outputs, resolution=ECOS_RESOLUTION)


@pytest.mark.parametrize("model", sorted(MODELS))
def test_libcosim(model, native_fmus):
    log_output_level(CosimLogLevel.WARNING)
    interface = MODELS[model].interface
    grid = pulse_case(model)[0].grid
    execution = CosimExecution.from_step_size(step_size=round(grid.step * 1e9))  # nanoseconds
    slave = CosimLocalSlave(fmu_path=str(native_fmus[model]), instance_name="native")
    index = execution.add_local_slave(local_slave=slave)
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    refs = [v.value_reference for v in interface.outputs]
    events: dict[int, list[tuple[int, float]]] = {}
    for k, name, value in input_events(model):
        events.setdefault(k, []).append((interface[name].value_reference, value))
    rows = []
    for k in range(grid.count):
        if k in events:
            manipulator.slave_real_values(index, [vr for vr, _ in events[k]], [u for _, u in events[k]])
        assert execution.step()
        rows.append(observer.last_real_values(index, refs))
    table = np.array(rows)
    outputs = {v.name: table[:, j] for j, v in enumerate(interface.outputs)}
    # the observer samples after each step: the initial point is not among them
    assert_matches_reference(model, grid.times()[1:], outputs, first=1)
