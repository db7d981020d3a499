"""The facts in README.md, CHANGELOG.md and docs/ that come from the code: the interface
tables of docs/models.md (generated), the CHANGELOG's value-reference contract, FMU count
and platforms, the list of cases, the accuracy bounds and the benchmark figures quoted twice
(the other lists and counts: test_doc_lists.py).
Each is checked against the code (or the one table it repeats), so the text cannot drift."""
from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexlink.build import fmu_builders
from flexlink.catalog import CONTROLLERS, MODELS
from flexlink.docs import BLOCKS, generated_block
from flexlink.harness.scenario import find_scenarios, load_scenario
from flexlink.paths import CHECKOUT, HARNESS
from flexlink.build import build_case_ssp
from flexlink.ssp import ssp_cases
from flexlink.build.toolchain import TARGETS
from doc_support import DOCS, NUMBER_WORDS, page, table_rows

CHANGELOG = (CHECKOUT / "CHANGELOG.md").read_text()
# the CHANGELOG's value-reference table: the causality each column holds
COLUMNS = ("inputs", "outputs", "locals", "parameters", "start values", "Model Exchange")
ITEM = re.compile(r"`(\w+)`(?:-`(\w+)`)? (\d+)(?:-(\d+))?")


def test_models_page_interface_tables_are_up_to_date():
    assert generated_block() in (DOCS / "models.md").read_text(), "run `flexlink docs` to regenerate them"


def test_controllers_page_interface_tables_are_up_to_date():
    begin = next(b for b in BLOCKS if "controller" in b)
    assert generated_block(begin) in (DOCS / "controllers.md").read_text(), "run `flexlink docs` to regenerate them"


def column_of(variable, model: str) -> str:
    interface = MODELS[model].interface
    if variable in interface.derivative_variables:
        return "Model Exchange"
    if variable.causality == "parameter" and variable.name.endswith("_start"):
        return "start values"
    return {"input": "inputs", "output": "outputs", "local": "locals", "parameter": "parameters"}[variable.causality]


def listed(cell: str, model: str) -> dict[str, int]:
    """name -> value reference of every variable a cell names, ranges expanded in value
    reference order (a range must hold exactly the variables between its two ends); the cell
    prints no other number."""
    interface = MODELS[model].interface
    every = sorted(interface.variables + interface.derivative_variables, key=lambda v: v.value_reference)
    assert not re.search(r"\d", ITEM.sub("", cell)), f"{model}: a number outside `name` N or `first`-`last` N-M: {cell}"
    names = {}
    for first, last, low, high in ITEM.findall(cell):
        if not last:
            names[first] = int(low)
            continue
        inside = [v for v in every if int(low) <= v.value_reference <= int(high)]
        assert [inside[0].name, inside[-1].name] == [first, last], (model, cell)
        names |= {v.name: v.value_reference for v in inside}
    return names


@pytest.mark.parametrize("model", sorted(MODELS))
def test_changelog_value_references_are_the_interfaces(model):
    (row,) = table_rows(CHANGELOG, f"`{model}`")
    interface = MODELS[model].interface
    every = interface.variables + interface.derivative_variables
    by_name = {v.name: v for v in every}
    found = {}
    for column, cell in zip(COLUMNS, row[1:], strict=True):
        names = listed(cell, model)
        assert all(column_of(by_name[n], model) == column for n in names), (column, cell)
        found |= names
    assert found == {v.name: v.value_reference for v in every}


def test_changelog_names_the_integer_parameters():
    sentence = re.search(r"Every variable is Real except the Integer parameters ([^.]+)\.", CHANGELOG.replace("\n", " "))
    integers = {v.name for m in MODELS for v in MODELS[m].interface.variables if v.type == "Integer"}
    assert sentence and set(re.findall(r"`(\w+)`", sentence.group(1))) == integers


