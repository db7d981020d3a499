"""`--reference DIR`: comparing FMUs with another reference set in the same layout, such as
measurements from a rig, with the thesis's Table 2.3 side by side."""
from __future__ import annotations

import numpy as np
import pytest

from flexlink.inputs.csvio import read_csv, write_csv
from harness_support import HARNESS, run_cli

LAB_SCENARIO = """\
description = "Lab run: square wave on both joints of the two-link rig, 1 s"
models = ["flexlink_tlfm_decoupled", "flexlink_tlfm_amm"]
reference = "measured"   # one measured set for both models
start = 0.0
stop = 1.0
step = 1e-3

[inputs.V_m1]
shape = "square"
amplitude = 1.0
frequency = 1.0
[inputs.V_m2]
shape = "square"
amplitude = 1.0
frequency = 1.0
[inputs.tau1]
shape = "square"
amplitude = 0.2
frequency = 1.0
[inputs.tau2]
shape = "square"
amplitude = 0.2
frequency = 1.0

[outputs.theta1]
max_abs = 0.5   # rad: a model against a rig is not exact
[outputs.theta2]
max_abs = 0.5   # rad
"""


def measured_set(folder, case):
    """A synthetic 'measurement' on a 10 ms grid: the AMM reference, 5 % larger."""
    amm = read_csv(HARNESS / "tlfm_amm_square" / "flexlink_tlfm_amm_ref.csv")
    rows = amm[(amm["time"] <= 1.0 + 1e-12)][::10]
    measured = np.empty(len(rows), dtype=[("time", float), ("theta1", float), ("theta2", float)])
    measured["time"] = rows["time"]
    measured["theta1"], measured["theta2"] = 1.05 * rows["theta1"], 1.05 * rows["theta2"]
    (folder / case).mkdir(parents=True, exist_ok=True)
    write_csv(folder / case / "measured_ref.csv", measured)
    return measured


def l1_against(measured, result_csv, name):
    result = read_csv(result_csv)
    inside = result["time"] <= measured["time"][-1]
    error = result[name][inside] - np.interp(result["time"][inside], measured["time"], measured[name])
    return float(np.sum(np.abs(error)))


@pytest.mark.slow  # validation runs
def test_two_models_against_one_measured_set(python_fmus, tmp_path, capsys):
    case = tmp_path / "cases" / "tlfm_lab_square"
    case.mkdir(parents=True)
    (case / "scenario.toml").write_text(LAB_SCENARIO)
    measured = measured_set(tmp_path / "lab", "tlfm_lab_square")
    report = tmp_path / "report"
    code, out, _ = run_cli(capsys, "validate", "--fmu", python_fmus["flexlink_tlfm_decoupled"],
                           "--fmu", python_fmus["flexlink_tlfm_amm"], "--scenario", case,
                           "--reference", tmp_path / "lab", "--report", report)
    table = out[out.index("against "):]
    assert str(tmp_path / "lab" / "tlfm_lab_square" / "measured_ref.csv") in table
    assert "||e_theta1||_1" in table and "||e_theta2||_1" in table
    rows = {line.split()[0]: line.split()[2:] for line in table.splitlines()
            if line.startswith(("flexlink_tlfm_decoupled ", "flexlink_tlfm_amm "))}
    assert set(rows) == {"flexlink_tlfm_decoupled", "flexlink_tlfm_amm"}
    for fmu, cells in rows.items():
        result = report / f"tlfm_lab_square__{fmu}" / "result.csv"
        expected = [l1_against(measured, result, n) for n in ("theta1", "theta2")]
        np.testing.assert_allclose([float(c) for c in cells], expected, rtol=1e-3)
    # the AMM is the model the 'measurement' was made from: it is closer, as in Table 2.3
    assert float(rows["flexlink_tlfm_amm"][0]) < float(rows["flexlink_tlfm_decoupled"][0])
    # 5 % off is inside the tube and the bounds; the decoupled model, driven by voltages, is not
    assert code == 1
    assert "tlfm_lab_square[flexlink_tlfm_amm]        PASS" in out
    assert "tlfm_lab_square[flexlink_tlfm_decoupled]  FAIL" in out


def test_the_side_by_side_table_for_a_measured_set_in_the_case_folder(python_fmus, tmp_path, capsys):
    """The scenario's own `reference = "measured"` file beside it, no --reference: the same table."""
    case = tmp_path / "cases" / "tlfm_lab_square"
    case.mkdir(parents=True)
    (case / "scenario.toml").write_text(LAB_SCENARIO)
    measured_set(tmp_path / "cases", "tlfm_lab_square")
    code, out, _ = run_cli(capsys, "validate", "--fmu", python_fmus["flexlink_tlfm_decoupled"],
                           "--fmu", python_fmus["flexlink_tlfm_amm"], "--scenario", case,
                           "--report", tmp_path / "report")
    assert f"against {case / 'measured_ref.csv'}:" in out
    assert "||e_theta1||_1" in out and code == 1


@pytest.mark.slow  # validation runs
def test_no_side_by_side_table_against_the_committed_references(python_fmus, native_fmus, tmp_path, capsys):
    """Every FMU of a model matches the committed reference to rounding: no table to read."""
    code, out, _ = run_cli(capsys, "validate", "--fmu", python_fmus["flexlink_slfm"], "--fmu",
                           native_fmus["flexlink_slfm"], "--scenario", HARNESS / "slfm_pulse",
                           "--report", tmp_path / "report")
    assert code == 0 and "against " not in out
