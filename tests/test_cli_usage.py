"""What the `flexlink` command tells a user who asks for help or gets an option wrong: every
subcommand describes itself, and a mistaken option is one line naming it, exit 2."""
from __future__ import annotations

import re

import pytest

from flexlink.cli import parser
from harness_support import HARNESS, run_cli

COMMANDS = ("build", "validate", "reference", "sweep", "crosscheck", "docs")


def help_of(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as exit_:
        run_cli(capsys, *argv, "--help")
    assert exit_.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", COMMANDS)
def test_every_subcommand_help_has_a_description(capsys, command):
    text = help_of(capsys, command)
    usage, _, rest = text.partition("\n\n")
    description = rest.split("\n\n")[0]
    assert usage.startswith(f"usage: flexlink {command}")
    assert not description.startswith(("positional arguments", "options")), text
    assert len(description.split()) >= 8


def test_build_help_names_every_fmu_the_build_takes(tmp_path, capsys):
    code, _, err = run_cli(capsys, "build", "--model", "bogus", "--out", tmp_path)
    valid = err.split("valid: ")[1].strip().split(", ")  # the builder's own list
    assert any(name.startswith("fmi3/") for name in valid)
    text = " ".join(help_of(capsys, "build").split())
    listed = re.search(r"build only this FMU \(repeatable\): (.*)", text).group(1).split(", ")
    assert sorted(listed) == sorted(valid)


def test_fmu_given_a_folder_says_what_it_holds(tmp_path, capsys):
    folder = tmp_path / "my_fmus"
    folder.mkdir()
    for name in ("a.fmu", "b.fmu", "notes.txt"):
        (folder / name).write_text("x")
    code, _, err = run_cli(capsys, "validate", "--fmu", folder, "--report", tmp_path / "report")
    assert code == 2
    assert err == (f"error: --fmu {folder}: is a folder (holding a.fmu, b.fmu, notes.txt); pass an .fmu "
                   "file, or --dist for a folder of built FMUs\n")


def test_workers_with_a_scheduler_is_refused(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "slfm_pulse"\n[fmu]\nmodel = "flexlink_slfm"\n'
                    "[parameters.link_stiffness]\nvalues = [0.7]\n")
    code, _, err = run_cli(capsys, "sweep", spec, "--out", tmp_path / "out", "--workers", "2",
                           "--scheduler", "tcp://127.0.0.1:1")
    assert code == 2 and err.startswith("error: --workers: sizes the local cluster only")
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


def test_docs_outside_a_checkout(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "docs")
    assert code == 2
    assert err.startswith("error: docs/models.md: not found") and "--page" in err
    (tmp_path / "page.md").write_text("no markers here\n")
    code, _, err = run_cli(capsys, "docs", "--page", "page.md")
    assert code == 2 and err.startswith("error: page.md: has no generated block")


def test_the_parser_is_the_documented_one():
    """The harness docs' command lines parse as written."""
    text = (HARNESS.parent / "docs" / "harness.md").read_text()
    block = text.split("```sh\n", 1)[1].split("```", 1)[0]
    for line in block.splitlines():
        command = line.split("#", 1)[0].split()
        assert command[0] == "flexlink"
        parser().parse_args(command[1:])
