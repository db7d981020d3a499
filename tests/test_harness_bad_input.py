"""Unusable input gets one clear message naming the file and line, row or key, and exit 2,
before anything runs."""
from __future__ import annotations

import re

import pytest

from harness_support import HARNESS, copy_case, run_cli

GOOD = (HARNESS / "slfm_pulse" / "scenario.toml").read_text()


@pytest.fixture
def slfm(python_fmus):
    return python_fmus["flexlink_slfm"]


def scenario_file(tmp_path, text, case="bad_case"):
    folder = tmp_path / case
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scenario.toml").write_text(text)
    return folder / "scenario.toml"


def validate_exit_2(capsys, tmp_path, *args) -> str:
    code, out, err = run_cli(capsys, "validate", "--report", tmp_path / "report", *args)
    assert code == 2, out + err
    assert err.count("\n") == 1, err  # one message
    assert not (tmp_path / "report").exists()  # nothing ran
    return err


def line_of(path, fragment) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if fragment in line)


def test_toml_syntax_error_names_file_and_line(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace("width = 0.5", "width = = 0.5"))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert str(path) in err and "TOML syntax error" in err
    assert f"line {line_of(path, 'width = =')}" in err


def test_unknown_signal_shape_names_line_key_and_value(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace('shape = "pulse"', 'shape = "sine"'))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert f"{path}:{line_of(path, 'sine')}: [inputs.V_m] shape" in err
    assert "'sine'" in err and "pulse" in err  # the value and the known shapes


def test_negative_step(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace("step = 1e-3", "step = -1e-3"))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert f"{path}:{line_of(path, 'step = -1e-3')}: step" in err and "-0.001 must be positive" in err


def test_stop_before_start(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace("start = 0.0   # s", "start = 4.0   # s"))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert f"{path}:{line_of(path, 'stop = 3.0')}: stop" in err and "must be after start 4.0" in err


def test_edge_off_the_communication_grid(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace("width = 0.5 ", "width = 0.5005 "))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert "[inputs.V_m]" in err and "t = 0.5005 s is not on a communication point" in err


def test_unknown_key(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace("width = 0.5 ", "widht = 0.5 "))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert f"{path}:{line_of(path, 'widht')}: [inputs.V_m] widht" in err and "unknown key" in err


def test_output_the_model_does_not_have(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace("[outputs.alpha]", "[outputs.alpah]"))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert f"{path}:{line_of(path, 'alpah')}: [outputs.alpah]" in err and "not an output of flexlink_slfm" in err


def test_fmu_lacking_a_scenario_variable(tmp_path, capsys, python_fmus):
    decoupled = python_fmus["flexlink_tlfm_decoupled"]
    path = HARNESS / "slfm_pulse" / "scenario.toml"
    err = validate_exit_2(capsys, tmp_path, "--fmu", decoupled, "--scenario", path)
    assert f"{path}:{line_of(path, '[inputs.V_m]')}: [inputs.V_m]" in err
    assert f"FMU {decoupled} has no input 'V_m'" in err


def test_edited_scenario_without_regenerated_reference(tmp_path, capsys, slfm):
    case = copy_case("slfm_pulse", tmp_path)
    (case / "scenario.toml").write_text(GOOD.replace("amplitude = 1.0", "amplitude = 2.0"))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", case)
    assert str(case / "flexlink_slfm_in.csv") in err and "--update-reference" in err


def test_report_inside_harness_is_refused(tmp_path, capsys, slfm):
    code, _, err = run_cli(capsys, "validate", "--fmu", slfm, "--scenario", HARNESS / "slfm_pulse",
                           "--report", HARNESS / "report")
    assert code == 2 and "never modifies" in err and not (HARNESS / "report").exists()


def test_junit_onto_the_fmu_under_test_is_refused(tmp_path, capsys, slfm):
    own = tmp_path / "own" / "MySLFM.fmu"
    own.parent.mkdir()
    own.write_bytes(slfm.read_bytes())
    err = validate_exit_2(capsys, tmp_path, "--fmu", own, "--junit", own)
    assert f"{own}: the JUnit file would be written inside {own}" in err
    assert own.read_bytes() == slfm.read_bytes()


