"""Each case runs in its own worker: an FMU that aborts the process or hangs fails only its
own case; an FMU whose binary will not load fails its case with fmpy's message and the FMU's
log; a missing file or one that is not a zip is refused (exit 2) before anything runs."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from harness_support import HARNESS, misbehaving_fmu, run_cli

PULSE = HARNESS / "slfm_pulse"


@pytest.fixture(scope="module")
def misbehaving(tmp_path_factory):
    folder = tmp_path_factory.mktemp("misbehaving")
    return {
        # the abort comes after the FMU has logged, so the log holds the last messages
        "abort": misbehaving_fmu(folder, "aborting_fmu", """\
            self.log(f"step at t = {current_time}")
            if current_time > 0.1:
                print("about to abort", flush=True)
                os.abort()"""),
        "hang": misbehaving_fmu(folder, "hanging_fmu", """\
            if current_time > 0.1:
                time.sleep(600)"""),
    }


# The hanging case is killed after this; the good case takes about 0.8 s of it on a quiet
# machine (its worker's start, 3000 pythonfmu steps, its plot), so six times that is left for load.
TIMEOUT = 5  # s


@pytest.mark.slow  # waits for a case's timeout
def test_aborting_and_hanging_fmus_fail_only_their_own_cases(python_fmus, misbehaving, tmp_path, capsys):
    junit = tmp_path / "junit.xml"
    code, out, _ = run_cli(capsys, "validate", "--fmu", misbehaving["abort"], "--fmu", python_fmus["flexlink_slfm"],
                           "--fmu", misbehaving["hang"], "--scenario", PULSE, "--timeout", TIMEOUT,
                           "--report", tmp_path / "report", "--junit", junit)
    assert code == 1
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("slfm_pulse[")}
    assert "PASS" in lines["slfm_pulse[flexlink_slfm]"]
    assert "ERROR" in lines["slfm_pulse[aborting_fmu]"]
    assert "ERROR" in lines["slfm_pulse[hanging_fmu]"]
    assert "killed by SIGABRT" in out and "about to abort" in out
    assert "timed out after" in out and f"(limit {TIMEOUT} s); worker killed" in out
    errors = ET.parse(junit).getroot().findall(".//error")
    assert len(errors) == 8  # four outputs each for the two broken FMUs
    assert "about to abort" in (tmp_path / "report" / "slfm_pulse__aborting_fmu" / "fmu.log").read_text()


def test_missing_fmu_is_named_and_refused(python_fmus, tmp_path, capsys):
    missing = tmp_path / "flexlink_slfm_nowhere.fmu"
    code, out, err = run_cli(capsys, "validate", "--fmu", missing, "--fmu", python_fmus["flexlink_slfm"],
                             "--scenario", PULSE, "--report", tmp_path / "report")
    assert code == 2 and err == f"error: --fmu {missing}: no such file\n"
    assert not (tmp_path / "report").exists()


def test_fmu_that_is_not_a_zip_is_named_and_refused(tmp_path, capsys):
    broken = tmp_path / "flexlink_slfm_broken.fmu"
    broken.write_bytes(b"this is not a zip file")
    code, out, err = run_cli(capsys, "validate", "--fmu", broken, "--scenario", PULSE, "--report", tmp_path / "report")
    assert code == 2 and err == f"error: --fmu {broken}: not an FMU (an FMU is a zip file)\n"


def test_fmu_whose_binary_fails_to_load_reports_the_log(python_fmus, tmp_path, capsys):
    """A zip whose shared library is garbage: fmpy's error and the traceback reach the report."""
    import zipfile
    bad = tmp_path / "flexlink_slfm.fmu"
    with zipfile.ZipFile(python_fmus["flexlink_slfm"]) as source, zipfile.ZipFile(bad, "w") as target:
        for name in source.namelist():
            data = b"garbage" if name.endswith(".so") else source.read(name)
            target.writestr(name, data)
    code, out, _ = run_cli(capsys, "validate", "--fmu", bad, "--scenario", PULSE, "--report", tmp_path / "report")
    assert code == 1 and "fmpy: Exception: Failed to load shared library" in out
    assert "Traceback" in (tmp_path / "report" / "slfm_pulse__flexlink_slfm" / "fmu.log").read_text()