def test_changelog_counts_the_fmus_and_names_every_platform(tmp_path):
    builders = fmu_builders(tmp_path)
    controllers = [name for name in builders if name.removeprefix("fmi3/").removesuffix("_native") in CONTROLLERS]
    text = CHANGELOG.replace("\n", " ")
    assert f"{NUMBER_WORDS[len(builders) - len(controllers)]} FMUs, {NUMBER_WORDS[len(MODELS)].lower()} for each model" in text
    assert f"{NUMBER_WORDS[len(controllers)]} controller FMUs, two for each controller" in text
    assert all(f"`{target}`" in CHANGELOG for target in TARGETS)
    assert all(f"`binaries/{platform}`" in CHANGELOG for platform in ("linux64", "win64", "darwin64"))



def open_loop_cases() -> dict:
    """The open-loop cases by name (docs/harness.md); the closed-loop ones are in
    docs/closed_loop.md (tests/test_closed_loop.py)."""
    scenarios = (load_scenario(path) for path in find_scenarios(HARNESS))
    return {s.name: s for s in scenarios if s.loop is None}


def test_harness_page_lists_every_case_with_its_model_and_stop():
    rows = [row for row in table_rows((DOCS / "harness.md").read_text(), r"`\w+_(?:pulse|square)`")
            if row[1].startswith("`flexlink_")]  # the Cases table, not the measured errors
    documented = {row[0].strip("`"): (row[1].strip("`"), row[3]) for row in rows}
    cases = open_loop_cases()
    assert set(documented) == set(cases)
    for name, scenario in cases.items():
        assert documented[name] == (", ".join(scenario.models), f"{scenario.grid.stop:g} s"), name


def test_measured_errors_table_covers_every_case_within_its_bounds():
    rows = [row for row in table_rows((DOCS / "harness.md").read_text(), r"`\w+_(?:pulse|square)`")
            if row[1].endswith("rad")]  # the measured worst errors: angles, rates, positions
    cases = open_loop_cases()
    assert {row[0].strip("`") for row in rows} == set(cases)
    for row in rows:
        scenario = cases[row[0].strip("`")]
        interface = MODELS[scenario.models[0]].interface
        for cell, unit in zip(row[1:], ("rad", "rad/s", "m")):
            bounds = [t.max_abs for name, t in scenario.tolerances.items() if interface[name].unit == unit]
            if cell != "-":
                assert float(cell.split()[0]) < min(bounds), (row, unit)


def bounds_of(models: set[str], unit: str) -> set[float]:
    """Every max_abs of the bundled cases' outputs in `unit` for those models."""
    found = set()
    for scenario in open_loop_cases().values():
        if set(scenario.models) <= models:
            model = MODELS[scenario.models[0]].interface
            found |= {t.max_abs for name, t in scenario.tolerances.items() if model[name].unit == unit}
    return found


LINEAR = {"flexlink_slfm", "flexlink_tlfm_decoupled"}
AMM = {"flexlink_tlfm_amm"}


def test_the_pass_bounds_table_is_the_scenarios():
    rows = {row[0]: row[1:] for row in table_rows((DOCS / "harness.md").read_text(), r"(?:SLFM, TLFM decoupled|TLFM AMM)")}
    number = lambda cell: {float(x) for x in re.findall(r"\d(?:\.\d+)?e-\d+", cell)}  # noqa: E731
    assert number(rows["SLFM, TLFM decoupled"][0]) == bounds_of(LINEAR, "rad")
    assert number(rows["SLFM, TLFM decoupled"][1]) == bounds_of(LINEAR, "rad/s")
    assert number(rows["TLFM AMM"][0]) == bounds_of(AMM, "rad")
    assert number(rows["TLFM AMM"][1]) == bounds_of(AMM, "rad/s")
    assert number(rows["TLFM AMM"][2]) == bounds_of(AMM, "m")


