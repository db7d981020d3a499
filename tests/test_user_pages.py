"""What docs/sweeps.md tells a user holds: the Python example runs as a script, a sweep's
folder says how it was made, and `make clean` leaves the folders the docs write results to
alone."""
from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from harness_support import REPO

DOCS = REPO / "docs"


def python_example() -> str:
    return re.search(r"```python\n(.*?)```", (DOCS / "sweeps.md").read_text(), re.S).group(1)


@pytest.mark.slow  # a Dask cluster
def test_the_sweep_example_runs_as_a_script(tmp_path, native_fmus):
    """As a user runs it: a file, `python file.py`, from a folder holding examples/ and the
    dist/ of `make validate`, whose AMM FMU the sweep runs (test_build_package.py checks
    that a sweep without it builds one for this machine)."""
    (tmp_path / "examples").symlink_to(REPO / "examples")
    (tmp_path / "dist" / "native").mkdir(parents=True)
    amm = native_fmus["flexlink_tlfm_amm"]
    (tmp_path / "dist" / "native" / amm.name).symlink_to(amm)
    script = tmp_path / "my_sweep.py"
    script.write_text(python_example())
    run = subprocess.run([sys.executable, script.name], cwd=tmp_path, capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Nanny failed" not in run.stderr and "Traceback" not in run.stderr
    out = tmp_path / "results" / "amm_payload"
    # the printed describe() of the table: 200 runs, the parameters among its columns
    assert re.search(r"count\s+200\.0", run.stdout) and "payload_mass" in run.stdout
    spec = REPO / "examples" / "sweeps" / "amm_payload.toml"
    assert (out / "spec.toml").read_bytes() == spec.read_bytes()
    made = json.loads((out / "provenance.json").read_text())
    assert made["sampling"] == {"method": "lhs", "count": 200, "seed": 2026}
    assert made["start_values"] == {"inertia_model": 1.0}
    assert made["fmu"]["model_identifier"] == "flexlink_tlfm_amm_native"
    assert made["fmu"]["built_from"] == {"model": "flexlink_tlfm_amm", "variant": "native"}
    assert re.fullmatch(r"\{[0-9a-f-]{36}\}", made["fmu"]["guid"])
    assert made["fmu"]["sha256"] == hashlib.sha256(amm.read_bytes()).hexdigest()  # dist/'s, not a new build
    page = (out / "index.html").read_text()
    assert made["fmu"]["guid"] in page and "lhs, 200 draws, seed 2026" in page
    assert "inertia_model = 1" in page


def test_make_clean_keeps_results(tmp_path):
    shutil.copy(REPO / "Makefile", tmp_path / "Makefile")
    made = ["dist/native/x.fmu", "report/index.html", "build/reference/x.csv"]
    kept = ["results/amm_payload/index.html", "examples/sweeps/amm_payload.toml", "my_cases/a/scenario.toml"]
    for name in made + kept:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("x")
    subprocess.run(["make", "-s", "clean"], cwd=tmp_path, check=True, timeout=60)
    assert not any((tmp_path / Path(name).parts[0]).exists() for name in made)
    assert all((tmp_path / name).exists() for name in kept)
    # where the docs put results is not what clean removes
    for page in ("sweeps.md", "harness.md"):
        for folder in re.findall(r"--out (\w+)/", (DOCS / page).read_text()):
            assert folder not in ("dist", "report", "build"), (page, folder)
