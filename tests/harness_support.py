"""Helpers for the harness tests: run the CLI, make defective copies of FMUs and reference
sets, build tiny misbehaving FMUs."""
from __future__ import annotations

import shutil
import textwrap
import zipfile
from pathlib import Path

import numpy as np

from flexlink.cli import main
from flexlink.inputs.csvio import read_csv

REPO = Path(__file__).resolve().parents[1]
HARNESS = REPO / "harness"


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def patched_fmu(source: Path, target: Path, member: str, old: str, new: str) -> Path:
    """A copy of `source` in which one file of the zip has `old` replaced by `new` (once)."""
    with zipfile.ZipFile(source) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    text = entries[member].decode()
    assert text.count(old) == 1, f"{old!r} must occur once in {member}"
    entries[member] = text.replace(old, new).encode()
    target.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    return target


def copy_case(case: str, root: Path) -> Path:
    """A copy of harness/<case> under root/<case>; returns the copy's folder."""
    target = root / case
    shutil.copytree(HARNESS / case, target)
    return target


SLFM_VARIABLES = ("theta", "alpha", "theta_dot", "alpha_dot")


def misbehaving_fmu(folder: Path, name: str, do_step_body: str) -> Path:
    """A pythonfmu FMU with the SLFM's input and outputs whose do_step runs `do_step_body`
    (it sees `current_time`). Its module name is unique, so several load in one process."""
    from pythonfmu import FmuBuilder
    lines = ["import os", "import time", "from pythonfmu import Fmi2Causality, Fmi2Slave, Real", "", "",
             f"class {name}(Fmi2Slave):",
             "    def __init__(self, **kwargs):",
             "        super().__init__(**kwargs)",
             "        self.V_m = 0.0",
             '        self.register_variable(Real("V_m", causality=Fmi2Causality.input))']
    for v in SLFM_VARIABLES:
        lines += [f"        self.{v} = 0.0",
                  f'        self.register_variable(Real("{v}", causality=Fmi2Causality.output))']
    lines += ["", "    def do_step(self, current_time, step_size):"]
    lines += ["        " + line for line in textwrap.dedent(do_step_body).splitlines()]
    lines += ["        return True", ""]
    script = folder / f"{name}.py"
    script.write_text("\n".join(lines))
    return Path(FmuBuilder.build_FMU(script, dest=folder / f"{name}.fmu"))


# Regenerated references differ from the committed ones in the last bits (BLAS/LAPACK and
# numpy's SIMD kernels vary by processor), so values are compared within this fraction of
# each output's range: far below every harness bound (1e-9 rad and looser).
SAME_NUMBER_RELATIVE = 1e-12


def assert_same_reference_csv(fresh: Path, committed: Path) -> None:
    """The same reference file up to rounding: the same header (names, order, quoting) and
    row count byte for byte, every field written as the shortest repr of its float (the
    number format), and every value within SAME_NUMBER_RELATIVE of its column's range."""
    fresh_lines = Path(fresh).read_text().splitlines()
    committed_lines = Path(committed).read_text().splitlines()
    assert fresh_lines[0] == committed_lines[0], "header differs"
    assert len(fresh_lines) == len(committed_lines), "row count differs"
    for line in fresh_lines[1:]:
        assert all(repr(float(field)) == field for field in line.split(",")), line
    new, old = read_csv(fresh), read_csv(committed)
    for name in old.dtype.names:
        scale = max(np.ptp(old[name]), np.max(np.abs(old[name])), np.finfo(float).tiny)
        worst = np.max(np.abs(new[name] - old[name]))
        assert worst <= SAME_NUMBER_RELATIVE * scale, f"{name}: {worst:.3g} of range {scale:.3g}"
