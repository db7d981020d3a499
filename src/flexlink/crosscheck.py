"""`flexlink crosscheck --out DIR`: the native FMUs as a tree for the FMI cross-check.

The layout and files follow the rules of the FMI project's cross-check repository
(modelica/fmi-cross-check, FMI-CROSS-CHECK-RULES.md, section 9.1 and appendix B):

    DIR/fmus/<FMI version>/<cs|me>/<platform>/flexlink/<version>/<model>/
        <model>.fmu  <model>_in.csv  <model>_ref.csv  <model>_ref.opt  ReadMe.md  LICENSE.txt

One folder for every native FMU (FMI 2.0 and 3.0), every interface it offers (co-simulation
and Model Exchange) and every platform it carries a binary for. FMI 2.0 platforms have the
rules' names (linux64, win64, darwin64); the rules name no FMI 3.0 platforms, so the FMI 3.0
folders use the standard's platform tuples (x86_64-linux, aarch64-darwin, ...), as the FMU's
own binaries/ folder does. The case is each model's pulse case of the bundled scenarios; its
reference is the harness's (an independent scipy solution), written with 11 significant
digits so that every CSV stays under the rules' 1 MB (the AMM's full-precision reference is
1.28 MB, 1.01 MB at 12 digits); 11 digits are far below every tolerance a cross-check or the
harness applies.
"""
from __future__ import annotations

import io
import shutil
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np

from . import __version__
from .catalog import CATALOG, MODELS
from .paths import HARNESS

TOOL = "flexlink"
CSV_LIMIT = 1_000_000  # bytes; the rules' 1 MB per CSV file
REFERENCE_DIGITS = 11
INTERFACES = {"cs": ("coSimulation", "Co-Simulation"), "me": ("modelExchange", "Model Exchange")}


def case_of(model: str) -> Path:
    """The bundled case whose input and reference go with a model's FMUs."""
    return HARNESS / f"{CATALOG[model].case_prefix}_pulse"


def build_fmus(out: Path) -> dict[tuple[str, str], Path]:
    """(FMI version, model) -> every native FMU, built for all its platforms into `out`."""
    from .build.native import STANDARDS, build_native_fmu
    return {(version, m): build_native_fmu(m, out / standard.folder, version)
            for version, standard in STANDARDS.items() for m in MODELS}


def dist_fmus(dist: Path) -> dict[tuple[str, str], Path]:
    """The native FMUs of a folder that `flexlink build` wrote (dist/native, dist/fmi3)."""
    from .build.native import native_identifier
    found = {}
    for version, folder in (("2.0", "native"), ("3.0", "fmi3")):
        for model in MODELS:
            fmu = Path(dist) / folder / f"{native_identifier(model)}.fmu"
            if not fmu.is_file():
                raise FileNotFoundError(f"has no {folder}/{fmu.name} (run `flexlink build --out {dist}`)")
            found[version, model] = fmu
    return found


def write_tree(out: Path, fmus: dict[tuple[str, str], Path] | None = None) -> list[Path]:
    """Write the tree under out/fmus/ and return its model folders. `fmus` maps (FMI
    version, model) to a built FMU; by default every native FMU is built first."""
    if fmus is None:
        with tempfile.TemporaryDirectory(prefix="flexlink_crosscheck_") as tmp:
            return write_tree(out, build_fmus(Path(tmp)))
    written, references = [], {}
    for (version, model), fmu in sorted(fmus.items()):
        if model not in references:  # rounded once, for every folder of the model
            references[model] = rounded_reference(case_of(model) / f"{model}_ref.csv")
        for kind, platform in folders_of(fmu):
            folder = Path(out) / "fmus" / version / kind / platform / TOOL / __version__ / fmu.stem
            write_model_folder(folder, fmu, model, version, kind, platform, references[model])
            written.append(folder)
    return written


def folders_of(fmu: Path) -> list[tuple[str, str]]:
    """(cs|me, platform) for every interface the FMU declares and platform it has a binary for."""
    from fmpy import read_model_description
    description = read_model_description(str(fmu))
    with zipfile.ZipFile(fmu) as archive:
        platforms = sorted({name.split("/")[1] for name in archive.namelist()
                            if name.startswith("binaries/") and name.count("/") == 2})
    kinds = [kind for kind, (attribute, _) in INTERFACES.items() if getattr(description, attribute)]
    return [(kind, platform) for kind in kinds for platform in platforms]


def write_model_folder(folder: Path, fmu: Path, model: str, version: str, kind: str, platform: str,
                       reference: str) -> None:
    """`reference`: the model's reference CSV as rounded_reference gives it."""
    case = case_of(model)
    folder.mkdir(parents=True)
    name = fmu.stem
    shutil.copyfile(fmu, folder / f"{name}.fmu")
    shutil.copyfile(case / f"{model}_in.csv", folder / f"{name}_in.csv")
    shutil.copyfile(case / f"{model}_ref.opt", folder / f"{name}_ref.opt")
    (folder / f"{name}_ref.csv").write_text(reference, newline="")
    (folder / "ReadMe.md").write_text(readme(fmu, model, version, kind, platform, case))
    (folder / "LICENSE.txt").write_text(licence_text())
    for csv in folder.glob("*.csv"):
        if csv.stat().st_size > CSV_LIMIT:
            raise ValueError(f"{csv}: {csv.stat().st_size} bytes, over the cross-check limit of {CSV_LIMIT}")


def rounded_reference(source: Path) -> str:
    """The reference CSV with REFERENCE_DIGITS significant digits; the header as it is."""
    header = source.read_text().split("\n", 1)[0]
    table = np.loadtxt(source, delimiter=",", skiprows=1, ndmin=2)
    text = io.StringIO()
    np.savetxt(text, table, delimiter=",", fmt=f"%.{REFERENCE_DIGITS}g", header=header, comments="")
    return text.getvalue()


def readme(fmu: Path, model: str, version: str, kind: str, platform: str, case: Path) -> str:
    from fmpy import read_model_description
    description = read_model_description(str(fmu))
    rows = [("Model name", fmu.stem), ("Description", description.description), ("FMI version", version),
            ("FMI type", INTERFACES[kind][1]), ("Platform", platform),
            ("Generation tool", f"flexlink-fmu {__version__}"), ("Licence", "BSD-2-Clause (LICENSE.txt)")]
    table = "\n".join(f"|{key}|{value}|" for key, value in rows[1:])
    return (f"## {fmu.stem}\n\n|{rows[0][0]}|{rows[0][1]}|\n|-|-|\n{table}\n\n"
            f"The input, reference and options are those of flexlink-fmu's validation case "
            f"`{case.name}`; the reference is rounded to {REFERENCE_DIGITS} significant digits. "
            f"The case's own description (its files renamed here after the FMU):\n\n"
            + demoted((case / "README.md").read_text().replace(f"{model}_", f"{fmu.stem}_")))


def demoted(markdown: str) -> str:
    """A Markdown text with every heading two levels lower (it sits under this file's)."""
    return "\n".join("##" + line if line.startswith("#") else line for line in markdown.splitlines()) + "\n"


def licence_text() -> str:
    """The licence file installed with the distribution (an editable install has it too)."""
    licence = next(f for f in metadata.distribution("flexlink-fmu").files or [] if f.name == "LICENSE")
    return licence.read_text()
