"""Closed-loop sweeps: the spec, the rows (recomputed with fmpy's own master and with the
independent closed-loop reference), the limits and the page, streaming and resume, and the
refusal of bad specs."""
from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexlink.closed_loop import joint_metrics
from flexlink.harness.loop_reference import loop_reference
from flexlink.inputs.errors import InputError
from flexlink.sweep.loop_report import pass_ranges
from flexlink.sweep.loop_study import execute, write_loop_results
from flexlink.sweep.spec import load_spec

SPEC = """description = "SLFM under LQR: stiffness and the hub gain"
systems = ["slfm_lqr_step"]
[parameters.plant.link_stiffness]
linspace = [0.6, 1.0, 3]
[parameters.controller.gain_theta]
values = [8.0, 12.0]
[limits]
overshoot = 5.0          # %
peak_deflection = 0.08   # rad
"""
METRICS = ("overshoot", "settling_time", "steady_state_error", "peak_deflection", "peak_effort",
           "rms_effort", "iae")


def write_spec(folder: Path, text: str = SPEC) -> Path:
    path = folder / "study.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def spec(tmp_path_factory, native_fmus, controller_fmus):
    """The spec with the test cache's FMUs (the sweep would otherwise build its own)."""
    loaded = load_spec(write_spec(tmp_path_factory.mktemp("loop-spec")))
    systems = tuple(replace(s, plant_fmu=native_fmus[s.plant], controller_fmu=controller_fmus[s.controller])
                    for s in loaded.systems)
    return replace(loaded, systems=systems)


@pytest.fixture(scope="module")
def result(spec):
    return execute(spec, in_process=True)


def metrics_of(table, system, values: dict[str, float]) -> dict[str, float]:
    """The closed-loop metrics of a recorded table (reference or fmpy run) for one sample."""
    controller = {**system.controller_values, **{k.split(".", 1)[1]: v for k, v in values.items()
                                                  if k.startswith("controller.")}}
    m = joint_metrics("theta", table["time"], table["theta"], table["alpha"], table["V_m"], table["theta_ref"],
                      controller["setpoint_initial"], controller["setpoint_final"], controller["setpoint_time"],
                      system.settling_band)
    return {name: getattr(m, name) for name in METRICS}


def sample_values(row) -> dict[str, float]:
    return {"plant.link_stiffness": row["plant.link_stiffness"], "controller.gain_theta": row["controller.gain_theta"]}


def test_every_system_runs_every_sample_and_the_nominal_run(spec, result):
    assert len(result.table) == 6 and list(result.table["run"]) == list(range(6))
    assert (result.table["status"] == "ok").all(), result.table["error"].tolist()
    assert sorted(zip(result.table["plant.link_stiffness"], result.table["controller.gain_theta"])) == sorted(
        (k, g) for k in (0.6, 0.8, 1.0) for g in (8.0, 12.0))
    nominal = result.nominal.iloc[0]
    assert nominal["controller.gain_theta"] == spec.systems[0].controller_values["gain_theta"]
    assert nominal["plant.link_stiffness"] == 0.7883   # the plant's default


@pytest.mark.slow  # a closed-loop sweep
def test_rows_match_the_independent_closed_loop_reference(spec, result):
    """The plant ODE by scipy with the law re-implemented (flexlink.harness.loop_reference) at
    each sample's values: the metrics agree to far below what a control engineer reads. The
    settling time may differ by one sample (the band edge is crossed between samples)."""
    system = spec.systems[0]
    for _, row in result.table.iloc[::2].iterrows():
        values = sample_values(row)
        plant = {**system.plant_values, "link_stiffness": values["plant.link_stiffness"]}
        controller = {**system.controller_values, "gain_theta": values["controller.gain_theta"]}
        reference = metrics_of(loop_reference(system.plant, plant, system.controller, controller, system.grid),
                               system, values)
        for name in METRICS:
            got = row[f"theta.{name}"]
            bound = system.grid.step if name == "settling_time" else 1e-9 * max(1.0, abs(reference[name]))
            assert got == pytest.approx(reference[name], abs=bound), (name, values)


def test_rows_match_fmpys_master(spec, result):
    """The same samples stepped by the harness's fmpy master (flexlink.harness.loop_master)."""
    from fmpy import extract
    from flexlink.harness.loop_master import run_loop
    system = spec.systems[0]
    names = ["theta", "alpha", "V_m", "theta_ref"]
    plant_dir, controller_dir = extract(str(system.plant_fmu)), extract(str(system.controller_fmu))
    for _, row in result.table.iloc[1::2].iterrows():
        values = sample_values(row)
        table = run_loop(Path(plant_dir), {**system.plant_values, "link_stiffness": values["plant.link_stiffness"]},
                         Path(controller_dir), {**system.controller_values, "gain_theta": values["controller.gain_theta"]},
                         system.grid, names, None)
        expected = metrics_of(table, system, values)
        for name in METRICS:
            assert row[f"theta.{name}"] == pytest.approx(expected[name], rel=1e-12, abs=1e-15), name


