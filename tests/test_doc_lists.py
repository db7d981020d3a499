"""The lists and counts the pages a user reads give, against what the code builds: the
models and controllers (the catalog), their identifiers, inputs and outputs (the
interfaces), the platforms (the toolchain and the native standards), the cross-check
folders, and the value references quoted in the text. Each test names the sentence or
table it reads, so a page that drifts from the code fails here."""
from __future__ import annotations

import re

from flexlink.build.native import STANDARDS, native_identifier
from flexlink.build.toolchain import TARGETS
from flexlink.catalog import CONTROLLERS, MODELS
from flexlink.closed_loop import STATE, law_of
from flexlink.harness.scenario import find_scenarios, load_scenario
from flexlink.paths import CHECKOUT
from flexlink.runtime.interface import TIME_VALUE_REFERENCE
from flexlink.ssp import ssp_cases
from doc_support import DOCS, NUMBER_WORDS, page, table_rows


def rows(name: str, first_cell: str, width: int) -> dict[str, list[str]]:
    """First cell (without backticks) -> the other cells of the first Markdown row it starts
    that has `width` cells."""
    found = {}
    for cells in table_rows((CHECKOUT / name).read_text(), rf"`?{first_cell}`?"):
        if len(cells) == width:
            found.setdefault(cells[0].strip("`"), cells[1:])
    return found


def names(cell: str) -> list[str]:
    return re.findall(r"`([\w-]+)`", cell)


def vr(interface, name: str) -> int:
    return interface[name].value_reference


def test_the_readme_lists_every_model_with_its_inputs_and_outputs():
    table = rows("README.md", r"flexlink_\w+", 4)
    assert set(table) == set(MODELS)
    assert f"{NUMBER_WORDS[len(MODELS)]} dynamic models" in page("README.md")
    for model, (_, inputs, outputs) in table.items():
        interface = MODELS[model].interface
        assert names(inputs) == [v.name for v in interface.inputs]
        assert names(outputs) and set(names(outputs)) <= {v.name for v in interface.outputs}


def test_the_controllers_page_lists_every_controller_with_its_plant_and_signals():
    table = rows("docs/controllers.md", r"flexlink_\w+_(?:lqr|smc)", 4)
    assert set(table) == set(CONTROLLERS)
    assert f"{NUMBER_WORDS[len(CONTROLLERS)]} controllers close a loop" in page("docs/controllers.md")
    measured = None
    for controller, (plant, inputs, outputs) in table.items():
        interface, law = CONTROLLERS[controller].interface, law_of(controller)
        assert names(plant) == [CONTROLLERS[controller].plant] == [law.plant]
        listed = names(inputs) or measured  # "the same", "the same 8": the row above's measurements
        assert inputs.startswith("`") or inputs in ("the same", f"the same {len(measured)}")
        assert listed == [v.name for v in interface.inputs]
        measured = listed
        assert names(outputs) == list(law.outputs) and set(law.outputs) == {v.name for v in interface.outputs}


def test_the_changelog_names_every_controller_and_its_value_reference_rules():
    changelog = page("CHANGELOG.md")
    listed = re.search(r"LQR state feedback \((.*?)\) and sliding-mode control with a boundary layer \((.*?)\)",
                       changelog)
    assert set(names(listed.group(1))) == {c for c in CONTROLLERS if law_of(c).kind == "lqr"}
    assert set(names(listed.group(2))) == {c for c in CONTROLLERS if law_of(c).kind == "smc"}
    assert ("the control outputs 1-2, the set-point outputs 5-6, the sliding variables 8-9, the measurements "
            "of joint i 10 i to 10 i + 3, the saturation limit 100, and joint i's parameters 100 i + 10 and up"
            ) in changelog
    for controller in CONTROLLERS:
        interface, law = CONTROLLERS[controller].interface, law_of(controller)
        for i, joint in enumerate(law.joints, start=1):
            assert vr(interface, joint.control) == i and vr(interface, joint.reference_output) == 4 + i
            if law.kind == "smc":
                assert vr(interface, joint.surface_output) == 7 + i
            assert [vr(interface, joint.measurement(w)) for w in STATE] == list(range(10 * i, 10 * i + 4))
        assert vr(interface, law.limit) == 100
        for parameter in interface.parameters:
            if parameter.name != law.limit:
                joint = int(parameter.value_reference) // 100
                assert 1 <= joint <= len(law.joints) and parameter.value_reference % 100 >= 10, parameter


