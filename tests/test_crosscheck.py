"""`flexlink crosscheck`: the tree of the FMI cross-check repository's rules, checked with
fmpy's own cross-check tools: its validator of an exporter's files (every model folder) and
its importer (`python -m fmpy.cross_check`), whose tube test every result must pass."""
from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.cross_check.validate_vendor_repo import validate_test_fmu
from fmpy.util import read_csv, read_ref_opt_file, validate_result
from harness_support import run_cli

from flexlink import __version__
from flexlink.catalog import MODELS
from flexlink.crosscheck import CSV_LIMIT, case_of, write_tree
from flexlink.paths import CHECKOUT

FMI2_PLATFORMS = {"linux64", "win64", "darwin64"}
FILES = {"{}.fmu", "{}_in.csv", "{}_ref.csv", "{}_ref.opt", "ReadMe.md", "LICENSE.txt"}
# 11 significant digits: each value within half a unit of the 11th digit
ROUNDING = 5e-11


@pytest.fixture(scope="module")
def session_fmus(native_fmus, fmi3_fmus):
    return {("2.0", m): native_fmus[m] for m in MODELS} | {("3.0", m): fmi3_fmus[m] for m in MODELS}


@pytest.fixture(scope="module")
def tree(session_fmus, tmp_path_factory):
    out = tmp_path_factory.mktemp("crosscheck")
    return out, write_tree(out, session_fmus)


def platforms_in(fmu: Path) -> set[str]:
    with zipfile.ZipFile(fmu) as archive:
        return {name.split("/")[1] for name in archive.namelist() if name.startswith("binaries/")}


@pytest.mark.slow  # exports and checks every FMU
def test_one_folder_per_fmu_interface_and_platform_each_valid_for_fmpy(tree, session_fmus):
    out, folders = tree
    expected = set()
    for (version, model), fmu in session_fmus.items():
        platforms = FMI2_PLATFORMS if version == "2.0" else platforms_in(fmu)
        assert version == "3.0" or platforms_in(fmu) == FMI2_PLATFORMS
        expected |= {out / "fmus" / version / kind / platform / "flexlink" / __version__ / fmu.stem
                     for kind in ("cs", "me") for platform in platforms}
    assert set(folders) == expected and len(folders) == len(expected)
    for folder in folders:
        assert validate_test_fmu(str(folder)) == [], folder
        assert {p.name for p in folder.iterdir()} == {name.format(folder.name) for name in FILES}
        assert all(csv.stat().st_size <= CSV_LIMIT for csv in folder.glob("*.csv"))
        assert (folder / "LICENSE.txt").read_text() == (CHECKOUT / "LICENSE").read_text()


@pytest.mark.slow  # exports every FMU
def test_each_folder_holds_its_fmu_and_its_case(tree, session_fmus):
    out, folders = tree
    for (version, model), fmu in session_fmus.items():
        case = case_of(model)
        for folder in (f for f in folders if f.name == fmu.stem and f"/{version}/" in f.as_posix()):
            name = folder.name
            assert (folder / f"{name}.fmu").read_bytes() == fmu.read_bytes()
            assert (folder / f"{name}_in.csv").read_bytes() == (case / f"{model}_in.csv").read_bytes()
            assert (folder / f"{name}_ref.opt").read_bytes() == (case / f"{model}_ref.opt").read_bytes()
            kind = {"cs": "Co-Simulation", "me": "Model Exchange"}[folder.parts[-5]]
            assert f"|FMI version|{version}|" in (folder / "ReadMe.md").read_text()
            assert f"|FMI type|{kind}|" in (folder / "ReadMe.md").read_text()
        written = read_csv(str(next(f for f in folders if f.name == fmu.stem) / f"{fmu.stem}_ref.csv"))
        harness = read_csv(str(case / f"{model}_ref.csv"))
        assert written.dtype.names == harness.dtype.names and len(written) == len(harness)
        for column in harness.dtype.names:
            assert np.all(np.abs(written[column] - harness[column]) <= ROUNDING * np.abs(harness[column])), column


@pytest.mark.slow  # exports every FMU
def test_the_amm_reference_is_rounded_below_the_limit_it_exceeds_at_full_precision(tree):
    assert (case_of("flexlink_tlfm_amm") / "flexlink_tlfm_amm_ref.csv").stat().st_size > CSV_LIMIT