def test_a_run_passes_only_inside_every_limit(result):
    table = result.table
    expected = ((table["status"] == "ok") & (table["theta.overshoot"] <= 5.0)
                & (table["theta.peak_deflection"] <= 0.08))
    assert list(table["passed"]) == list(expected)
    assert 0 < table["passed"].sum() < len(table)   # the limits split this sweep


def test_pass_ranges_are_the_blocks_of_passing_values():
    values = np.array([0.3, 0.1, 0.2, 0.4, 0.5, 0.2, 0.6])
    passed = np.array([True, True, True, False, True, False, True])
    # 0.2 occurs twice, failing once: it breaks the block
    assert pass_ranges(values, passed) == [(0.1, 0.1, 1), (0.3, 0.3, 1), (0.5, 0.6, 2)]
    assert pass_ranges(values, np.zeros(7, dtype=bool)) == []


@pytest.mark.slow  # a closed-loop sweep
def test_the_page_states_the_answer_and_the_files(result, tmp_path):
    index = write_loop_results(result, tmp_path)
    text = index.read_text()
    passed = int(result.table["passed"].sum())
    assert f"keeps the limits in {passed} of 6 runs" in text
    for name in ("samples.parquet", "samples.csv", "summary.csv", "trajectories.npz", "provenance.json",
                 "spec.toml", "response_theta.png", "metric_theta.overshoot_plant.link_stiffness.png"):
        assert (tmp_path / name).is_file(), name
    import pandas
    assert len(pandas.read_parquet(tmp_path / "samples.parquet")) == 6


@pytest.mark.slow
def test_dask_rows_equal_the_in_process_rows(spec, result):
    on_dask = execute(spec, workers=2, batch_size=2)
    columns = [c for c in result.table.columns if c != "error"]
    assert on_dask.table[columns].equals(result.table[columns])


def test_resume_keeps_the_streamed_rows(spec, result, tmp_path):
    execute(spec, in_process=True, out=tmp_path, batch_size=2)
    parts = sorted((tmp_path / "samples.parts").glob("part-*.parquet"))
    assert len(parts) == 4   # 7 runs (6 and the nominal) in batches of 2
    parts[-1].unlink()       # as if the sweep had stopped before its last batch
    resumed = execute(spec, in_process=True, out=tmp_path, resume=True, batch_size=2)
    assert resumed.table.drop(columns="error").equals(result.table.drop(columns="error"))


@pytest.mark.parametrize("edit, where, message", [
    (lambda s: s.replace('systems = ["slfm_lqr_step"]', 'systems = ["slfm_pulse"]'), "systems",
     "open-loop case"),
    (lambda s: s.replace("[parameters.plant.link_stiffness]", "[parameters.motor.link_stiffness]"),
     "parameters.motor", "unknown part"),
    (lambda s: s.replace("[parameters.controller.gain_theta]", "[parameters.controller.gain_beta]"),
     "parameters.controller.gain_beta", "not a parameter of flexlink_slfm_lqr"),
    (lambda s: s.replace("overshoot = 5.0", "wobble = 5.0"), "[limits] wobble", "unknown limit"),
    (lambda s: s.replace("peak_deflection = 0.08", "peak_deflection = -1"), "[limits] peak_deflection",
     "must be positive"),
    (lambda s: s.replace("linspace = [0.6, 1.0, 3]", "linspace = [-0.5, 1.0, 3]"),
     "parameters.plant.link_stiffness", "not a valid link_stiffness"),
    (lambda s: s.replace('systems = ["slfm_lqr_step"]', 'systems = ["slfm_lqr_step", "tlfm_lqr_move"]'),
     "systems", "differ in their plant"),
    (lambda s: 'plant_variant = "fmi3"\n' + s, "plant_variant", "must be one of native, python"),
    (lambda s: s.replace('systems = ["slfm_lqr_step"]', 'scenario = "slfm_lqr_step"'), "scenario",
     'name it in `systems = ["slfm_lqr_step"]`'),
])
def test_bad_specs_are_refused_with_file_line_and_key(tmp_path, edit, where, message):
    path = write_spec(tmp_path, edit(SPEC))
    with pytest.raises(InputError) as error:
        load_spec(path)
    text = str(error.value)
    assert str(path) in text and where in text and message in text, text
    assert re.search(r":\d+", text), text



def test_limits_are_optional_and_every_finished_run_then_passes(tmp_path, native_fmus, controller_fmus):
    text = SPEC.split("[limits]")[0].replace("values = [8.0, 12.0]", "values = [9.0]").replace(
        "linspace = [0.6, 1.0, 3]", "values = [0.7]")
    loaded = load_spec(write_spec(tmp_path, text))
    assert loaded.limits == {} and loaded.runs == 1
    loaded = replace(loaded, systems=tuple(replace(s, plant_fmu=native_fmus[s.plant],
                                                   controller_fmu=controller_fmus[s.controller])
                                           for s in loaded.systems))
    ran = execute(loaded, in_process=True)
    assert ran.table["passed"].tolist() == [True]
    assert math.isfinite(ran.table["theta.iae"][0])


