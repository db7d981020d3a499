"""The closed-loop cases through the harness: each plant variant (pythonfmu and native) under
its controller FMU, stepped by the harness's master, against the committed reference; the
report's closed-loop metrics for the run and the reference."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from flexlink.catalog import CONTROLLERS
from flexlink.harness.scenario import find_scenarios, load_scenario
from harness_support import HARNESS, run_cli

CLOSED_LOOP = [s for s in (load_scenario(p) for p in find_scenarios(HARNESS)) if s.loop is not None]
RUNNABLE = [s for s in CLOSED_LOOP if s.loop.controller in CONTROLLERS]


@pytest.fixture(scope="module")
def loop_dist(tmp_path_factory, python_fmus, native_fmus, controller_fmus) -> Path:
    """A dist/ of the plants (pythonfmu and native) and the controllers."""
    dist = tmp_path_factory.mktemp("loop") / "dist"
    for variant, fmus in (("python", python_fmus), ("native", {**native_fmus, **controller_fmus})):
        (dist / variant).mkdir(parents=True)
        for fmu in fmus.values():
            (dist / variant / fmu.name).symlink_to(fmu)
    return dist


@pytest.fixture(scope="module")
def loop_run(loop_dist, tmp_path_factory):
    """One validation of every closed-loop case whose controller is built."""
    from flexlink.cli import main
    import contextlib
    import io
    report = tmp_path_factory.mktemp("loop-report") / "report"
    arguments = ["validate", "--dist", str(loop_dist), "--report", str(report)]
    for scenario in RUNNABLE:
        arguments += ["--scenario", str(scenario.folder)]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(arguments)
    return code, out.getvalue(), report


def test_every_closed_loop_case_names_a_known_controller():
    assert {s.name for s in CLOSED_LOOP} >= {"slfm_lqr_step", "tlfm_lqr_move"}
    assert RUNNABLE


@pytest.mark.slow  # a validation run of every closed-loop case
def test_closed_loop_cases_pass_on_both_plant_variants(loop_run):
    code, out, _ = loop_run
    assert code == 0, out
    for scenario in RUNNABLE:
        plant = scenario.loop.plant
        for label in (f"native/{plant}_native FMI 2.0 CS", f"python/{plant} FMI 2.0 CS"):
            assert re.search(rf"{scenario.name}\[{re.escape(label)}\]\s+PASS", out), (scenario.name, label)


def metric_rows(out: str) -> dict[tuple[str, str, str], list[str]]:
    """(case, joint, FMU|reference) -> the metric cells of the closed-loop table."""
    rows = {}
    for line in out.splitlines():
        cells = re.split(r"\s{2,}", line.strip())  # a case id holds single spaces
        if len(cells) == 10 and cells[2] in ("FMU", "reference") and "[" in cells[0]:
            rows[tuple(cells[:3])] = cells[3:]
    return rows


@pytest.mark.slow  # a validation run of every closed-loop case
def test_the_summary_gives_the_metrics_of_run_and_reference_alike(loop_run):
    """The FMUs agree with the reference to rounding, so every printed metric is the
    reference's to its printed digits (an error of rounding size may print other digits)."""
    _, out, _ = loop_run
    rows = metric_rows(out)
    runs = {key for key in rows if key[2] == "FMU"}
    assert len(runs) == sum(2 * (1 if s.loop.plant == "flexlink_slfm" else 2) for s in RUNNABLE)
    for case, joint, _ in runs:
        run, reference = (np.array(rows[case, joint, of], dtype=float) for of in ("FMU", "reference"))
        np.testing.assert_allclose(run, reference, rtol=2e-3, atol=1e-9, err_msg=f"{case} {joint}")


@pytest.mark.slow  # a validation run of every closed-loop case
def test_the_report_shows_metrics_and_set_point_plots(loop_run):
    _, _, report = loop_run
    index = (report / "index.html").read_text()
    assert index.count("<th>joint</th><th>run</th>") == 2 * len(RUNNABLE)
    assert "settling band 2% of the move" in index
    assert len(list(report.glob("*/plot.png"))) == 2 * len(RUNNABLE)


