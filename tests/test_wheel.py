"""The package as a user gets it: a wheel, installed (not editable) into a fresh venv and run
from a folder outside the checkout, builds all six FMUs, validates them against the bundled
scenarios and writes reference data into the current folder, never into site-packages.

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
from pathlib import Path

import pytest

from flexlink import __version__
from flexlink.catalog import MODELS
from flexlink.paths import CHECKOUT
from flexlink.harness.scenario import find_scenarios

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


def test_installed_wheel_builds_validates_and_writes_references_outside_the_checkout(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    wheels = tmp_path / "wheels"
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", wheels, CHECKOUT], tmp_path, env)
    wheel = next(wheels.glob("flexlink_fmu-*.whl"))
    venv = fresh_venv(tmp_path, env)
    run([sys.executable, "-m", "pip", "--python", venv / "bin" / "python", "install", "--quiet", "--no-deps", wheel],
        tmp_path, env)
    package = Path(run([venv / "bin" / "python", "-c", "import flexlink; print(flexlink.__file__)"],
                       tmp_path, env).stdout.strip()).parent
    assert package.is_relative_to(venv) and not package.is_relative_to(CHECKOUT)
    installed = package_digest(package)
    flexlink = venv / "bin" / "flexlink"
    work = tmp_path / "work"
    work.mkdir()

    assert run([flexlink, "--version"], work, env).stdout == f"flexlink-fmu {__version__}\n"
    run([flexlink, "build", "--out", "X"], work, env)
    built = sorted(p.relative_to(work / "X").as_posix() for p in (work / "X").rglob("*.fmu"))
    assert built == sorted([f"python/{m}.fmu" for m in MODELS] + [f"native/{m}_native.fmu" for m in MODELS]
                           + [f"fmi3/{m}_native.fmu" for m in MODELS])

    validated = run([flexlink, "validate", "--dist", "X", "--report", "report"], work, env).stdout
    cases = len(find_scenarios(CHECKOUT / "harness"))
    # pythonfmu CS; native FMI 2.0 CS and ME; native FMI 3.0 CS and ME
    assert f"{5 * cases} passed, 0 failed" in validated

    references = run([flexlink, "reference"], work, env).stdout
    for case in find_scenarios(CHECKOUT / "harness"):
        assert f"wrote {Path('build/reference') / case.parent.name}" in references
        assert list((work / "build" / "reference" / case.parent.name).glob("*_ref.csv"))
    refused = run([flexlink, "reference", "--update-reference"], work, env, expect=2)
    assert refused.stderr.startswith("error: --update-reference would rewrite the scenarios installed")
    assert package_digest(package) == installed  # nothing written into site-packages
