"""docs/robot_spec_fields.md is what ``python -m manyquad.robots.spec_docs`` prints, and every field has its doc."""

from pathlib import Path

from manyquad.robots import spec_docs

DOC = Path(__file__).resolve().parents[1] / "docs" / "robot_spec_fields.md"


def test_every_spec_field_is_documented():
    for table, cls in spec_docs.TABLES.items():
        docs = spec_docs.field_docs(cls)
        missing = [name for name, doc in docs.items() if not doc and name not in spec_docs.SUBTABLES]
        assert not missing, f"{table or 'top level'}: fields without a docstring: {missing}"


def test_the_reference_is_up_to_date():
    hint = "run: python -m manyquad.robots.spec_docs > docs/robot_spec_fields.md"
    assert DOC.read_text() == spec_docs.markdown(), hint