@pytest.mark.parametrize("page, sentence", [
    ("README.md", r"within bounds of (\S+) rad for the linear models and (\S+) rad for the AMM"),
    ("docs/interfaces.md", r"the scenario bounds, (\S+) rad on the linear models\s+and (\S+) rad on the AMM"),
    ("docs/native.md", r"tolerances \((\S+) rad on the linear models, (\S+) rad on the AMM\)"),
])
def test_quoted_accuracy_is_the_scenarios_bound(page, sentence):
    found = re.search(sentence, (CHECKOUT / page).read_text())
    assert found, f"{page}: the sentence moved; keep it or update this test"
    assert {float(found.group(1))} == bounds_of(LINEAR, "rad") and {float(found.group(2))} == bounds_of(AMM, "rad")


def test_interfaces_page_claims_no_other_amm_accuracy():
    """The per-step tolerance (1e-8) is the integrator's setting, not the result's accuracy."""
    text = (DOCS / "interfaces.md").read_text()
    assert not re.search(r"accurate to 1e-8", text)


def test_the_summary_table_quotes_the_sections_runs():
    """Each cell of the per-step summary is the figure of the section whose run it quotes."""
    text = (DOCS / "benchmarks.md").read_text()
    # Native FMUs: model (the AMM at its default tolerance), C host doStep, ..., fmpy, pythonfmu in the C host, ratio
    native_run = {row[0].split()[0]: row for row in table_rows(text, r"flexlink_\w+(?: \(tolerance 1e-8\))?")}
    linear_run = {row[0].strip("`"): row for row in table_rows(text, r"`flexlink_(?:slfm|tlfm_decoupled)`")}
    amm_raw = table_rows(text, r"AMM FMU, raw fmi2DoStep")[0][1]
    summary = {row[0].strip("`").split("`")[0]: row[1:] for row in table_rows(text, r"`flexlink_\w+`(?: \(pythonfmu\))?")
               if len(row) == 4}
    assert set(native_run) == set(MODELS) and set(summary) == set(MODELS) | {f"{m}_native" for m in MODELS}
    for model in MODELS:
        raw, through_simulate, c_host = summary[f"{model}_native"]
        assert (raw, through_simulate, c_host) == (native_run[model][3], "-", native_run[model][1])
        raw, through_simulate, c_host = summary[model]
        assert c_host.split(" (")[0] == native_run[model][4]
        if model in linear_run:
            assert (raw, through_simulate) == (linear_run[model][1], linear_run[model][4])
        else:
            assert (raw, through_simulate) == (amm_raw, "-")
    ratio = re.search(r"AMM <= 5 us, (\d+) times faster", text).group(1)
    assert native_run["flexlink_tlfm_amm"][-1] == f"{ratio}x"


def test_the_amm_page_quotes_the_native_run_for_the_untruncated_model():
    native_run = {row[0]: row for row in table_rows((DOCS / "benchmarks.md").read_text(), r"flexlink_tlfm_amm[^|]*")}
    truncated, untruncated = native_run["flexlink_tlfm_amm (tolerance 1e-8)"], native_run["flexlink_tlfm_amm, `inertia_model = 1`"]
    quoted = page("docs/amm.md")
    assert (f"native FMU {truncated[1]} -> {untruncated[1]} per doStep in the C host, pythonfmu FMU "
            f"{truncated[4]} -> {untruncated[4]} in the same host") in quoted


def figures(text: str) -> set[str]:
    """Every decimal figure with its sign and unit: "+8.9 %", "1.33x", "234.8 s", "0.66 GiB"."""
    plain = " ".join(text.replace("*", "").split())
    return set(re.findall(r"(?<![\d.])[+-]?\d+\.\d+(?!\d)(?: %|x| s| GiB)?", plain))


