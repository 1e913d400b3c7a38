"""docs/robot_spec_fields.md is what ``python -m manyquad.robots.spec_docs`` prints, and every field has its doc."""

from pathlib import Path

from manyquad.robots import spec_docs
from manyquad.robots.spec import SPEC_FIELDS

DOC = Path(__file__).resolve().parents[1] / "docs" / "robot_spec_fields.md"


def test_every_spec_field_is_documented():
    docs = {table.strip("[]"): spec_docs.field_docs(cls) for table, cls in spec_docs.TABLES.items()}
    missing = [f.where for f in SPEC_FIELDS if not docs[f.table].get(f.name)]
    assert not missing, f"fields without a docstring: {missing}"


def test_the_reference_is_up_to_date():
    hint = "run: python -m manyquad.robots.spec_docs > docs/robot_spec_fields.md"
    assert DOC.read_text() == spec_docs.markdown(), hint