def test_the_pythonfmu_plant_gives_the_native_plants_rows(spec, result, python_fmus):
    """plant_variant = "python": the same loop on the pythonfmu plant (the two plant variants
    agree to rounding in every open-loop case, so the metrics agree to far below their use)."""
    systems = tuple(replace(s, plant_fmu=python_fmus[s.plant]) for s in spec.systems)
    python = execute(replace(spec, systems=systems, samples=spec.samples[:2]), in_process=True)
    for metric in METRICS:
        column = f"theta.{metric}"
        bound = spec.grid.step if metric == "settling_time" else 1e-9
        assert python.table[column].to_numpy() == pytest.approx(result.table[column][:2].to_numpy(), abs=bound, rel=1e-9)


def test_a_softer_link_overshoots_more(result):
    """Physics: with the same gains, a softer link (lower stiffness) lets the hub swing past
    the set-point further."""
    for gain, rows in result.table.groupby("controller.gain_theta"):
        ordered = rows.sort_values("plant.link_stiffness")["theta.overshoot"].to_numpy()
        assert np.all(np.diff(ordered) < 0), (gain, ordered)


@pytest.fixture(scope="module")
def case_ssp(tmp_path_factory, native_fmus, controller_fmus) -> Path:
    """slfm_lqr_step as the SSP package flexlink build writes, from the test cache's FMUs."""
    from flexlink.harness.scenario import load_scenario
    from flexlink.paths import HARNESS
    from flexlink.ssp import write_ssp
    scenario = load_scenario(HARNESS / "slfm_lqr_step" / "scenario.toml")
    loop = scenario.loop
    return write_ssp(scenario.name, loop, scenario.grid, native_fmus[loop.plant], controller_fmus[loop.controller],
                     tmp_path_factory.mktemp("ssp") / "slfm_lqr_step.ssp")


def test_an_ssp_package_is_the_same_system_as_its_case(tmp_path, case_ssp, result):
    """The package's .ssv values and FMUs give the case's rows."""
    text = SPEC.replace('systems = ["slfm_lqr_step"]', f'systems = ["{case_ssp}"]')
    loaded = load_spec(write_spec(tmp_path, text))
    (system,) = loaded.systems
    assert system.name == "slfm_lqr_step.ssp" and system.controller == "flexlink_slfm_lqr"
    ran = execute(loaded, in_process=True)
    columns = [c for c in result.table.columns if c.startswith("theta.")]
    assert ran.table[columns].equals(result.table[columns])


def test_bad_ssp_packages_are_refused(tmp_path, case_ssp):
    import zipfile
    broken = tmp_path / "broken.ssp"
    broken.write_bytes(b"not a zip")
    unconnected = tmp_path / "unconnected.ssp"
    with zipfile.ZipFile(case_ssp) as source, zipfile.ZipFile(unconnected, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "SystemStructure.ssd":   # drop the connection of V_m
                text = data.decode()
                start = text.index('startConnector="V_m"')
                data = (text[:text.rindex("<", 0, start)] + text[text.index(">", start) + 1:]).encode()
            target.writestr(item, data)
    for package, message in ((broken, "not an SSP package"), (unconnected, "does not connect controller.V_m to plant.V_m"),
                             (tmp_path / "absent.ssp", "is not a file")):
        spec_path = write_spec(tmp_path, SPEC.replace('systems = ["slfm_lqr_step"]', f'systems = ["{package}"]'))
        with pytest.raises(InputError) as error:
            load_spec(spec_path)
        assert str(spec_path) in str(error.value) and message in str(error.value), str(error.value)


@pytest.mark.slow  # a closed-loop sweep
def test_the_command_line_runs_a_closed_loop_sweep(tmp_path, capsys):
    """`flexlink sweep` on a closed-loop spec: the FMUs built for this machine, the answer on
    the closing screen, the results folder written."""
    from harness_support import run_cli
    text = SPEC.replace("linspace = [0.6, 1.0, 3]", "values = [0.6, 1.0]").replace("values = [8.0, 12.0]", "values = [12.0]")
    code, out, err = run_cli(capsys, "sweep", write_spec(tmp_path, text), "--out", tmp_path / "out", "--workers", "1")
    assert code == 0, err
    assert "limits, every joint: overshoot <= 5 % and peak_deflection <= 0.08 rad" in out
    assert "slfm_lqr_step (flexlink_slfm_lqr) keeps the limits in" in out
    assert (tmp_path / "out" / "index.html").is_file() and not (tmp_path / "out" / "samples.parts").exists()
