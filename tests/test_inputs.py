"""Untrusted input files and options: every one is refused before anything runs or is
allocated, with one `error:` line naming the file (and line or key) and exit status 2; the
size limits say what they are and how to raise them (docs/errors.md)."""
from __future__ import annotations

import struct
import zipfile

import pytest

from flexlink.inputs.limits import LIMITS
from harness_support import HARNESS, run_cli

SLFM_PULSE = HARNESS / "slfm_pulse" / "scenario.toml"


def exit_2(capsys, *argv) -> str:
    code, out, err = run_cli(capsys, *argv)
    assert code == 2, out + err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "Traceback" not in out + err
    return err


def sweep_exit_2(capsys, tmp_path, spec_text: str) -> tuple[str, object]:
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_text)
    err = exit_2(capsys, "sweep", spec, "--out", tmp_path / "out")
    assert not (tmp_path / "out").exists()
    return err, spec


def spec_with(parameters: str, top: str = 'scenario = "slfm_pulse"\n') -> str:
    """An SLFM spec named by model: loading it builds nothing, so these checks need no FMU.
    `top`: the top-level keys (a scenario, or an inline grid and inputs)."""
    return f'{top}[fmu]\nmodel = "flexlink_slfm"\n{parameters}'


def line_of(path, fragment) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if fragment in line)


# ---- text that is not what it claims --------------------------------------------------------

def test_a_spec_that_is_not_utf8_names_the_line(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_bytes(spec_with("").encode() + b'description = "caf\xe9"\n')
    err = exit_2(capsys, "sweep", spec, "--out", tmp_path / "out")
    assert f"{spec}:4: byte 0xe9 is not UTF-8 text" in err


def test_a_scenario_and_a_reference_csv_that_are_not_utf8(tmp_path, capsys, native_fmus):
    case = tmp_path / "latin1_case"
    case.mkdir()
    (case / "scenario.toml").write_bytes(SLFM_PULSE.read_bytes().replace(b"SLFM pulse", b"SLFM \xb5 pulse"))
    err = exit_2(capsys, "validate", "--fmu", native_fmus["flexlink_slfm"], "--scenario", case,
                 "--report", tmp_path / "report")
    assert f"{case / 'scenario.toml'}:1: byte 0xb5 is not UTF-8" in err
    (case / "scenario.toml").write_bytes(SLFM_PULSE.read_bytes())
    for name in ("flexlink_slfm_in.csv", "flexlink_slfm_ref.opt"):
        (case / name).write_bytes((HARNESS / "slfm_pulse" / name).read_bytes())
    reference = (HARNESS / "slfm_pulse" / "flexlink_slfm_ref.csv").read_bytes().split(b"\n")
    reference[3] = reference[3].replace(b",", b"\xff,", 1)
    (case / "flexlink_slfm_ref.csv").write_bytes(b"\n".join(reference))
    err = exit_2(capsys, "validate", "--fmu", native_fmus["flexlink_slfm"], "--scenario", case,
                 "--report", tmp_path / "report")
    assert f"{case / 'flexlink_slfm_ref.csv'}:4: byte 0xff is not UTF-8" in err
    assert not (tmp_path / "report").exists()


def test_an_fmu_given_where_a_toml_file_is_expected(tmp_path, capsys, native_fmus):
    fmu = native_fmus["flexlink_slfm"]
    err = exit_2(capsys, "sweep", fmu, "--out", tmp_path / "out")
    assert f"{fmu}: is a zip archive (an FMU?), expected a TOML file" in err
    err = exit_2(capsys, "validate", "--fmu", fmu, "--scenario", fmu, "--report", tmp_path / "report")
    assert f"{fmu}: is a zip archive (an FMU?), expected a TOML file" in err


@pytest.mark.parametrize("nesting", ["[" * 20000 + "]" * 20000, "{a = " * 5000 + "1" + "}" * 5000])
def test_deeply_nested_toml(tmp_path, capsys, nesting):
    err, spec = sweep_exit_2(capsys, tmp_path, f"deep = {nesting}\n")
    assert "nested too deeply" in err


def test_dev_zero_as_the_spec_stops_at_the_size_limit(tmp_path, capsys):
    err = exit_2(capsys, "sweep", "/dev/zero", "--out", tmp_path / "out")
    limit = LIMITS["toml_bytes"]
    assert f"/dev/zero: {limit.default + 1:,} bytes in a TOML file exceeds the limit of {limit.default:,} " \
           f"(set {limit.variable} to raise it)" in err


# ---- sizes ---------------------------------------------------------------------------------

def test_a_linspace_of_1e9_points(tmp_path, capsys):
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with(
        "[parameters.link_stiffness]\nlinspace = [0.5, 1.0, 1000000000]\n"))
    assert f"{spec}:5: [parameters.link_stiffness] linspace: 1,000,000,000 runs in a sweep exceeds the " \
           "limit of 10,000,000 (set FLEXLINK_MAX_RUNS to raise it)" in err


