"""The committed reference data pass for every FMU, and the reports a run leaves behind."""
from __future__ import annotations

import hashlib
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from flexlink.inputs.csvio import read_csv
from flexlink.harness import cases as pairing
from flexlink.harness.reference import continuous_model
from flexlink.harness.scenario import find_scenarios, load_scenario
from flexlink.inputs.signals import input_table, sampled_inputs
from doc_support import page
from harness_support import HARNESS, assert_same_reference_csv, copy_case, run_cli

EVERY_SCENARIO = [load_scenario(p) for p in find_scenarios(HARNESS)]
SCENARIOS = [s for s in EVERY_SCENARIO if s.loop is None]   # open loop
CLOSED_LOOP = [s for s in EVERY_SCENARIO if s.loop is not None]


def tree_digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def variants(python_fmus, native_fmus, fmi3_fmus):
    """dist folder -> (FMUs by model, FMI version, interfaces the harness runs)."""
    return {"python": (python_fmus, "2.0", ("CS",)), "native": (native_fmus, "2.0", ("CS", "ME")),
            "fmi3": (fmi3_fmus, "3.0", ("CS", "ME"))}


def linked_dist(dist: Path, fmus: dict[str, dict[str, Path]]) -> Path:
    """A dist/ of links to the session's FMUs: dist/<variant>/<file>.fmu."""
    for variant, built in fmus.items():
        (dist / variant).mkdir(parents=True)
        for path in built.values():
            (dist / variant / path.name).symlink_to(path)
    return dist


@pytest.fixture(scope="module")
def full_run(variants, tmp_path_factory):
    """One validation of every FMU variant (pythonfmu, native FMI 2.0 and 3.0) on every
    scenario, from a dist-like folder: every case runs and is checked; a plot whose data and
    drawing code are bit for bit those of an earlier session comes from the session's figure
    store (harness/figure_cache.py, tests/conftest.py)."""
    root = tmp_path_factory.mktemp("validate")
    dist = linked_dist(root / "dist", {variant: fmus for variant, (fmus, _, _) in variants.items()})
    before = tree_digest(HARNESS), tree_digest(dist)
    from flexlink.cli import main
    code = main(["validate", "--dist", str(dist), "--report", str(root / "report"), "--junit", str(root / "junit.xml")])
    return dict(code=code, root=root, dist=dist, before=before)


def expected_cases(variants):
    """(scenario, folder, FMU, FMI version, interface): the native FMUs run as co-simulation
    and Model Exchange."""
    return {(s.name, folder, fmus[m].stem, version, interface) for s in SCENARIOS for m in s.models
            for folder, (fmus, version, interfaces) in variants.items() if m in fmus for interface in interfaces}


def test_the_pages_count_the_cases_make_validate_runs(variants, controller_fmus, tmp_path):
    """The case counts the README and the benchmarks quote are those the harness pairs from a
    dist/ like make validate's: the open-loop cases are every scenario on every variant and
    interface (expected_cases), the closed-loop ones every closed-loop scenario on both
    plant variants."""
    dist = linked_dist(tmp_path / "dist", {"python": variants["python"][0], "fmi3": variants["fmi3"][0],
                                           "native": variants["native"][0] | controller_fmus})
    fmus = pairing.dist_fmus(dist)
    cases = pairing.pair(fmus, EVERY_SCENARIO, explicit=False, foreign=False,
                         controllers=pairing.controller_fmus(fmus))
    closed = [c for c in cases if c.scenario.loop is not None]
    open_fmi2_cs = [c for c in cases if c.scenario.loop is None and c.fmu.fmi_version == "2.0"
                    and c.fmu.interface == "CoSimulation"]
    assert len(cases) - len(closed) == len(expected_cases(variants))
    assert len(closed) == 2 * len(CLOSED_LOOP)
    readme, benchmarks = page("README.md"), page("docs/benchmarks.md")
    counts = f"{len(cases)} cases, {len(cases) - len(closed)} open-loop and {len(closed)} closed-loop"
    assert f"runs the {counts} (one line each)" in readme
    assert f"runs the {len(cases)} cases ({len(cases) - len(closed)} open-loop, {len(closed)} closed-loop)" in benchmarks
    assert f"runs and checks the {len(cases)} cases again" in benchmarks
    assert f"co-simulation case ({len(open_fmi2_cs)} of the {len(cases)})" in benchmarks
    assert f"(`harness/loop_master.py`, {len(closed)} cases)" in benchmarks


@pytest.mark.slow  # a full validation run
def test_committed_reference_passes_for_every_fmu(full_run):
    assert full_run["code"] == 0


