"""Robot specs: all 16 load and agree with the reference numbers; malformed specs raise named errors."""

import copy
import tomllib

import numpy as np
import pytest

from manyquad.assets import SPEC_DIR
from manyquad.robots import LEG_COUNT, SpecError, load_all_specs, load_spec
from manyquad.robots.spec import spec_from_dict

ROBOTS = sorted(p.stem for p in SPEC_DIR.glob("*.toml"))


def test_sixteen_robots_in_three_morphologies():
    specs = load_all_specs()
    assert len(specs) == 16
    assert {s.morphology for s in specs.values()} == {1, 2, 3}
    assert sorted(n for n, s in specs.items() if s.dof == 16) == ["dog1", "dog2", "dog3"]
    masses = [s.total_mass for s in specs.values()]
    assert min(masses) < 3.0 and max(masses) > 190.0  # 2.5 to 200 kg


@pytest.mark.parametrize("name", ROBOTS)
def test_spec_mass_matches_paper(name):
    spec = load_spec(SPEC_DIR / f"{name}.toml")
    assert abs(spec.total_mass / spec.paper.mass - 1.0) < 0.06
    assert spec.provenance.sources, "every spec names its sources"


@pytest.mark.parametrize("name", ROBOTS)
def test_nominal_pose_stands_at_nominal_height(name):
    spec = load_spec(SPEC_DIR / f"{name}.toml")
    # Forward kinematics of the nominal pose puts the feet at -base_z + foot radius.
    assert spec.standing_height() == pytest.approx(spec.nominal.base_z, rel=0.02)


def test_mirroring_of_legs():
    spec = load_spec(SPEC_DIR / "anymal_b.toml")  # hind_mirror_x = true, offsets on every link
    fl, fr, hl, hr = (spec.leg_vectors(i) for i in range(LEG_COUNT))
    np.testing.assert_allclose(fr["thigh"], fl["thigh"] * [1, -1, 1])
    np.testing.assert_allclose(hl["calf"], fl["calf"] * [-1, 1, 1])
    np.testing.assert_allclose(hr["hip_pos"], fl["hip_pos"] * [-1, -1, 1])
    spot = load_spec(SPEC_DIR / "spot.toml")  # knee x offset keeps its sign on the hind legs
    np.testing.assert_allclose(spot.leg_vectors(2)["thigh"], spot.leg_vectors(0)["thigh"])
    lo, hi = spec.joints.abd_limits
    np.testing.assert_allclose(spec.joint_limits(1)[0], [-hi, -lo])
    assert spec.nominal_q(1)[0] == -spec.nominal_q(0)[0]


def test_little_dog_legs_are_scaled():
    spec = load_spec(SPEC_DIR / "little_dog.toml")
    assert spec.provenance.leg_scale_applied == 1.25
    assert spec.paper.h < 0.95 * spec.reach()


def _raw(name):
    return tomllib.loads((SPEC_DIR / f"{name}.toml").read_text())


def _set(raw, dotted, value):
    *tables, key = dotted.split(".")
    node = raw
    for t in tables:
        node = node[t]
    if value is _DELETE:
        del node[key]
    else:
        node[key] = value
    return raw


_DELETE = object()

# (robot, field path, new value, the field the error must name, a phrase of the message)
MALFORMED = [
    ("a1", "paper.h", _DELETE, "[paper].h", "missing required field"),
    ("a1", "leg.shin", [0.0, 0.0, -0.2], "[leg].shin", "unknown field"),
    ("a1", "wheels", 4, "wheels", "unknown field"),
    ("a1", "base.mass", -4.7, "[base].mass", "must be positive"),
    ("a1", "leg.thigh", [0.0, 0.05, 0.0], "[leg].thigh", "link length"),
    ("a1", "leg.thigh", [0.0, 0.0], "[leg].thigh", "must have 3 entries"),  # lengths before the bounds index it
    ("a1", "joints.max_torque", [20.0, 55.0, 55.0, 55.0], "[joints].max_torque", "must have 3 entries"),
    ("dog1", "nominal.q_front", [0.0, 0.6, -1.6], "[nominal].q_front", "must have 4 entries"),
    ("a1", "paper.h", 0.36, "[paper].h", "not reachable"),
    ("a1", "paper.step_length", 0.6, "[paper]", "of the stride's foot targets are missed"),
    ("a1", "nominal.q_front", [0.1, 0.8, -0.5], "[nominal].q_front", "outside the joint limits"),
    ("a1", "dof", 16, "dof", "morphology 1 has 12 joints"),
    ("a1", "joints.knee_hind", "forward", "[joints].knee_hind", "morphology 1 needs 'backward'"),
    ("a1", "leg.foot", [0.0, 0.0, -0.05], "[leg].foot", "only 16-joint robots"),
    ("dog2", "leg.foot", _DELETE, "[leg].foot", "missing required field for a 16-joint robot"),
    ("a1", "paper.kp", "stiff", "[paper].kp", "must be a finite number"),
    ("a1", "paper.kd", float("nan"), "[paper].kd", "must be a finite number"),
    ("a1", "joints.hip_limits_front", [1.0, -1.0], "[joints].hip_limits_front", "must be below"),
    ("a1", "nominal.base_z", 0.45, "[nominal].base_z", "disagrees with the nominal pose"),
    ("hyq", "morphology", 4, "morphology", "must be one of"),
    ("solo", "leg.hind_mirror_x", "yes", "[leg].hind_mirror_x", "true or false"),
    ("a1", "base.box", [0.2, 0.1], "[base].box", "must have 3 entries"),
]


@pytest.mark.parametrize(
    ("robot", "path", "value", "field", "phrase"), MALFORMED, ids=[m[1] + "-" + m[4] for m in MALFORMED]
)
def test_malformed_spec_raises_named_error(robot, path, value, field, phrase):
    raw = _set(copy.deepcopy(_raw(robot)), path, value)
    with pytest.raises(SpecError) as info:
        spec_from_dict(raw, source=f"{robot}.toml")
    assert info.value.field == field
    assert phrase in str(info.value)
    assert str(info.value).startswith(f"{robot}.toml: {field}: ")


def test_spec_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "go2.toml"
    bad.write_text((SPEC_DIR / "go1.toml").read_text())
    with pytest.raises(SpecError, match=r"go2.toml: name: must match the file name"):
        load_spec(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(SpecError, match=r"broken.toml: <toml>"):
        load_spec(broken)
    with pytest.raises(SpecError, match=r"missing\.toml: <file>: no such robot spec file"):
        load_spec(tmp_path / "missing.toml")
