"""The README's interface tables are the ones the interfaces generate."""
from pathlib import Path

from flexlink.docs import generated_block

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_interface_tables_are_up_to_date():
    assert generated_block() in README.read_text(), "run `flexlink docs` to regenerate them"