def test_the_sweep_figures_of_the_benchmarks_page_are_the_sweep_pages():
    """Each figure the benchmarks page quotes of the sweeps is on the sweep page, the record it
    quotes, with its sign and unit."""
    section = next(s for s in (DOCS / "benchmarks.md").read_text().split("\n## ") if s.startswith("Parameter sweeps"))
    quoted = figures(section)
    assert len(quoted) > 10 and not quoted - figures((DOCS / "sweeps.md").read_text())


def test_the_readme_rounds_the_latest_make_validate_times():
    rows = {row[0]: row[1] for row in table_rows((DOCS / "benchmarks.md").read_text(),
                                                 r"(?:first|second) `make validate`[^|]*")}
    first, second = (math.floor(float(rows[run].removesuffix(" s")) + 0.5) for run in
                     ("first `make validate` in a fresh clone", "second `make validate`, nothing changed"))
    readme = page("README.md")
    assert f"({first} s measured)" in readme and f"unchanged: {second} s on the same machine" in readme


# --- the snippets of README.md and docs/interfaces.md, run as written ---------------------

SNIPPET_PAGES = ("README.md", "docs/interfaces.md", "docs/closed_loop.md", "docs/ssp.md", "docs/closed_loop_sweeps.md")
# Lines the suite does not run as written, each with what runs it instead (each must still
# be in a page, so this list cannot go stale).
NOT_RUN_AS_WRITTEN = {
    "make validate": "= flexlink build --out dist, then flexlink validate --dist dist (below)",
    "make test": "the suite itself",
    "make test-fast": "the suite itself, without the slow tests",
    "xdg-open report/index.html": "opens a browser",
    "python -m pip install .": "test_wheel.py installs a wheel of the checkout into a fresh venv",
    "flexlink build --out dist": "test_wheel.py (one FMU of each kind); the session's FMUs come from the same builders",
    "flexlink validate --dist dist": "test_harness_run.py's full run: validate --dist over every FMU of the session",
}


def code_blocks(page: str) -> list[tuple[str, str]]:
    """(language, text) of every fenced block of a page."""
    return re.findall(r"^```(\w*)\n(.*?)^```", (CHECKOUT / page).read_text(), re.S | re.M)


def command(line: str) -> str:
    return line.split("  #", 1)[0].strip()


def make_checkout_like(folder: Path, fmus: dict[str, dict[str, Path]], packages: list[Path] | None = None) -> Path:
    """A folder like a checkout after `make validate`: .venv, examples/, and dist/ of the
    session's FMUs with the SSP packages made from them (built here, or linked from
    `packages` built so for another folder of the same FMUs)."""
    folder.mkdir(parents=True)
    (folder / ".venv").symlink_to(Path(sys.prefix))
    (folder / "examples").symlink_to(CHECKOUT / "examples")
    for variant, built in fmus.items():
        (folder / "dist" / variant).mkdir(parents=True)
        for fmu in built.values():
            (folder / "dist" / variant / fmu.name).symlink_to(fmu)
    if packages is None:
        for case in ssp_cases():
            build_case_ssp(case, folder / "dist")
    else:
        (folder / "dist" / "ssp").mkdir()
        for package in packages:
            (folder / "dist" / "ssp" / package.name).symlink_to(package)
    return folder


