"""A second validation into the same report folder keeps each plot that would be drawn the
same (harness/figure_cache.py), draws anew what changed, and leaves no earlier plot or result
beside a case that produced none; a run into another report folder copies the files of the
figure store."""
from __future__ import annotations

import os

import pytest

from flexlink.harness.figure_cache import KEPT_VERSIONS, STORE_VARIABLE, key_file
from harness_support import HARNESS, copy_case, run_cli

PULSE = HARNESS / "slfm_pulse"


@pytest.fixture
def validate(native_fmus, tmp_path, capsys):
    """validate(*options) -> (exit code, the case's report folder) of the native SLFM on a
    scenario (default: the committed SLFM pulse) into one report folder."""
    report = tmp_path / "report"

    def run(*options, scenario=PULSE):
        code, _, _ = run_cli(capsys, "validate", "--fmu", native_fmus["flexlink_slfm"], "--scenario", scenario,
                             "--report", report, *options)
        (folder,) = [f for f in report.iterdir() if f.is_dir()]
        return code, folder

    return run


def stamp(path):
    status = path.stat()
    return status.st_ino, status.st_mtime_ns, path.read_bytes()


@pytest.mark.slow  # validation runs
def test_a_rerun_keeps_an_unchanged_plot_draws_a_changed_one_and_drops_a_lost_result(validate, tmp_path):
    """Five runs of one case into one report folder, each starting from what the one before
    left: the same case again keeps its plot (not rewritten); other bound lines (the
    engineering profile) draw it anew, and so does a changed scenario (a new title); a run
    killed before it can simulate leaves no plot or result of the runs before it."""
    code, folder = validate()
    first = stamp(folder / "plot.png")
    assert (folder / "result.csv").is_file()
    code_again, folder = validate()
    assert code == code_again == 0
    assert stamp(folder / "plot.png") == first  # not rewritten
    index = (folder.parent / "index.html").read_text()
    assert f'<img src="{folder.name}/plot.png"' in index

    strict = first[2]
    _, folder = validate("--profile", "engineering")  # other bound lines in the error panels
    engineering = (folder / "plot.png").read_bytes()
    assert engineering != strict
    case = copy_case("slfm_pulse", tmp_path / "cases")
    scenario = case / "scenario.toml"
    scenario.write_text(scenario.read_text().replace("SLFM pulse:", "SLFM pulse, retitled:"))
    _, folder = validate("--profile", "engineering", scenario=case)
    assert (folder / "plot.png").read_bytes() not in (strict, engineering)
    assert (folder / "plot.png").is_file() and (folder / "result.csv").is_file()

    code, folder = validate("--timeout", "0.001")  # killed before it can simulate
    assert code == 1
    assert not any(path.exists() for name in ("plot.png", "result.csv") for path in (folder / name, key_file(folder / name)))
    assert "plot.png" not in (folder.parent / "index.html").read_text()


@pytest.mark.slow  # validation runs
def test_another_report_folder_copies_the_stores_files(native_fmus, tmp_path, capsys, monkeypatch):
    """The stored plot is replaced by a marker: a run into a new folder shows the marker
    (copied, not drawn), and so does one of a copy of the case in another folder; a changed
    scenario draws its own; a new code version drops the
    files of the versions begun longest ago."""
    store = tmp_path / "store"
    older = [f"{n:016x}" for n in range(KEPT_VERSIONS)]  # other versions' folders, oldest first
    for age, version in enumerate(reversed(older)):
        (store / version / "some-key").mkdir(parents=True)
        os.utime(store / version, (1e9 - age, 1e9 - age))
    monkeypatch.setenv(STORE_VARIABLE, str(store))

    def validate(report, scenario=PULSE):
        code, _, _ = run_cli(capsys, "validate", "--fmu", native_fmus["flexlink_slfm"], "--scenario", scenario,
                             "--report", tmp_path / report)
        assert code == 0
        (folder,) = [f for f in (tmp_path / report).iterdir() if f.is_dir()]
        return folder

    first = validate("first")
    (stored,) = store.glob("*/*/plot.png")
    assert sorted(p.name for p in store.iterdir()) == sorted(older[1:] + [stored.parents[1].name])
    assert stored.read_bytes() == (first / "plot.png").read_bytes()
    stored.write_bytes(b"marker")
    assert (validate("second") / "plot.png").read_bytes() == b"marker"
    assert (validate("second") / "result.csv").read_bytes() == (first / "result.csv").read_bytes()
    # an unchanged copy of the case in another folder: where a case lies is not in its plot
    assert (validate("copied", scenario=copy_case("slfm_pulse", tmp_path / "elsewhere")) / "plot.png").read_bytes() \
        == b"marker"
    case = copy_case("slfm_pulse", tmp_path / "cases")
    scenario = case / "scenario.toml"
    scenario.write_text(scenario.read_text().replace("SLFM pulse:", "SLFM pulse, retitled:"))
    retitled = validate("third", scenario=case) / "plot.png"
    assert retitled.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and len(list(store.glob("*/*/plot.png"))) == 2
