"""What a package index and an FMI tool show about the project: the licence, the attributes
of every modelDescription, and text a user reads that cites the thesis by its numbers."""
from __future__ import annotations

import re
import tomllib
import zipfile
from xml.etree.ElementTree import fromstring

import pytest

from flexlink import COPYRIGHT, __version__
from flexlink.catalog import MODELS
from flexlink.paths import CHECKOUT

PYPROJECT = tomllib.loads((CHECKOUT / "pyproject.toml").read_text())["project"]
BSD_2_CLAUSE_CONDITIONS = (
    "1. Redistributions of source code must retain the above copyright notice, this\n"
    "   list of conditions and the following disclaimer.",
    "2. Redistributions in binary form must reproduce the above copyright notice,\n"
    "   this list of conditions and the following disclaimer in the documentation\n"
    "   and/or other materials provided with the distribution.")
# words that meant something only to the people who wrote the project
# "seed" as a name for the thesis (a random seed is fine: "seed = 2026", "the same seed")
STALE = re.compile(r"\bthe seed\b|\bseed'?s? (section|table|eq|equation|\d)|GUIDE|\bissue \d|closing notes", re.IGNORECASE)


def test_license_is_bsd_2_clause_and_declared():
    text = (CHECKOUT / "LICENSE").read_text()
    assert text.startswith("BSD 2-Clause License") and COPYRIGHT in text
    assert all(condition in text for condition in BSD_2_CLAUSE_CONDITIONS)
    assert "3." not in text  # no third (non-endorsement) clause: that would be BSD-3-Clause
    assert PYPROJECT["license"] == "BSD-2-Clause" and PYPROJECT["license-files"] == ["LICENSE"]
    assert PYPROJECT["dynamic"] == ["version"] and "version" not in PYPROJECT
    assert {"Homepage", "Source", "Changelog"} <= set(PYPROJECT["urls"]) and PYPROJECT["keywords"]


@pytest.fixture(scope="module")
def descriptions(python_fmus, native_fmus):
    fmus = list(python_fmus.values()) + list(native_fmus.values())
    return {fmu.name: fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml")) for fmu in fmus}


def test_every_model_description_names_author_version_copyright_and_license(descriptions):
    assert len(descriptions) == 2 * len(MODELS)
    for name, root in descriptions.items():
        assert root.get("author") == PYPROJECT["authors"][0]["name"], name
        assert root.get("version") == __version__, name
        assert root.get("copyright") == COPYRIGHT, name
        assert root.get("license").startswith("BSD-2-Clause"), name


def test_descriptions_cite_the_thesis_not_private_names(descriptions):
    for name, root in descriptions.items():
        texts = [root.get("description")] + [v.get("description") for v in root.iter("ScalarVariable")]
        assert "thesis" in root.get("description"), name
        assert not [t for t in texts if STALE.search(t)], name
    assert "thesis eq. 2.19-2.21" in descriptions["flexlink_slfm.fmu"].get("description")


def test_pages_a_user_reads_have_no_private_references():
    """The docs, the sources that ship in the wheel and in the FMUs, and the C test host."""
    shipped = [p for pattern in ("src/**/*.py", "src/**/*.in", "native/**/*.[ch]", "dev/**/*.[ch]", "harness/**/*.toml",
                                 "harness/**/*.md")
               for p in CHECKOUT.glob(pattern) if "egg-info" not in str(p)]
    pages = [CHECKOUT / "README.md", CHECKOUT / "CHANGELOG.md", *sorted((CHECKOUT / "docs").glob("*.md")),
             *sorted(shipped)]
    assert len(shipped) > 40
    for page in pages:
        found = [line for line in page.read_text().splitlines() if STALE.search(line)]
        assert not found, (str(page.relative_to(CHECKOUT)), found)