def test_a_closed_loop_case_without_its_controller_fmu_is_refused_when_named(tmp_path, capsys, python_fmus):
    dist = tmp_path / "dist" / "python"
    dist.mkdir(parents=True)
    (dist / "flexlink_slfm.fmu").symlink_to(python_fmus["flexlink_slfm"])
    code, _, err = run_cli(capsys, "validate", "--dist", dist.parent, "--scenario", HARNESS / "slfm_lqr_step",
                           "--report", tmp_path / "report")
    assert code == 2
    assert "[controller] model: no FMI 2.0 co-simulation FMU of flexlink_slfm_lqr found" in err


def page_rows(first_cell: str) -> list[list[str]]:
    text = (HARNESS.parent / "docs" / "closed_loop.md").read_text()
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in text.splitlines()
            if re.match(rf"\|\s*{first_cell}\s*\|", line)]


def test_the_page_lists_every_closed_loop_case():
    """docs/closed_loop.md's Cases table: every case with its plant, controller and stop."""
    cases = {row[0].strip("`"): row for row in page_rows(r"`\w+`") if len(row) == 5}
    assert set(cases) == {s.name for s in CLOSED_LOOP}
    for scenario in CLOSED_LOOP:
        row = cases[scenario.name]
        assert (row[1], row[2], row[4]) == (f"`{scenario.loop.plant}`", f"`{scenario.loop.controller}`",
                                            f"{scenario.grid.stop:g} s")


def test_the_measured_errors_on_the_page_are_inside_the_bounds():
    """The table of measured worst errors: angles, rates and the control output of every
    case, each below the smallest bound of its kind in the case."""
    from flexlink.catalog import MODELS
    from flexlink.closed_loop import law_of
    rows = [row for row in page_rows(r"`\w+`") if len(row) == 4 and row[1].endswith("rad")]
    assert {row[0].strip("`") for row in rows} == {s.name for s in CLOSED_LOOP}
    by_name = {s.name: s for s in CLOSED_LOOP}
    for row in rows:
        scenario = by_name[row[0].strip("`")]
        plant = MODELS[scenario.loop.plant].interface
        controls = {j.control for j in law_of(scenario.loop.controller).joints}
        kinds = {"angles": [n for n in scenario.tolerances if n in plant and plant[n].unit == "rad"],
                 "rates": [n for n in scenario.tolerances if n in plant and plant[n].unit == "rad/s"],
                 "control": [n for n in scenario.tolerances if n in controls]}
        for cell, names in zip(row[1:], kinds.values()):
            assert float(cell.split()[0]) < min(scenario.tolerances[n].max_abs for n in names), row


OFF_BY_ONE_PERCENT = [("slfm_lqr_step", "torque_constant", "theta_dot"), ("slfm_smc_step", "torque_constant", "V_m"),
                      ("tlfm_lqr_move", "shoulder_hub_acc_per_volt", "alpha1"),
                      ("tlfm_smc_move", "shoulder_hub_acc_per_volt", "surface1")]


@pytest.mark.slow  # a closed-loop validation run
def test_a_plant_one_percent_off_fails_the_engineering_bounds(loop_dist, tmp_path, capsys):
    """What the scenarios' engineering reasoning claims: the plant with one input
    coefficient 1 % off, under the same controller, against the committed reference, fails
    the engineering profile (measured, LQR: 5 times the bound on theta_dot for the SLFM's
    motor torque constant, 90 times on alpha1 for the shoulder's input gain; SMC: 10 times on
    V_m, and samples of surface1 outside the tube). The four changed cases in one harness
    folder, run by one validation; each case's verdicts are checked on their own."""
    from flexlink.catalog import MODELS
    import shutil
    harness = tmp_path / "harness"
    for case, parameter, _ in OFF_BY_ONE_PERCENT:
        folder = harness / case
        shutil.copytree(HARNESS / case, folder)
        scenario = load_scenario(folder / "scenario.toml")
        nominal = MODELS[scenario.loop.plant].interface[parameter].start
        with open(folder / "scenario.toml", "a") as handle:
            handle.write(f"\n[plant.parameters]\n{parameter} = {1.01 * nominal!r}\n")
    code, out, _ = run_cli(capsys, "validate", "--dist", loop_dist, "--harness", harness, "--profile", "engineering",
                           "--report", tmp_path / "report")
    assert code == 1
    for case, _, worst in OFF_BY_ONE_PERCENT:
        verdicts = [line for line in out.splitlines() if line.startswith(f"{case}[") and "engineering" in line]
        assert len(verdicts) == 2, (case, out)  # the pythonfmu and the native plant
        for line in verdicts:
            assert re.search(rf"FAIL\s+engineering\s+{worst}: (\d|inf)", line), line