def test_value_references_quoted_in_the_text_are_the_interfaces():
    amm = MODELS["flexlink_tlfm_amm"].interface
    assert (f"`alpha1_dot` and `alpha2_dot` (value references {vr(amm, 'alpha1_dot')} and "
            f"{vr(amm, 'alpha2_dot')})") in page("docs/controllers.md")
    assert f"`inertia_model` (value reference {vr(amm, 'inertia_model')})" in page("docs/amm.md")
    assert f"`time` (value reference {TIME_VALUE_REFERENCE})" in page("docs/interfaces.md")


def test_the_model_exchange_locals_are_listed_from_their_first_value_reference():
    text = page("docs/interfaces.md")
    first = int(re.search(r"new local variables, from value reference (\d+) on", text).group(1))
    listed = re.search(r"from value reference \d+ on: (.*?)\. Only the native FMUs have them", text).group(1)
    for model, label in (("flexlink_slfm", "SLFM"), ("flexlink_tlfm_decoupled", "decoupled"),
                         ("flexlink_tlfm_amm", "AMM")):
        derivatives = [v for v in MODELS[model].interface.model_exchange_variables()
                       if v.name.endswith("_ddot")]
        assert min(v.value_reference for v in derivatives) == first
        expected = [v.name for v in sorted(derivatives, key=lambda v: v.value_reference)]
        head, dots, tail = re.search(rf"([^;]*?) \({label}\)", listed).group(1).partition("...")
        if dots:  # "`theta1_ddot` ... `alpha2_ddot`": the first and the last ones
            assert expected[:len(names(head))] == names(head) and expected[-len(names(tail)):] == names(tail), label
        else:
            assert names(head) == expected, label


def test_the_native_identifiers_are_the_builders():
    identifiers = ", ".join(f"`{native_identifier(m)}`" for m in MODELS)
    assert f"model identifier ({identifiers})" in page("docs/native.md")
    assert f"without `.fmu` ({identifiers})" in page("docs/interfaces.md")


def test_the_platform_lists_are_the_toolchains():
    fmi3 = ", ".join(f"`{t}`" for t in TARGETS)
    assert f"FMI 3.0 platform tuple: {fmi3.rsplit(', ', 1)[0]} and {fmi3.rsplit(', ', 1)[1]}" in page("docs/interfaces.md")
    fmi2 = list(STANDARDS["2.0"].platforms)
    assert f"The FMI 2.0 FMUs carry `{fmi2[0]}`, `{fmi2[1]}` and `{fmi2[2]}` (universal)" in page("docs/interfaces.md")
    readme = rows("README.md", r"(?:Linux|Windows|macOS)[^|]*", 3)
    in_readme = {re.search(r"binaries/([\w-]+)/", cells[0]).group(1) for cells in readme.values()}
    assert in_readme == set(fmi2) | (set(TARGETS) - {t for ts in STANDARDS["2.0"].platforms.values() for t in ts})
    tuples = re.search(r"under the FMI 3.0 platform tuples \((.*?)\) plus `([\w-]+)`", page("README.md"))
    assert set(names(tuples.group(1))) | {tuples.group(2)} == set(TARGETS)


def test_the_cross_check_folder_count_is_every_model_interface_and_platform():
    folders = {standard: len(MODELS) * 2 * len(STANDARDS[standard].platforms) for standard in STANDARDS}
    assert (f"A full build gives {folders['2.0']} FMI 2.0 folders and {folders['3.0']} FMI 3.0 folders"
            in page("docs/interfaces.md"))


def test_the_closed_loop_tables_cover_every_closed_loop_case_and_joint():
    """The metrics table has a row per joint of every closed-loop case; the SSP page's
    agreement table a row per SSP package's case (ssp_cases)."""
    loops = [s for s in (load_scenario(p) for p in find_scenarios(CHECKOUT / "harness")) if s.loop is not None]
    table = [line.split("|")[1:3] for line in (DOCS / "closed_loop.md").read_text().splitlines()
             if re.match(r"\| `\w+` \| theta\d? \|", line)]
    measured = sorted((case.strip().strip("`"), joint.strip()) for case, joint in table)
    assert measured == sorted((s.name, j.measurement("theta")) for s in loops for j in law_of(s.loop.controller).joints)
    agreement = rows("docs/ssp.md", r"\w+_(?:step|move)", 4)
    assert set(agreement) == {case.name for case in ssp_cases()} == {s.name for s in loops}
