"""The harness catches real defects: a 1 % parameter change in an FMU, a displaced reference
sample, a reference delayed by one sample, and a result outside fmpy's tube."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from flexlink.harness.metrics import compare
from flexlink.harness.scenario import Tolerance
from harness_support import HARNESS, copy_case, patched_fmu, run_cli

SLFM_SOURCE = "resources/flexlink_slfm_rt/slfm.py"
DECOUPLED_SOURCE = "resources/flexlink_tlfm_decoupled_rt/tlfm_decoupled.py"
AMM_SOURCE = "resources/flexlink_tlfm_amm_rt/amm.py"


def validate(capsys, *args):
    return run_cli(capsys, "validate", *args)


@pytest.mark.parametrize("model, case, member, old, new", [
    # link stiffness K_s 0.7883 -> 0.7962 N.m/rad (+1 %)
    ("flexlink_slfm", "slfm_pulse", SLFM_SOURCE, '"link_stiffness", 110, "N.m/rad", "Torsional stiffness K_s of the link", 0.7883',
     '"link_stiffness", 110, "N.m/rad", "Torsional stiffness K_s of the link", 0.796183'),
    # the elbow's printed deflection acceleration per volt -288.12 -> -290.0 (+1 %)
    ("flexlink_tlfm_decoupled", "tlfm_decoupled_square", DECOUPLED_SOURCE, "-140.47, -288.12),",
     "-140.47, -288.12 * 1.01),"),
])
@pytest.mark.slow  # validation runs of rebuilt FMUs
def test_fmu_with_a_parameter_changed_by_one_percent_fails(python_fmus, tmp_path, capsys, model, case,
                                                           member, old, new):
    defective = patched_fmu(python_fmus[model], tmp_path / f"{model}.fmu", member, old, new)
    code, out, _ = validate(capsys, "--fmu", defective, "--scenario", HARNESS / case,
                            "--report", tmp_path / "report")
    assert code == 1
    assert f"{case}[{model}]" in out and "FAIL" in out
    assert "max |error|" in out


@pytest.mark.slow  # validation runs of rebuilt FMUs
def test_the_unchanged_copy_passes(python_fmus, tmp_path, capsys):
    """The copying itself is not what makes the defective FMUs fail."""
    same = patched_fmu(python_fmus["flexlink_slfm"], tmp_path / "flexlink_slfm.fmu", SLFM_SOURCE,
                       "0.7883", "0.7883")
    code, out, _ = validate(capsys, "--fmu", same, "--scenario", HARNESS / "slfm_pulse",
                            "--report", tmp_path / "report")
    assert code == 0, out


@pytest.mark.slow  # validation runs of rebuilt FMUs
def test_amm_with_payload_inertia_one_percent_higher_fails(python_fmus, tmp_path, capsys):
    """The parameter with the weakest effect on the AMM cases (about 35 times the 1e-6 rad bound)."""
    case = copy_case("tlfm_amm_pulse", tmp_path / "cases")
    text = (case / "scenario.toml").read_text()
    (case / "scenario.toml").write_text(text.replace("[inputs.tau1]", "[start_values]\npayload_inertia = 0.000505\n\n[inputs.tau1]"))
    code, out, _ = validate(capsys, "--fmu", python_fmus["flexlink_tlfm_amm"], "--scenario", case,
                            "--report", tmp_path / "report")
    assert code == 1
    assert "tip_angle2: max |error|" in out


@pytest.mark.slow  # validation runs of rebuilt FMUs
def test_native_fmu_with_a_start_value_changed_by_one_percent_fails(native_fmus, tmp_path, capsys):
    fmu = native_fmus["flexlink_slfm"]
    case = copy_case("slfm_square", tmp_path / "cases")
    text = (case / "scenario.toml").read_text()
    # viscous damping B_eq, the parameter with the weakest effect on this case
    (case / "scenario.toml").write_text(text.replace("[inputs.V_m]", "[start_values]\nviscous_damping = 0.00404\n\n[inputs.V_m]"))
    code, out, _ = validate(capsys, "--fmu", fmu, "--scenario", case, "--report", tmp_path / "report")
    assert code == 1 and "FAIL" in out


def _rewrite_reference(path, change):
    rows = list(csv.reader(path.open()))
    change(rows)
    with path.open("w", newline="") as handle:
        handle.write(",".join(f'"{name}"' for name in rows[0]) + "\n")
        handle.writelines(",".join(row) + "\n" for row in rows[1:])


@pytest.mark.slow  # a validation run
def test_reference_with_one_sample_displaced_fails(python_fmus, tmp_path, capsys):
    reference = tmp_path / "reference"
    copy_case("slfm_pulse", reference)

    def displace(rows):  # theta at t = 1 s moved by 1e-6 rad, far inside the tube
        rows[1001][1] = repr(float(rows[1001][1]) + 1e-6)
    _rewrite_reference(reference / "slfm_pulse" / "flexlink_slfm_ref.csv", displace)
    code, out, _ = validate(capsys, "--fmu", python_fmus["flexlink_slfm"], "--scenario", HARNESS / "slfm_pulse",
                            "--reference", reference, "--report", tmp_path / "report")
    assert code == 1 and "theta: max |error| 1e-06" in out


@pytest.mark.slow  # a validation run
def test_reference_delayed_by_one_sample_fails(python_fmus, tmp_path, capsys):
    reference = tmp_path / "reference"
    copy_case("slfm_square", reference)

    def delay(rows):  # every output one communication step late
        values = [row[1:] for row in rows[1:]]
        for row, previous in zip(rows[2:], values[:-1]):
            row[1:] = previous
    _rewrite_reference(reference / "slfm_square" / "flexlink_slfm_ref.csv", delay)
    code, out, _ = validate(capsys, "--fmu", python_fmus["flexlink_slfm"], "--scenario", HARNESS / "slfm_square",
                            "--reference", reference, "--report", tmp_path / "report")
    assert code == 1
    for name in ("theta", "alpha", "theta_dot", "alpha_dot"):
        assert f"{name}: max |error|" in out


def test_tube_violation_fails_even_within_a_loose_absolute_bound():
    t = np.linspace(0.0, 1.0, 1001)
    reference = np.sin(2 * np.pi * t)
    shifted = reference + 0.3  # 15 % of the range: outside fmpy's 10 % band everywhere
    loose = Tolerance(max_abs=1.0)
    metrics = compare("y", t, shifted, t, reference, loose)
    assert not metrics.passed and metrics.tube_fraction > 0.9
    assert any("outside the tube" in reason for reason in metrics.reasons)
    assert compare("y", t, reference + 1e-3, t, reference, loose).passed


def test_metrics_of_a_known_error():
    t = np.linspace(0.0, 1.0, 5)
    reference = np.array([0.0, 1.0, 2.0, 1.0, 0.0])
    error = np.array([0.0, 0.1, -0.2, 0.0, 0.1])
    m = compare("y", t, reference + error, t, reference, Tolerance(max_abs=0.15))
    assert m.max_abs == pytest.approx(0.2) and m.time_of_max == 0.5
    assert m.max_rel_range == pytest.approx(0.1)
    assert m.rms == pytest.approx(np.sqrt(0.06 / 5))
    assert m.l1 == pytest.approx(0.4)
    assert not m.passed and m.reasons == ("max |error| 0.2 > 0.15",)