@pytest.mark.slow  # a full validation run
def test_every_scenario_ran_on_every_variant(full_run, variants):
    index = (full_run["root"] / "report" / "index.html").read_text()
    ran = set(re.findall(r'<h2 id="[^"]+" class="pass">(\w+)\[(\w+)/(\w+) FMI (2\.0|3\.0) (CS|ME)\]: PASS</h2>', index))
    assert ran == expected_cases(variants)


@pytest.mark.slow  # a full validation run
def test_matrix_has_a_cell_for_every_case(full_run, variants):
    """One column per variant and interface, so a native FMU's co-simulation and Model
    Exchange cases each keep their cell; every cell of a scenario's models links its case."""
    index = (full_run["root"] / "report" / "index.html").read_text()
    matrix = index[index.index("<th>case \\ variant</th>"):index.index("</table>")]
    columns = re.findall(r"<th>([^<]+)</th>", matrix.split("</tr>", 1)[0])
    assert columns == ["case \\ variant", "fmi3 FMI 3.0 CS", "fmi3 FMI 3.0 ME", "native FMI 2.0 CS",
                       "native FMI 2.0 ME", "python FMI 2.0 CS"]
    linked = re.findall(r'<td><a class="pass" href="#([^"]+)">PASS</a>', matrix)
    assert len(linked) == len(set(linked)) == len(expected_cases(variants))


@pytest.mark.slow  # a full validation run
def test_junit_has_one_testcase_per_scenario_fmu_and_output(full_run, variants):
    suites = ET.parse(full_run["root"] / "junit.xml").getroot()
    cases = suites.findall("./testsuite/testcase")
    # the native FMUs run twice, as co-simulation and as Model Exchange
    expected = sum(len(s.tolerances) * len(interfaces) for s in SCENARIOS for m in s.models
                   for fmus, _, interfaces in variants.values() if m in fmus)
    assert len(cases) == expected
    assert not suites.findall(".//failure") and not suites.findall(".//error")
    assert {c.get("name") for c in cases} == {n for s in SCENARIOS for n in s.tolerances}


@pytest.mark.slow  # a full validation run
def test_html_references_existing_plots_and_files(full_run):
    report = full_run["root"] / "report"
    index = (report / "index.html").read_text()
    images = re.findall(r'<img src="([^"]+)"', index)
    links = re.findall(r'<a href="([^"#][^"]*)"', index)
    assert len(images) == len(list(report.glob("*/plot.png"))) > 0
    for link in images + links:
        assert not link.startswith("/") and "://" not in link  # viewable without a server
        assert (report / link).is_file(), link
    assert all(link.endswith(".png") for link in images)


@pytest.mark.slow  # a full validation run
def test_result_csv_holds_the_simulated_outputs(full_run):
    report = full_run["root"] / "report"
    for scenario in SCENARIOS:
        for folder in report.glob(f"{scenario.name}__*"):
            result = read_csv(folder / "result.csv", required=list(scenario.tolerances))
            assert len(result) == scenario.grid.count + 1


@pytest.mark.slow  # a full validation run
def test_a_run_writes_nothing_into_harness_or_dist(full_run):
    assert (tree_digest(HARNESS), tree_digest(full_run["dist"])) == full_run["before"]


@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda s: s.name)
def test_fmpy_sampling_gives_the_intended_piecewise_constant_input(scenario):
    """The convention: the value after an edge holds from that communication point on. fmpy
    interpolates linearly between two equal table values, which can be 1 ulp off (0.42 comes
    back as 0.41999999999999993); the reference uses fmpy's values, so both see the same bits."""
    for model in scenario.models:
        signals = scenario.inputs_of(model)
        u = sampled_inputs(input_table(signals, scenario.grid), scenario.grid)
        intended = np.array([[s.value_at_index(k) for s in signals] for k in range(scenario.grid.count)])
        np.testing.assert_allclose(u, intended, rtol=4 * np.finfo(float).eps, atol=0)


def test_pulse_and_square_edges_fall_where_the_issue_says():
    by_name = {s.name: s for s in SCENARIOS}
    pulse = by_name["slfm_pulse"].inputs["V_m"]
    assert [pulse.value_at_index(k) for k in (0, 499, 500, 2999)] == [1.0, 1.0, 0.0, 0.0]
    square = by_name["slfm_square"].inputs["V_m"]
    assert [square.value_at_index(k) for k in (0, 499, 500, 999, 1000, 4999)] == [1, 1, -1, -1, 1, -1]


@pytest.mark.parametrize("scenario", [s for s in SCENARIOS if s.models[0] in
                                      ("flexlink_slfm", "flexlink_tlfm_decoupled")], ids=lambda s: s.name)
