"""Keeping a case's plot and result file when a run would write the same again.

Drawing a case's figure takes most of a case's time (matplotlib's axes and ticks: 1-3 s
against 0.1-0.6 s for a native FMU's run), and writing its result.csv (every value's repr)
up to a quarter of a second more. A second `flexlink validate` into the same report folder
usually writes the very same files, so each (plot.png, result.csv) is stored with a key file
beside it (.plot-key, .result-key): a hash of everything the file is made from (the simulated
result, the case with each FMU by its label) and of the code that makes it (every flexlink
module, the matplotlib version), and the digest of the file's bytes as written. The file is
kept only when both match: the run computed the same result, and nobody changed the file
since; anything else writes it anew.

With FLEXLINK_FIGURE_STORE set to a folder, the files are also kept there by key, for any
report folder: a run into a new folder copies a file the store holds for its key instead of
drawing it again (the test suite's validations of the same cases share one store).
"""
from __future__ import annotations

import hashlib
import os
import pickle
import shutil
from dataclasses import fields, replace
from functools import lru_cache
from pathlib import Path

PLOT_FILE = "plot.png"  # a case's figure, in its report folder


def holds_plots(report) -> bool:
    """Whether the folder `report` holds a case folder with a plot and its key (an earlier
    run's)."""
    return report is not None and Path(report).is_dir() and any(
        (folder / PLOT_FILE).is_file() and key_file(folder / PLOT_FILE).is_file()
        for folder in Path(report).iterdir() if folder.is_dir())


STORE_VARIABLE = "FLEXLINK_FIGURE_STORE"
KEPT_VERSIONS = 4


def key_file(path: Path) -> Path:
    """plot.png -> .plot-key, result.csv -> .result-key"""
    return path.with_name(f".{path.stem}-key")


@lru_cache(maxsize=1)
def _code_digest() -> bytes:
    import matplotlib
    package = Path(__file__).resolve().parents[1]
    sha = hashlib.sha256(matplotlib.__version__.encode())
    for path in sorted(package.rglob("*.py")):
        sha.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return sha.digest()


def files_key(case, result) -> str:
    """The key of the files drawn and written from `result`. The FMUs (plant, controller)
    stand in by what the figure shows of them, their label and interface: their variable
    sets are frozensets, whose pickles follow the string hash seed, and their file may be a
    new copy of the same FMU (a fresh folder each time). The scenario file and the reference
    file stand in by their names: where a case's folder lies shows in neither file, so a
    copy of a case in another folder (a test's, a user's) finds what the original drew."""
    from .cases import FmuInfo
    fmus = {f.name: (v.label, v.interface, v.fmi_version) for f in fields(case)
            if isinstance(v := getattr(case, f.name), FmuInfo)}
    scenario = replace(case.scenario, path=Path(case.scenario.path.name))
    reference = case.reference and replace(case.reference, path=Path(case.reference.path.name))
    drawn_from = (replace(case, scenario=scenario, reference=reference, **fmus), result)
    return hashlib.sha256(_code_digest() + pickle.dumps(drawn_from, protocol=5)).hexdigest()


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def is_current(path: Path, key: str) -> bool:
    keys = key_file(path)
    return path.is_file() and keys.is_file() and keys.read_text() == f"{key} {_digest(path)}"


def remember(path: Path, key: str) -> None:
    key_file(path).write_text(f"{key} {_digest(path)}")


def forget(path: Path) -> None:
    """A case without this file this run keeps none from an earlier one."""
    for name in (path, key_file(path)):
        name.unlink(missing_ok=True)


def _store_entry(path: Path, key: str) -> Path | None:
    """<store>/<code digest>/<key>/<file name>: a folder per version of the drawing code, so
    that a new version can drop the folders of the others."""
    store = os.environ.get(STORE_VARIABLE)
    return Path(store) / _code_digest().hex()[:16] / key / path.name if store else None


def _begun(folder: Path) -> float:
    try:
        return folder.stat().st_mtime
    except FileNotFoundError:  # removed by another process meanwhile
        return 0.0


def fetch(path: Path, key: str) -> bool:
    """Copy the file made from `key` out of the store; False when the store holds none."""
    entry = _store_entry(path, key)
    if entry is None:
        return False
    try:
        shutil.copyfile(entry, path)
    except FileNotFoundError:  # none stored, or another version's process just removed it
        return False
    return True


def store(path: Path, key: str) -> None:
    """Keep a copy of the file just written under its key (a whole file or none: several
    processes may store the same key at once). The first file of a new code version removes
    the files of every other version but the KEPT_VERSIONS - 1 most recently begun (other
    clones at other commits may share the store)."""
    entry = _store_entry(path, key)
    if entry is None or entry.is_file():
        return
    version = entry.parents[1]
    if not version.is_dir():
        others = sorted(version.parent.glob("*"), key=_begun, reverse=True)
        for other in others[KEPT_VERSIONS - 1:]:
            shutil.rmtree(other, ignore_errors=True)
    partial = entry.with_name(f".{entry.name}.{os.getpid()}")
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, partial)
        os.replace(partial, entry)
    except OSError:  # a full disk, or the folder removed meanwhile: the report has its file
        partial.unlink(missing_ok=True)