def test_no_fmus_in_dist(tmp_path, capsys):
    err = validate_exit_2(capsys, tmp_path, "--dist", tmp_path / "empty")
    assert "no FMUs found" in err


REFERENCE_DEFECTS = {
    # name: (edit of the CSV text, expected row, expected message)
    "missing time column": (lambda t: t.replace('"time",', '"t",', 1), 1, "the first column must be 'time'"),
    "missing time value": (lambda t: re.sub(r"\n0\.5,", "\n,", t, count=1), 502, "column 'time': '' is not a number"),
    "non-monotonic time": (lambda t: t.replace("\n0.5,", "\n0.05,", 1), 502,
                           "time 0.05 after 0.499: time must be non-decreasing"),
    "missing column": (lambda t: t.replace(',"alpha_dot"', "", 1), 1, "missing column 'alpha_dot'"),
    "non-numeric cell": (lambda t: re.sub(r"\n1\.0,[^,\n]*,", "\n1.0,abc,", t, count=1), 1002,
                         "'abc' is not a number"),
}


@pytest.mark.parametrize("defect", REFERENCE_DEFECTS)
def test_bad_reference_csv_names_file_and_row(tmp_path, capsys, slfm, defect):
    edit, row, message = REFERENCE_DEFECTS[defect]
    reference = tmp_path / "reference"
    csv_path = copy_case("slfm_pulse", reference) / "flexlink_slfm_ref.csv"
    if defect == "missing column":  # drop the header cell and the last cell of every row
        lines = csv_path.read_text().splitlines()
        csv_path.write_text("\n".join([lines[0].replace(',"alpha_dot"', "")] +
                                      [line.rsplit(",", 1)[0] for line in lines[1:]]) + "\n")
    else:
        csv_path.write_text(edit(csv_path.read_text()))
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", HARNESS / "slfm_pulse",
                          "--reference", reference)
    assert f"{csv_path}:{row}: " in err and message in err


def test_truncated_reference_is_refused(tmp_path, capsys, slfm):
    """Compared only where it has data, a reference that ends early would pass unseen."""
    reference = tmp_path / "reference"
    csv_path = copy_case("slfm_pulse", reference) / "flexlink_slfm_ref.csv"
    csv_path.write_text("\n".join(csv_path.read_text().splitlines()[:3]) + "\n")
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", HARNESS / "slfm_pulse",
                          "--reference", reference)
    assert f"{csv_path}: the last row is at t = 0.001 s, before the stop 3.0 s" in err


def test_bad_table_signal_csv_names_file_and_row(tmp_path, capsys, slfm):
    path = scenario_file(tmp_path, GOOD.replace('shape = "pulse"\namplitude = 1.0   # V\nstart = 0.0       # s\nwidth = 0.5       # s',
                                                'shape = "table"\nfile = "voltage.csv"'))
    (path.parent / "voltage.csv").write_text('"time","V_m"\n0.0,1.0\n0.5,1.0\n0.4,0.0\n')
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, "--scenario", path)
    assert f"{path.parent / 'voltage.csv'}:4: " in err and "non-decreasing" in err


@pytest.mark.slow  # a validation run
def test_table_signal_reproduces_the_pulse(tmp_path, capsys, slfm):
    """A table shape reading the committed _in.csv is the same input: the case passes."""
    case = copy_case("slfm_pulse", tmp_path)
    text = GOOD.replace('shape = "pulse"\namplitude = 1.0   # V\nstart = 0.0       # s\nwidth = 0.5       # s',
                        'shape = "table"\nfile = "flexlink_slfm_in.csv"')
    assert text != GOOD
    (case / "scenario.toml").write_text(text)
    code, out, _ = run_cli(capsys, "validate", "--fmu", slfm, "--scenario", case, "--report", tmp_path / "report")
    assert code == 0, out


@pytest.mark.parametrize("option, value", [("--jobs", "0"), ("--timeout", "-1")])
def test_bad_option_values(tmp_path, capsys, slfm, option, value):
    err = validate_exit_2(capsys, tmp_path, "--fmu", slfm, option, value)
    assert err.startswith(f"error: {option}: {value}")
