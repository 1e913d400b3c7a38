"""One robot schema: the spec dataclasses declare each field once; authoring writes, the USD reader reads, and the
loader checks what that declaration says, so a field declared with a USD attribute round-trips without more code."""

import dataclasses
import re

import numpy as np
import pytest
from pxr import Usd

from manyquad.assets import ASSET_DIR, SPEC_DIR
from manyquad.robots import load_spec
from manyquad.robots.authoring import ROBOT_ATTRIBUTES, usda_text, write_usda
from manyquad.robots.spec import KNEE_DIRECTIONS, SPEC_FIELDS, TABLES, RobotSpec, SpecField
from manyquad.robots.usd_reader import RobotUsdError, read_robot_params, read_spec_values

ROBOTS = sorted(p.stem for p in SPEC_DIR.glob("*.toml"))
USD_FIELDS = [f for f in SPEC_FIELDS if f.schema.usd is not None]


def test_the_declaration_covers_every_key_and_attribute():
    spec = load_spec(SPEC_DIR / "dog1.toml")
    values = dataclasses.asdict(spec)
    assert {f.where for f in SPEC_FIELDS} == {
        *(k for k, v in values.items() if k not in TABLES and k != "source"),
        *(f"[{t}].{k}" for t in TABLES for k in values[t]),
    }
    assert [f for fields in ROBOT_ATTRIBUTES.values() for f in fields] == USD_FIELDS
    for name, fields in ROBOT_ATTRIBUTES.items():  # a shared attribute is a per-leg front/hind pair
        assert len(fields) == 1 or sorted(str(f.schema.legs) for f in fields) == ["front", "hind"], name


@pytest.mark.parametrize("name", ROBOTS)
def test_usd_file_reads_back_to_its_spec_field_by_field(name):
    """The committed file of each robot holds, for every field declared with a USD attribute, the TOML's value."""
    expected = dataclasses.asdict(load_spec(SPEC_DIR / f"{name}.toml"))
    read = read_spec_values(ASSET_DIR / f"{name}.usda")
    for f in USD_FIELDS:
        assert f.get(read) == f.get(expected), f"{name}.usda: {f.where}"
        assert type(f.get(read)) is type(f.get(expected)), f"{name}.usda: {f.where}"


def _perturbed(f: SpecField, value):
    """Another valid value of the field's type."""
    if f.type_name == "float":
        return 1.25 * value + 0.125
    if f.type_name == "tuple[float, ...]":
        return tuple(1.25 * v + 0.125 * (i + 1) for i, v in enumerate(value))
    if f.type_name == "int":
        return value + 1
    if f.type_name == "str":
        return {"backward": "forward", "forward": "backward"}.get(value, value + " (perturbed)")
    if f.type_name == "tuple[str, ...]":
        return (*value, "perturbed")
    raise AssertionError(f"{f.where}: no perturbation for {f.type_name}: teach this test the new type")


@pytest.mark.parametrize("name", ["a1", "dog2"])  # 12 and 16 joints
def test_every_declared_field_round_trips_through_authoring(tmp_path, name):
    """Author a spec whose every USD field differs from the library's, read it back: each comes back as written.
    (The joint count stays: it shapes the whole file, and the two robots read back both counts.)"""
    spec = load_spec(SPEC_DIR / f"{name}.toml")
    values = dataclasses.asdict(spec)
    for f in USD_FIELDS:
        if f.name != "dof":
            node = values[f.table] if f.table else values
            node[f.name] = _perturbed(f, node[f.name])
    changed = RobotSpec(**{**values, **{t: cls(**values[t]) for t, cls in TABLES.items()}})
    read = read_spec_values(write_usda(changed, tmp_path / f"{name}.usda"))
    original = dataclasses.asdict(spec)
    for f in USD_FIELDS:
        assert f.get(read) == f.get(values), f.where
        assert f.name == "dof" or f.get(read) != f.get(original), f.where


def test_params_give_the_controller_the_per_leg_form():
    spec = load_spec(SPEC_DIR / "anymal_c.toml")  # morphology 2: hind knees forward
    p = read_robot_params(ASSET_DIR / "anymal_c.usda")
    assert p.paper == spec.paper
    np.testing.assert_array_equal(p.knee_sign, [KNEE_DIRECTIONS[d] for d in ("backward",) * 2 + ("forward",) * 2])
    np.testing.assert_array_equal(p.nominal_q[1], spec.nominal_q(1))  # FR: the abduction mirrored
    assert p.notes == spec.provenance.notes


def test_a_field_left_at_its_default_is_not_written():
    spec = load_spec(SPEC_DIR / "a1.toml")
    bare = dataclasses.replace(spec, provenance=dataclasses.replace(spec.provenance, notes=""))
    assert "manyquad:provenance:notes" not in usda_text(bare)
    assert "manyquad:provenance:notes" in usda_text(dataclasses.replace(bare, provenance=spec.provenance))


def _edited(tmp_path, name, attribute, value):
    path = write_usda(load_spec(SPEC_DIR / f"{name}.toml"), tmp_path / f"{name}.usda")
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/Robot").GetAttribute(f"manyquad:{attribute}").Set(value)
    stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize(
    ("attribute", "value", "phrase"),
    [
        ("joint:maxTorque", [-1.0] * 12, "must be positive"),  # the declared range, as the spec loader checks it
        ("pattern:penetration", -0.01, "must not be negative"),
        ("gains:kp", float("nan"), "must be finite"),
        ("kneeSign", [-1.0, 1.0, -1.0, -1.0], "legs disagree with FL and HL"),  # FR must follow FL
        ("kneeSign", [-0.5] * 4, "must hold signs -1 or +1"),
        ("nominal:jointQ", [0.0] * 11 + [1.0], "legs disagree with FL and HL"),
    ],
)
def test_bad_attribute_values_are_named(tmp_path, attribute, value, phrase):
    path = _edited(tmp_path, "a1", attribute, value)
    with pytest.raises(RobotUsdError, match=re.escape(f"a1.usda: /Robot.manyquad:{attribute}: {phrase}")):
        read_robot_params(path)