def report_rows(html: str) -> dict[str, str]:
    """folder -> the label of its result cell, from fmpy's cross-check report."""
    rows = re.findall(r"<tr><td>([^<]+)</td>(.*?)</tr>", html, re.S)
    return {folder: re.findall(r'label label-(\w+)">([^<]*)<', cells)[-1] for folder, cells in rows}


@pytest.mark.slow  # runs every exported FMU
def test_fmpys_importer_passes_every_fmi2_folder_of_this_platform(tree, tmp_path):
    """fmpy's importer runs FMI 1.0 and 2.0 folders; the other platforms' folders hold the
    same file as linux64's."""
    out, folders = tree
    report = tmp_path / "report.html"
    subprocess.run([sys.executable, "-m", "fmpy.cross_check", "--fmus_dir", str(out / "fmus"), "--include",
                    "linux64", "--simulate", "--report", str(report)], cwd=tmp_path, check=True,
                   capture_output=True, timeout=600)
    results = report_rows(report.read_text())
    linux = {str(f) for f in folders if f.parts[-4] == "linux64"}
    assert set(results) == linux and len(linux) == 2 * len(MODELS)
    assert all(label == ("success", "100 %") for label in results.values()), results
    for folder in (f for f in folders if f.parts[-6] == "2.0"):
        same = Path(*folder.parts[:-4], "linux64", *folder.parts[-3:])
        assert (folder / f"{folder.name}.fmu").read_bytes() == (same / f"{folder.name}.fmu").read_bytes()


@pytest.mark.slow  # runs every exported FMU
def test_every_interface_runnable_here_passes_the_importers_tube_test(tree):
    """What fmpy's importer does (it runs co-simulation for an FMU that has both interfaces,
    and skips FMI 3.0), done for the interface of each folder that runs on this machine."""
    out, folders = tree
    for folder in (f for f in folders if f.parts[-4] in ("linux64", "x86_64-linux")):
        name = folder.name
        options = read_ref_opt_file(str(folder / f"{name}_ref.opt"))
        reference = read_csv(str(folder / f"{name}_ref.csv"))
        interface = {"cs": "CoSimulation", "me": "ModelExchange"}[folder.parts[-5]]
        result = simulate_fmu(str(folder / f"{name}.fmu"), fmi_type=interface, stop_time=options["StopTime"],
                              output_interval=options["StepSize"], input=read_csv(str(folder / f"{name}_in.csv")),
                              output=list(reference.dtype.names[1:]))
        assert validate_result(result, reference, stop_time=options["StopTime"]) == 0, folder
        assert read_model_description(str(folder / f"{name}.fmu")).fmiVersion == folder.parts[-6]


@pytest.fixture(scope="module")
def dist(native_fmus, fmi3_fmus, tmp_path_factory):
    """A folder as `flexlink build` writes it, of the session's native FMUs."""
    root = tmp_path_factory.mktemp("dist")
    for folder, fmus in (("native", native_fmus), ("fmi3", fmi3_fmus)):
        (root / folder).mkdir()
        for fmu in fmus.values():
            (root / folder / fmu.name).symlink_to(fmu)
    return root


@pytest.mark.slow  # exports every FMU
def test_cli_writes_the_tree_from_a_dist_folder_and_overwrites_nothing(tmp_path, capsys, dist):
    code, out, _ = run_cli(capsys, "crosscheck", "--out", tmp_path / "xc", "--dist", dist)
    written = len(list((tmp_path / "xc" / "fmus").glob("*/*/*/flexlink/*/*")))
    assert code == 0 and out == f"wrote {written} model folders under {tmp_path / 'xc' / 'fmus'}\n"
    code, _, err = run_cli(capsys, "crosscheck", "--out", tmp_path / "xc", "--dist", dist)
    assert code == 2 and err == f"error: --out {tmp_path / 'xc'}: already holds a fmus/ tree; choose a new folder\n"


def test_cli_refuses_a_dist_without_the_fmus_and_an_out_it_cannot_create(tmp_path, capsys, dist):
    code, _, err = run_cli(capsys, "crosscheck", "--out", tmp_path / "xc", "--dist", tmp_path)
    assert code == 2 and err.startswith(f"error: --dist {tmp_path}: has no native/flexlink_")
    assert "(run `flexlink build --out" in err and not (tmp_path / "xc").exists()
    code, _, err = run_cli(capsys, "crosscheck", "--out", "/proc/self/nope", "--dist", dist)
    assert code == 2 and err.startswith("error: --out /proc/self/nope: ") and err.count("\n") == 1