def test_a_grid_of_1000_to_the_4th(tmp_path, capsys):
    names = ("link_stiffness", "viscous_damping", "link_inertia", "hub_inertia")
    body = "".join(f"[parameters.{n}]\nlinspace = [0.5, 1.0, 1000]\n" for n in names)
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with(body))
    assert "1,000,000,000,001 runs in a sweep exceeds the limit of 10,000,000" in err  # and the nominal run
    assert f"{spec}: [parameters]" in err


def test_raising_the_run_limit_lets_a_large_grid_load(tmp_path, monkeypatch):
    from flexlink.inputs.errors import InputError
    from flexlink.sweep.spec import load_spec
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_with("[parameters.link_stiffness]\nlinspace = [0.5, 1.0, 2000]\n"))
    monkeypatch.setenv("FLEXLINK_MAX_RUNS", "1000")
    with pytest.raises(InputError, match="linspace: 2,000 runs in a sweep exceeds the limit of 1,000 "):
        load_spec(spec)
    monkeypatch.setenv("FLEXLINK_MAX_RUNS", "3000")
    assert load_spec(spec).runs == 2000


@pytest.mark.parametrize("count", [10**9, 2**63 - 1])
def test_a_huge_sampling_count(tmp_path, capsys, count):
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with(
        f"[sampling]\ncount = {count}\nseed = 1\n[parameters.link_stiffness]\n"
        "distribution = \"uniform\"\nlow = 0.5\nhigh = 1.0\n"))
    assert f"{spec}:5: [sampling] count: {count + 1:,} runs in a sweep exceeds the limit" in err


def test_the_trajectories_kept_are_bounded(tmp_path, capsys):
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with(
        "[parameters.link_stiffness]\nlinspace = [0.5, 1.0, 1000]\n",
        'scenario = "slfm_pulse"\ntrajectory_points = 100000\n'))
    # 1001 runs x 100 000 points x 4 outputs
    assert f"{spec}:2: trajectory_points: 400,400,000 trajectory values kept" in err
    assert "FLEXLINK_MAX_TRAJECTORY_VALUES" in err


INLINE = """start = 0.0
stop = {stop}
step = {step}
[inputs.V_m]
shape = "constant"
value = 1.0
"""


def test_an_inline_grid_of_1e12_time_points(tmp_path, capsys):
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with(
        "[parameters.link_stiffness]\nvalues = [0.7]\n", INLINE.format(stop="1e9", step="1e-3")))
    assert str(spec) in err
    assert f"{spec}:3: step: 1,000,000,000,000 communication steps in a run exceeds the limit of " \
           "10,000,000 (set FLEXLINK_MAX_TIME_POINTS to raise it)" in err


def test_a_subnormal_step(tmp_path, capsys):
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with(
        "[parameters.link_stiffness]\nvalues = [0.7]\n", INLINE.format(stop="1.0", step="5e-324")))
    assert f"{spec}:3: step: 5e-324 s gives more steps than a number can hold" in err


def test_a_square_wave_faster_than_the_step(tmp_path, capsys):
    inline = INLINE.format(stop="1.0", step="1e-3").replace('"constant"\nvalue = 1.0', '"square"\namplitude = 1.0\nfrequency = 1e300')
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with("[parameters.link_stiffness]\nvalues = [0.7]\n", inline))
    assert f"{spec}:{line_of(spec, 'frequency')}: [inputs.V_m] frequency: 1e+300 Hz: a half period" in err


def test_a_reference_csv_of_1e7_rows(tmp_path, capsys):
    (tmp_path / "big.csv").write_bytes(b'"time","theta"\n' + b"0,0\n" * 10**7)
    err, spec = sweep_exit_2(capsys, tmp_path, spec_with(
        "[parameters.link_stiffness]\nvalues = [0.7]\n", 'scenario = "slfm_pulse"\nreference = "big.csv"\n'))
    assert f"{tmp_path / 'big.csv'}: 10,000,000 data rows in a CSV file exceeds the limit of 2,000,000 " \
           "(set FLEXLINK_MAX_CSV_ROWS to raise it)" in err


# ---- output folders ------------------------------------------------------------------------

