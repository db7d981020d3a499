"""The `flexlink` command's own options and its errors: one line (plus a compiler's own
messages), exit 2, no traceback, nothing written."""
from __future__ import annotations

import shutil
from importlib.metadata import version

import pytest
from harness_support import copy_case, run_cli

import flexlink.build.native
from flexlink.ssp import ssp_cases
from flexlink.catalog import CONTROLLERS, MODELS


def test_version_is_the_installed_distributions(capsys):
    with pytest.raises(SystemExit) as exit_:
        run_cli(capsys, "--version")
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"flexlink-fmu {version('flexlink-fmu')}\n"


def test_unknown_model_lists_the_valid_names(tmp_path, capsys):
    code, out, err = run_cli(capsys, "build", "--model", "bogus", "--out", tmp_path / "dist")
    native = [*MODELS, *CONTROLLERS]  # the controllers have no pythonfmu variant
    names = [*MODELS, *(f"{m}_native" for m in native), *(f"fmi3/{m}_native" for m in native)]
    names += [f"ssp/{case.name}" for case in ssp_cases()]  # the closed-loop cases' SSP packages, last
    assert code == 2 and err == f"error: unknown model 'bogus'; valid: {', '.join(names)}\n"
    assert "Traceback" not in out + err and not (tmp_path / "dist").exists()


@pytest.mark.slow  # compiles for every target
def test_a_failing_compiler_shows_its_messages(tmp_path, capsys, monkeypatch):
    models = tmp_path / "models"
    shutil.copytree(flexlink.build.native.MODELS_DIR, models)
    source = models / "slfm.c"
    source.write_text(source.read_text() + "\nint broken(void) { return undeclared_name; }\n")
    monkeypatch.setattr(flexlink.build.native, "MODELS_DIR", models)
    code, _, err = run_cli(capsys, "build", "--model", "flexlink_slfm_native", "--out", tmp_path / "dist")
    assert code == 2 and err.startswith("error: compiling flexlink_slfm_native.")
    assert "slfm.c" in err and "undeclared_name" in err and "Traceback" not in err
    assert not (tmp_path / "dist" / "native" / "flexlink_slfm_native.fmu").exists()


@pytest.mark.slow  # a validation run
def test_validate_runs_the_cases_of_another_harness_folder(native_fmus, tmp_path, capsys):
    cases = tmp_path / "my_cases"
    copy_case("slfm_pulse", cases).rename(cases / "my_slfm_case")
    code, out, _ = run_cli(capsys, "validate", "--harness", cases, "--fmu", native_fmus["flexlink_slfm"],
                           "--report", tmp_path / "report")
    assert code == 0
    assert "my_slfm_case[flexlink_slfm_native]" in out and "1 passed, 0 failed" in out


def test_validate_of_an_empty_harness_folder_is_refused(native_fmus, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    code, _, err = run_cli(capsys, "validate", "--harness", tmp_path / "empty", "--fmu", native_fmus["flexlink_slfm"],
                           "--report", tmp_path / "report")
    assert code == 2 and err.startswith(f"error: {tmp_path / 'empty'}") and "scenario.toml" in err
