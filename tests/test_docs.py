"""The interface tables of docs/models.md are the ones the interfaces generate."""
from pathlib import Path

from flexlink.docs import generated_block

MODELS_PAGE = Path(__file__).resolve().parents[1] / "docs" / "models.md"


def test_models_page_interface_tables_are_up_to_date():
    assert generated_block() in MODELS_PAGE.read_text(), "run `flexlink docs` to regenerate them"