def test_output_folders_that_cannot_be_created(tmp_path, capsys, native_fmus):
    spec = tmp_path / "spec.toml"
    spec.write_text(spec_with("[parameters.link_stiffness]\nvalues = [0.7]\n"))
    err = exit_2(capsys, "sweep", spec, "--out", "/proc/self/nope")
    assert "--out: cannot create the folder /proc/self/nope" in err
    err = exit_2(capsys, "validate", "--fmu", native_fmus["flexlink_slfm"], "--scenario", SLFM_PULSE,
                 "--report", "/proc/self/nope")
    assert "--report: cannot create the folder /proc/self/nope" in err
    err = exit_2(capsys, "reference", "--scenario", SLFM_PULSE, "--out", "/proc/self/nope")
    assert "--out: cannot create the folder /proc/self/nope" in err


# ---- FMU archives --------------------------------------------------------------------------

def declaring(source, target, size: int):
    """A copy of the FMU whose central directory says its first member is `size` bytes."""
    data = bytearray(source.read_bytes())
    start = data.rindex(b"PK\x05\x06")
    offset = struct.unpack_from("<I", data, start + 16)[0]   # the first central-directory entry
    struct.pack_into("<I", data, offset + 24, size)           # its uncompressed size
    target.write_bytes(bytes(data))
    return target


def test_a_zip_bomb_is_refused_before_it_is_unpacked(tmp_path, capsys, native_fmus):
    bomb = declaring(native_fmus["flexlink_slfm"], tmp_path / "bomb.fmu", 0xFFFFFFF0)
    err = exit_2(capsys, "validate", "--fmu", bomb, "--report", tmp_path / "report")
    assert f"--fmu {bomb}: " in err and "unpacked bytes in an FMU exceeds the limit of 1,073,741,824" in err
    assert "FLEXLINK_MAX_FMU_BYTES" in err


def test_a_member_larger_than_it_declares_stops_at_its_declared_size(tmp_path):
    from flexlink.inputs.errors import InputError
    from flexlink.inputs.fmu_archive import extract_fmu
    archive = tmp_path / "liar.fmu"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", b"\0" * (4 << 20))
    declaring(archive, archive, 1000)
    with pytest.raises(InputError, match="member 'modelDescription.xml' is damaged"):
        extract_fmu(archive, tmp_path / "unzipped")
    assert (tmp_path / "unzipped" / "modelDescription.xml").stat().st_size <= 1000


def test_a_member_outside_the_fmu_folder_is_refused(tmp_path, capsys):
    archive = tmp_path / "slip.fmu"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("../../evil.txt", b"x")
    err = exit_2(capsys, "validate", "--fmu", archive, "--report", tmp_path / "report")
    assert "member '../../evil.txt' would be written outside the FMU's folder" in err
    assert not (tmp_path.parent / "evil.txt").exists()


# ---- the sweep's own structure ---------------------------------------------------------------

def test_loading_a_spec_builds_nothing():
    """A spec naming one of our models is described by the model's interface; the FMU is built
    only when the sweep runs."""
    from flexlink.catalog import MODELS
    from flexlink.sweep.spec import load_spec
    spec = load_spec(HARNESS.parent / "examples" / "sweeps" / "amm_payload.toml")
    assert spec.fmu.path is None and spec.fmu.guid is None
    assert (spec.fmu.model, spec.fmu.variant, spec.runs) == ("flexlink_tlfm_amm", "native", 200)
    interface = MODELS["flexlink_tlfm_amm"].interface
    assert {n: v.value_reference for n, v in spec.fmu.variables.items()} == \
           {v.name: v.value_reference for v in interface.variables}


def test_the_cluster_module_is_a_module():
    import importlib
    import types
    import flexlink.sweep
    module = importlib.import_module("flexlink.sweep.cluster")
    assert isinstance(module, types.ModuleType) and flexlink.sweep.cluster is module


def test_a_reference_file_reads_as_the_csv_module_reads_it():
    """read_csv's one-pass parse of plain rows gives what Python's csv module and float() give
    row by row, bit for bit; a row it cannot take in one pass (a quoted cell) still reads the same."""
    import csv
    import numpy as np
    from flexlink.inputs.csvio import read_csv
    path = HARNESS / "tlfm_amm_pulse" / "flexlink_tlfm_amm_ref.csv"
    rows = list(csv.reader(path.read_text().splitlines()))
    expected = np.array([[float(cell) for cell in row] for row in rows[1:] if row])
    table = read_csv(path)
    assert table.dtype.names == tuple(rows[0])
    assert np.array_equal(np.column_stack([table[n] for n in table.dtype.names]), expected)


def test_a_quoted_cell_reads_row_by_row(tmp_path):
    from flexlink.inputs.csvio import read_csv
    path = tmp_path / "quoted.csv"
    path.write_text('"time","x"\n0.0,1.5\n"0.25",2.5\n')
    table = read_csv(path)
    assert table["time"].tolist() == [0.0, 0.25] and table["x"].tolist() == [1.5, 2.5]