def test_linear_reference_agrees_with_the_exact_solution(scenario):
    """The committed reference is within 1e-9 of the exact solution of x' = Ax + Bu (scipy's
    expm, not the FMU's), far inside the 1e-8 rad / 1e-7 rad/s bounds."""
    model = scenario.models[0]
    continuous = continuous_model(model, scenario.start_values)
    a = continuous.jacobian(0.0, None, None)
    grid = scenario.grid
    u = sampled_inputs(input_table(scenario.inputs_of(model), grid), grid)
    b = (np.array([continuous.rhs(0.0, np.zeros(len(a)), e) for e in np.eye(u.shape[1])]).T)
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a, b
    transition = expm(augmented * grid.step)
    x = continuous.initial_state.copy()
    exact = [x]
    for k in range(grid.count):
        x = transition[:n, :n] @ x + transition[:n, n:] @ u[k]
        exact.append(x)
    committed = read_csv(scenario.folder / f"{model}_ref.csv")
    for j, name in enumerate(continuous.output_names):
        assert np.max(np.abs(committed[name] - np.array(exact)[:, j])) < 1e-9, name


def test_reference_without_update_leaves_harness_alone(tmp_path, capsys):
    before = tree_digest(HARNESS)
    code, out, _ = run_cli(capsys, "reference", "--scenario", HARNESS / "slfm_pulse", "--out", tmp_path)
    assert code == 0 and tree_digest(HARNESS) == before
    assert_same_reference_csv(tmp_path / "slfm_pulse" / "flexlink_slfm_ref.csv",
                              HARNESS / "slfm_pulse" / "flexlink_slfm_ref.csv")
    printed = re.search(r"max difference from the committed reference (\S+)", out)
    assert printed and float(printed.group(1)) <= 1e-12, out


def test_reference_refuses_to_write_into_harness_without_update(capsys):
    code, _, err = run_cli(capsys, "reference", "--scenario", HARNESS / "slfm_pulse",
                           "--out", HARNESS / "slfm_pulse")
    assert code == 2 and "--update-reference" in err


def test_update_reference_rewrites_the_case_folder(tmp_path, capsys):
    case = copy_case("slfm_pulse", tmp_path)
    (case / "flexlink_slfm_ref.csv").write_text('"time","theta"\n0.0,0.0\n')
    code, _, _ = run_cli(capsys, "reference", "--update-reference", "--scenario", case)
    assert code == 0
    assert_same_reference_csv(case / "flexlink_slfm_ref.csv", HARNESS / "slfm_pulse" / "flexlink_slfm_ref.csv")
    # The README holds no computed number (its tolerances are settings), so its text is exact.
    assert (case / "README.md").read_text() == (HARNESS / "slfm_pulse" / "README.md").read_text()


class FakeTerminal:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, text):
        self.text += text

    def flush(self):
        pass


def test_progress_bar_draws_on_a_terminal_only():
    from types import SimpleNamespace
    from flexlink.harness.progress import Progress
    result = SimpleNamespace(case=SimpleNamespace(id="slfm_pulse[x]"), status="pass")
    terminal, log = FakeTerminal(True), FakeTerminal(False)
    for stream in (terminal, log):
        progress = Progress(2, stream)
        progress(result)
        progress(result)
    assert "1/2 slfm_pulse[x] pass" in terminal.text and terminal.text.endswith("\n")
    assert "[" + "#" * Progress.WIDTH + "] 2/2" in terminal.text
    assert log.text == ""


@pytest.mark.slow  # regenerates the AMM reference
def test_amm_reference_matches_the_current_model():
    """Regenerated from the AMM's current rhs, the committed reference moves by rounding only
    (measured 8e-9 after rewrites of the rhs), far inside the 1e-6 rad bound. A change of the
    physics would show here first: then run `flexlink reference --update-reference`."""
    from flexlink.harness.reference import reference_result
    scenario = next(s for s in SCENARIOS if s.name == "tlfm_amm_pulse")
    _, fresh = reference_result(scenario, "flexlink_tlfm_amm")
    committed = read_csv(scenario.folder / "flexlink_tlfm_amm_ref.csv")
    for name in committed.dtype.names:
        assert np.max(np.abs(fresh[name] - committed[name])) < 1e-7, name


@pytest.mark.slow  # a validation run
def test_own_fmu_without_scenario_runs_every_case_of_its_model(python_fmus, tmp_path, capsys):
    """`flexlink validate --fmu PATH` alone, as the README shows it: the cases of the FMU's
    model run and the other models' cases are not forced on it."""
    import shutil
    own = shutil.copy(python_fmus["flexlink_slfm"], tmp_path / "MySLFM.fmu")
    # no controller FMUs (a dist/ of the checkout would add the closed-loop cases)
    code, out, err = run_cli(capsys, "validate", "--fmu", own, "--report", tmp_path / "report",
                             "--dist", tmp_path / "no-dist")
    assert code == 0, out + err
    ran = {line.split()[0] for line in out.splitlines() if "[MySLFM]" in line}
    assert ran == {f"{s.name}[MySLFM]" for s in SCENARIOS if "flexlink_slfm" in s.models}