def run_in(folder: Path, script: str, shell: bool) -> subprocess.CompletedProcess:
    """A snippet in `folder`, in a shell whose venv is active (the README's second block
    assumes one); .venv/bin/ paths work as well."""
    env = os.environ | {"PATH": f"{folder / '.venv' / 'bin'}:{os.environ['PATH']}", "VIRTUAL_ENV": str(folder / ".venv")}
    command_line = ["bash", "-euo", "pipefail", "-c", script] if shell else [".venv/bin/python", "snippet.py"]
    if not shell:
        (folder / "snippet.py").write_text(script)
    return subprocess.run(command_line, cwd=folder, env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def snippets_run(tmp_path_factory, python_fmus, native_fmus, fmi3_fmus, controller_fmus):
    """run(page) -> the checkout-like folder its snippets ran in, in order, each asserted to
    exit 0; each page once per module, in a folder of its own (the tests below read what a
    page's commands wrote)."""
    fmus = {"python": python_fmus, "native": native_fmus | controller_fmus, "fmi3": fmi3_fmus}
    folders = {}
    packages = []  # the SSP packages, built into the first page's folder and linked into the others'

    def run(page: str) -> Path:
        if page not in folders:
            folder = make_checkout_like(tmp_path_factory.mktemp("page") / "checkout", fmus, packages or None)
            packages[:] = packages or sorted((folder / "dist" / "ssp").glob("*.ssp"))
            assert len(packages) == len(list(ssp_cases()))
            blocks = [(language, text) for language, text in code_blocks(page) if language in ("sh", "python")]
            assert blocks
            for language, text in blocks:
                if language == "sh":
                    text = "\n".join(line for line in text.splitlines() if command(line) not in NOT_RUN_AS_WRITTEN)
                result = run_in(folder, text, shell=language == "sh")
                assert result.returncode == 0, (page, text, result.stdout[-2000:], result.stderr[-3000:])
            folders[page] = folder
        return folders[page]
    return run


@pytest.mark.parametrize("page", SNIPPET_PAGES)
@pytest.mark.slow  # runs the pages' examples: validations and sweeps
def test_every_snippet_runs_as_written(page, snippets_run):
    snippets_run(page)


STUDY_PAGE = "docs/closed_loop_sweeps.md"


@pytest.mark.slow  # runs the page's examples: a closed-loop sweep
def test_the_example_studys_answer_is_the_one_the_docs_give(snippets_run):
    """docs/closed_loop_sweeps.md quotes the answer of the study its command runs: it must be
    what that command gives."""
    import pandas
    from types import SimpleNamespace
    from flexlink.sweep.loop_report import answer_lines
    from flexlink.sweep.spec import load_spec
    folder = snippets_run(STUDY_PAGE)
    command_line = next(line for language, text in code_blocks(STUDY_PAGE) if language == "sh"
                        for line in text.splitlines() if line.startswith("flexlink sweep "))
    spec_file, out = re.fullmatch(r"flexlink sweep (\S+) --out (\S+)", command(command_line)).groups()
    table = pandas.read_parquet(folder / out / "samples.parquet")
    assert (table["status"] == "ok").all(), table["error"].tolist()
    page = (CHECKOUT / STUDY_PAGE).read_text()
    block = page[page.index("<!-- study-answer"):page.index("<!-- end study-answer -->")]
    quoted = [line[2:] for line in block.splitlines() if line.startswith("- ")]
    assert quoted == answer_lines(SimpleNamespace(spec=load_spec(CHECKOUT / spec_file), table=table))
    rows_quoted = page[page.index("<!-- study-table"):page.index("<!-- end study-table -->")]
    columns = ("theta1.overshoot", "theta2.overshoot", "theta1.peak_deflection", "theta2.peak_deflection",
               "theta1.peak_effort")
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in rows_quoted.splitlines()
            if line.startswith("| tlfm_amm")]
    assert len(rows) == 6
    for system, payload, *values in rows:
        run = table[(table["system"] == system) & np.isclose(table["plant.payload_mass"], float(payload))]
        assert len(run) == 1, (system, payload)
        for column, value in zip(columns, values):
            assert float(value) == pytest.approx(float(run[column].iloc[0]), rel=5e-3), (system, payload, column)


def test_every_line_not_run_as_written_is_in_a_page():
    lines = {command(line) for page in SNIPPET_PAGES for language, text in code_blocks(page) if language == "sh"
             for line in text.splitlines()}
    assert set(NOT_RUN_AS_WRITTEN) <= lines


def test_readme_says_how_to_run_its_python_block():
    text = (CHECKOUT / "README.md").read_text()
    assert "run `.venv/bin/python sine.py`" in text and "source .venv/bin/activate" in text
