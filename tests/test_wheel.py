"""The package as a user gets it: a wheel, installed (not editable) into a fresh venv and run
from a folder outside the checkout, finds every kind of data it ships. It builds one FMU of
each kind (pythonfmu: the slave template and the runtime; native FMI 2.0 and 3.0: the C
sources) and compares them with the test cache's, validates them on one bundled case (its
scenario and reference data), regenerates one reference into the current folder, and writes
nothing into site-packages. The installed data files are exactly the tracked files of the
data folders.

The fresh venv borrows the test venv's third-party packages through a .pth line (so nothing
is downloaded); a .pth line adds a folder, not the .pth files in it, so the editable install
of the checkout stays invisible. The test asserts that `flexlink` is imported from the venv.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

from fmu_cache import fmi3_targets
from harness_support import assert_same_reference_csv

from flexlink import __version__
from flexlink.paths import CHECKOUT, HARNESS

pytestmark = pytest.mark.slow  # builds and installs a wheel


def run(command, cwd, env, expect=0) -> subprocess.CompletedProcess:
    result = subprocess.run([str(c) for c in command], cwd=cwd, env=env, capture_output=True,
                            text=True, timeout=600)
    assert result.returncode == expect, (command, result.stdout[-2000:], result.stderr[-3000:])
    return result


def package_digest(folder: Path) -> str:
    """One hash of every file but the byte-code caches (Python may write those at run time)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        digest.update(str(path.relative_to(folder)).encode() + path.read_bytes())
    return digest.hexdigest()


def fresh_venv(root: Path, env) -> Path:
    venv = root / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", venv], root, env)
    site = Path(run([venv / "bin" / "python", "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                    root, env).stdout.strip())
    (site / "borrowed.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return venv


MODEL = "flexlink_slfm"
BUILT_BY_THE_CLI = [MODEL, f"{MODEL}_native"]  # pythonfmu; native FMI 2.0 for every platform
# The FMI 3.0 FMU by the installed package's builder, for the targets the test cache builds it
# for (this machine only: the cross-compilers read no package data the host build does not)
FMI3_BUILD = "from flexlink.build.native import build_native_fmu; build_native_fmu({!r}, 'X/fmi3', '3.0', {!r})"


def members(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def data_folders() -> dict[str, str]:
    """flexlink/data/<name> -> the checkout folder it is mapped from (pyproject.toml)."""
    mapping = tomllib.loads((CHECKOUT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    return {package.removeprefix("flexlink.data."): folder for package, folder in mapping.items()
            if package.startswith("flexlink.data.")}


def tracked_files(folder: str) -> set[str]:
    listing = subprocess.run(["git", "ls-files", "--", folder], cwd=CHECKOUT, capture_output=True, text=True,
                             check=True).stdout.split()
    return {name.removeprefix(f"{folder}/") for name in listing}


def test_the_test_venv_holds_the_build_requirements():
    """The wheel below is built without build isolation, with the test venv's setuptools
    (pip would otherwise install a fresh one into a throw-away venv for every build, 3 s):
    the test extra must ask for what the build system requires."""
    project = tomllib.loads((CHECKOUT / "pyproject.toml").read_text())
    assert set(project["build-system"]["requires"]) <= set(project["project"]["optional-dependencies"]["test"])


def installed_wheel(tmp_path: Path, env) -> Path:
    """The flexlink package folder of a wheel of the checkout, installed into a fresh venv."""
    wheels = tmp_path / "wheels"
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation", "-w", wheels,
         CHECKOUT], tmp_path, env)
    wheel = next(wheels.glob("flexlink_fmu-*.whl"))
    venv = fresh_venv(tmp_path, env)
    run([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "--quiet", "--no-deps", wheel],
        tmp_path, env)
    package = Path(run([venv / "bin" / "python", "-c", "import flexlink; print(flexlink.__file__)"],
                       tmp_path, env).stdout.strip()).parent
    assert package.is_relative_to(venv) and not package.is_relative_to(CHECKOUT)
    return package


def test_installed_wheel_finds_every_kind_of_data_outside_the_checkout(tmp_path, python_fmus, native_fmus,
                                                                      fmi3_fmus):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    package = installed_wheel(tmp_path, env)
    for name, folder in data_folders().items():
        shipped = {p.relative_to(package / "data" / name).as_posix() for p in (package / "data" / name).rglob("*")
                   if p.is_file() and "__pycache__" not in p.parts}
        assert shipped == tracked_files(folder), name
    installed = package_digest(package)
    flexlink = package.parents[3] / "bin" / "flexlink"
    work = tmp_path / "work"
    work.mkdir()

    assert run([flexlink, "--version"], work, env).stdout == f"flexlink-fmu {__version__}\n"
    run([flexlink, "build", "--out", "X", *(f"--model={m}" for m in BUILT_BY_THE_CLI)], work, env)
    run([flexlink.with_name("python"), "-c", FMI3_BUILD.format(MODEL, fmi3_targets(MODEL))], work, env)
    built = sorted(p.relative_to(work / "X").as_posix() for p in (work / "X").rglob("*.fmu"))
    assert built == [f"fmi3/{MODEL}_native.fmu", f"native/{MODEL}_native.fmu", f"python/{MODEL}.fmu"]
    # the same sources as the checkout's: the same FMUs (pythonfmu stamps its entries with the time);
    # the native ones byte for byte, which is also the test cache's check that a fresh native build
    # is the cached FMU (tests/fmu_cache.py: the builds are reproducible), and --model built just
    # the FMUs it names
    assert (work / "X" / "native" / f"{MODEL}_native.fmu").read_bytes() == native_fmus[MODEL].read_bytes()
    assert (work / "X" / "fmi3" / f"{MODEL}_native.fmu").read_bytes() == fmi3_fmus[MODEL].read_bytes()
    assert members(work / "X" / "python" / f"{MODEL}.fmu") == members(python_fmus[MODEL])

    # one bundled case by its name (its scenario and reference data from the installed
    # package): pythonfmu CS; native FMI 2.0 CS and ME; native FMI 3.0 CS and ME
    validated = run([flexlink, "validate", "--dist", "X", "--scenario", "slfm_pulse", "--report", "report"],
                    work, env).stdout
    assert "5 passed, 0 failed" in validated

    case = package / "data" / "harness" / "slfm_pulse"
    references = run([flexlink, "reference", "--scenario", case], work, env).stdout
    assert f"wrote {Path('build/reference') / 'slfm_pulse'}" in references
    assert_same_reference_csv(work / "build" / "reference" / "slfm_pulse" / f"{MODEL}_ref.csv",
                              HARNESS / "slfm_pulse" / f"{MODEL}_ref.csv")
    refused = run([flexlink, "reference", "--update-reference"], work, env, expect=2)
    assert refused.stderr.startswith("error: --update-reference would rewrite the scenarios installed")
    assert package_digest(package) == installed  # nothing written into site-packages
