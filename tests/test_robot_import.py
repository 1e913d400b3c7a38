"""`manyquad robots import`: the 16 robots written as MJCF and URDF files and read back, errors that name the file
and the element, the joint map, and the rule that fills [paper] (``manyquad.robots.paper_rule``)."""

from __future__ import annotations

import dataclasses
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from robot_files import TAIL_MASS, Variant, write_mjcf, write_urdf

from manyquad.cli import main
from manyquad.robots import load_all_specs, load_spec
from manyquad.robots.importer import JointMap, RobotImportError, import_robot, parse_joint_map
from manyquad.robots.paper_rule import (
    H_REACH_CAP,
    PAPER_KEYS,
    RULE,
    RobotFeatures,
    error_table,
    fit_rule,
    rule_errors,
    rule_values,
)
from manyquad.robots.spec import RobotSpec
from manyquad.robots.usd_reader import read_robot_params

SPECS = load_all_specs()
NAMES = sorted(SPECS)
# A file that changes how the robot is written but not the robot: axes along -x/-y, turned frames, legs reordered.
SCRAMBLED = Variant(flip=True, rotate=True, leg_order=(3, 0, 2, 1))


@dataclasses.dataclass(frozen=True)
class Tolerance:
    length: float
    """[m]"""
    angle: float
    """[rad]"""
    mass: float
    """relative"""


# Our URDF writer prints full precision; MuJoCo's MJCF writer (MjSpec.to_xml) prints 6 significant digits.
URDF_TOL = Tolerance(length=1e-9, angle=1e-9, mass=1e-9)
MJCF_TOL = Tolerance(length=1e-5, angle=1e-5, mass=1e-5)


def write(tmp_path, spec: RobotSpec, fmt: str, variant: Variant | None = None):
    variant = variant or Variant()
    path = tmp_path / f"{spec.name}.{'urdf' if fmt == 'urdf' else 'xml'}"
    path.write_text(write_urdf(spec, variant) if fmt == "urdf" else write_mjcf(spec, variant))
    return path


def import_back(path, spec: RobotSpec):
    """Import; where the file cannot tell the knee direction (a range symmetric about 0, and URDF has no
    keyframe), check that the spec's range does span 0 and say the directions with --joint-map."""
    try:
        return import_robot(path)
    except RobotImportError as exc:
        if "cannot tell knee" not in str(exc):
            raise
        assert path.name in str(exc)
        for lo, hi in (spec.joints.knee_limits_front, spec.joints.knee_limits_hind):
            assert lo < 0.0 < hi
        knees = {"knee_front": spec.joints.knee_front, "knee_hind": spec.joints.knee_hind}
        return import_robot(path, joint_map=JointMap(directions=knees))


def assert_same_robot(got: RobotSpec, want: RobotSpec, tol: Tolerance, fmt: str) -> None:
    assert (got.dof, got.morphology) == (want.dof, want.morphology)
    j, w = got.joints, want.joints
    assert (j.knee_front, j.knee_hind, j.ankle_front, j.ankle_hind) == (
        w.knee_front,
        w.knee_hind,
        w.ankle_front,
        w.ankle_hind,
    )
    for leg in range(4):
        for key, vector in want.leg_vectors(leg).items():
            np.testing.assert_allclose(got.leg_vectors(leg)[key], vector, atol=tol.length, err_msg=f"leg {leg} {key}")
        np.testing.assert_allclose(got.joint_limits(leg), want.joint_limits(leg), atol=tol.angle, err_msg=f"leg {leg}")
    masses = ("hip_mass", "thigh_mass", "calf_mass", "foot_mass", "foot_segment_mass")
    for key in masses:
        np.testing.assert_allclose(
            getattr(got.leg, key) or 0.0, getattr(want.leg, key) or 0.0, rtol=tol.mass, err_msg=key
        )
    np.testing.assert_allclose(got.base.mass, want.base.mass, rtol=tol.mass)
    np.testing.assert_allclose(got.total_mass, want.total_mass, rtol=tol.mass)
    np.testing.assert_allclose(got.paper.mass, want.total_mass, rtol=tol.mass)  # [paper].mass: the file's total
    np.testing.assert_allclose(got.leg.foot_radius, want.leg.foot_radius, rtol=tol.mass)
    np.testing.assert_allclose(got.base.box, want.base.box, atol=tol.length)
    np.testing.assert_allclose(got.base.box_offset, want.base.box_offset, atol=tol.length)
    np.testing.assert_allclose(j.max_torque, w.max_torque, rtol=tol.mass)
    if fmt == "urdf":  # MJCF has no velocity limits, URDF no armature
        np.testing.assert_allclose(j.max_velocity, w.max_velocity, rtol=tol.mass)
    else:
        np.testing.assert_allclose(j.armature, w.armature, atol=tol.mass)


@pytest.mark.parametrize("variant", [Variant(), SCRAMBLED], ids=["plain", "scrambled"])
@pytest.mark.parametrize("fmt", ["mjcf", "urdf"])
@pytest.mark.parametrize("name", NAMES)
def test_round_trip(tmp_path, name, fmt, variant):
    want = SPECS[name]
    imported = import_back(write(tmp_path, want, fmt, variant), want)
    assert_same_robot(imported.spec, want, MJCF_TOL if fmt == "mjcf" else URDF_TOL, fmt)
    assert not [note for note in imported.notes if "mirror" in note or "differ" in note]  # right and hind legs agree
    # The written text is what was validated, and loads as a spec file.
    out = tmp_path / f"{name}.toml"
    out.write_text(imported.toml)
    assert load_spec(out) == imported.spec
    # The nominal pose stands each foot under its hip-pitch axis at the height h, on the knee's branch.
    spec = imported.spec
    assert spec.paper.h <= H_REACH_CAP * min(spec.reach(leg) for leg in range(4)) + 1e-12
    for leg in range(4):
        v = spec.leg_vectors(leg)
        lateral = v["thigh"][1] + v["calf"][1] + v["foot"][1]
        target = v["hip_pos"] + v["abd_offset"] + np.array([0.0, lateral, -spec.paper.h])
        np.testing.assert_allclose(spec.foot_position_base(leg, spec.nominal_q(leg)), target, atol=1e-6)
    # The file's joints, each in its role: the writer names them LF_HAA, RH_KFE...
    files = {"FL": "LF", "FR": "RF", "HL": "LH", "HR": "RH"}
    roles = {"abd": "HAA", "hip": "HFE", "knee": "KFE", "ankle": "AFE"}
    assert imported.joints == {label: f"{files[label[:2]]}_{roles[label[3:]]}" for label in imported.joints}
    assert len(imported.joints) == want.dof


def test_axis_flips_are_noted(tmp_path):
    imported = import_robot(write(tmp_path, SPECS["a1"], "mjcf", SCRAMBLED))
    assert any("FL abd/hip/knee: file axes along -x/-y" in note for note in imported.notes)
    assert any("FR hip/knee: file axes" in note for note in imported.notes)
    assert not any(note.startswith("FR abd") for note in imported.notes)


def test_missing_leg_names_the_file(tmp_path):
    path = write(tmp_path, SPECS["go1"], "mjcf", Variant(leg_order=(0, 1, 2)))
    with pytest.raises(RobotImportError, match=r"go1\.xml: body 'trunk': found 3 chains of joints below the base"):
        import_robot(path)


def test_symmetric_knee_range_needs_the_joint_map(tmp_path):
    spec = SPECS["anymal_c"]
    path = write(tmp_path, spec, "urdf")
    with pytest.raises(RobotImportError, match=r"anymal_c\.urdf: joint 'LF_KFE': cannot tell knee front") as err:
        import_robot(path)
    assert "--joint-map" in str(err.value)
    knees = parse_joint_map('{"knee_front": "backward", "knee_hind": "forward"}')
    assert_same_robot(import_robot(path, joint_map=knees).spec, spec, URDF_TOL, "urdf")
    # The map is what decides: the other way round is a morphology manyquad does not have.
    with pytest.raises(RobotImportError, match="no manyquad morphology"):
        import_robot(path, joint_map=parse_joint_map('{"knee_front": "forward", "knee_hind": "backward"}'))


def test_tilted_axis_is_ambiguous_until_mapped(tmp_path):
    spec = SPECS["b1"]
    path = write(tmp_path, spec, "urdf", Variant(tilt_deg=20.0))
    with pytest.raises(RobotImportError, match=r"b1\.urdf: joint 'LF_HAA': as FL_abd its axis should be along x"):
        import_robot(path)
    imported = import_robot(path, joint_map=parse_joint_map('{"FL_abd": "LF_HAA"}'))
    assert any("20.0 deg off x" in note for note in imported.notes)
    assert_same_robot(imported.spec, spec, URDF_TOL, "urdf")  # the joint's position is the file's either way
    # Within the tolerance an axis needs no map.
    import_robot(write(tmp_path, spec, "urdf", Variant(tilt_deg=3.0)))


def test_joint_map_role_must_match_tree_order(tmp_path):
    path = write(tmp_path, SPECS["b1"], "urdf")
    with pytest.raises(RobotImportError, match=r"joint 'LF_HFE': --joint-map makes it FL_knee"):
        import_robot(path, joint_map=parse_joint_map('{"FL_knee": "LF_HFE"}'))
    with pytest.raises(RobotImportError, match=r"--joint-map joint 'nope': no joint of that name"):
        import_robot(path, joint_map=parse_joint_map('{"FL_knee": "nope"}'))
    with pytest.raises(RobotImportError, match=r"--joint-map: FL_elbow: unknown key"):
        parse_joint_map('{"FL_elbow": "LF_HFE"}')
    with pytest.raises(RobotImportError, match="neither a file nor valid JSON"):
        parse_joint_map("{knee_front: backward}")


def test_joint_map_from_a_file(tmp_path):
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps({"knee_front": "backward", "knee_hind": "forward", "lock": ["LF_HAA"]}))
    parsed = parse_joint_map(str(map_file))
    assert parsed.directions == {"knee_front": "backward", "knee_hind": "forward"} and parsed.lock == ("LF_HAA",)


def test_tail_is_refused_then_locked(tmp_path):
    spec = SPECS["spot"]
    path = write(tmp_path, spec, "mjcf", Variant(tail=True))
    with pytest.raises(RobotImportError, match=r"spot\.xml: body 'trunk': found 5 chains .*TAIL_JOINT"):
        import_robot(path)
    got = import_robot(path, joint_map=parse_joint_map('{"lock": ["TAIL_JOINT"]}')).spec
    np.testing.assert_allclose(got.base.mass, spec.base.mass + TAIL_MASS, rtol=1e-6)  # a locked tail is the base's
    np.testing.assert_allclose(got.leg.hip_pos, spec.leg.hip_pos, atol=1e-5)


def test_bent_zero_pose_is_refused(tmp_path):
    spec = SPECS["a1"]
    bent = dataclasses.replace(spec, leg=dataclasses.replace(spec.leg, calf=(0.2, 0.0, -0.05)))  # calf forward
    path = write(tmp_path, bent, "urdf")
    with pytest.raises(RobotImportError, match=r"a1\.urdf: joint 'LF_KFE': at zero angles the FL calf points 76 deg"):
        import_robot(path)


def test_missing_meshes_are_not_fatal(tmp_path):
    spec = SPECS["laikago"]
    imported = import_robot(write(tmp_path, spec, "urdf", Variant(missing_mesh=True)))
    assert any("dropped meshes" in note and "trunk.stl (not found" in note for note in imported.notes)
    assert_same_robot(imported.spec, spec, URDF_TOL, "urdf")


def test_unreadable_files_name_the_file(tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(RobotImportError, match=r"broken\.urdf: <xml>"):
        import_robot(bad)
    other = tmp_path / "scene.xml"
    other.write_text("<scene/>")
    with pytest.raises(RobotImportError, match=r"scene\.xml: <scene>: is neither a URDF"):
        import_robot(other)
    with pytest.raises(RobotImportError, match="no such robot file"):
        import_robot(tmp_path / "absent.urdf")


def test_paper_overrides_and_name(tmp_path):
    path = write(tmp_path, SPECS["aliengo"], "urdf")
    spec = import_robot(path, name="my_dog", paper={"h": 0.4, "kp": 123.0}).spec
    assert (spec.name, spec.paper.h, spec.paper.kp) == ("my_dog", 0.4, 123.0)
    from_rule = spec.provenance.estimated[0].split(":")[0].removeprefix("[paper] ").split(", ")
    assert from_rule == ["step_length", "clearance", "penetration", "x_offset", "kd"]
    with pytest.raises(RobotImportError, match=r"\[paper\]\.h: h = 2\.0000 m is not reachable"):
        import_robot(path, paper={"h": 2.0})


def test_newton_example_quadruped():
    """A public robot file that is not one of the 16: Newton's example quadruped (ANYmal-like, frames turned by
    90 and 180 deg, no joint limits: the knee directions come from the map), checked against its URDF text."""
    newton = pytest.importorskip("newton")
    path = Path(newton.__file__).parent / "examples" / "assets" / "quadruped.urdf"
    if not path.is_file():
        pytest.skip("newton ships no example quadruped.urdf")
    knees = parse_joint_map('{"knee_front": "backward", "knee_hind": "forward"}')
    spec = import_robot(path, joint_map=knees).spec
    root = ET.parse(path).getroot()
    masses = {link.get("name"): float(link.find("inertial/mass").get("value")) for link in root.iter("link")}
    np.testing.assert_allclose(spec.total_mass, sum(masses.values()), rtol=1e-9)
    np.testing.assert_allclose(spec.leg.hip_mass, masses["LF_HAA"], rtol=1e-9)
    origins = {j.get("name"): [float(v) for v in j.find("origin").get("xyz").split()] for j in root.iter("joint")}
    np.testing.assert_allclose(spec.leg.hip_pos, origins["LF_HAA"], atol=1e-9)
    np.testing.assert_allclose(spec.leg.thigh, origins["LF_KFE"], atol=1e-9)  # the KFE joint's offset in the thigh
    assert (spec.dof, spec.morphology) == (12, 2)


def test_cli_import_then_author(tmp_path, capsys):
    path = write(tmp_path, SPECS["anymal_b"], "urdf")
    out = tmp_path / "my_anymal.toml"
    argv = ["robots", "import", str(path), "-o", str(out)]
    assert main(argv) == 2  # the knee directions are not in the file
    err = capsys.readouterr().err.strip()
    assert err.startswith("manyquad robots: anymal_b.urdf: joint 'LF_KFE'") and "\n" not in err
    knees = '{"knee_front": "backward", "knee_hind": "forward"}'
    assert main([*argv, "--joint-map", knees, "--paper", "kp=430,kd=20.7"]) == 0
    stdout = capsys.readouterr().out
    assert "leg FL     abd=LF_HAA, hip=LF_HFE, knee=LF_KFE" in stdout and f"wrote      {out}" in stdout
    spec = load_spec(out)
    assert (spec.name, spec.morphology, spec.paper.kp) == ("my_anymal", 2, 430.0)
    usda = tmp_path / "my_anymal.usda"
    assert main(["robots", "author", str(out), "-o", str(usda)]) == 0
    params = read_robot_params(usda)
    assert (params.name, params.dof, params.paper.kp) == ("my_anymal", 12, 430.0)
    assert main([*argv, "--name", "other"]) == 2
    assert "must match the output file's name" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------
# The [paper] rule


def test_rule_constants_are_the_fit():
    assert fit_rule(SPECS) == RULE


def test_rule_fits_h_within_its_reported_error():
    errors = [e for e in rule_errors(SPECS) if e.key == "h"]
    assert len(errors) == len(SPECS)
    relative = np.array([e.relative for e in errors])
    assert np.sqrt(np.mean(relative**2)) < 0.10  # the rule's h: 8 % RMS over Table I (docs/robots_import.md)
    for e in errors:  # each error is the rule's value against the spec's own
        spec = SPECS[e.robot]
        assert e.paper == spec.paper.h
        assert e.rule == rule_values(RobotFeatures.of_spec(spec))["h"]


def test_rule_x_offset_only_for_inward_knees():
    for spec in SPECS.values():
        x_offset = rule_values(RobotFeatures.of_spec(spec))["x_offset"]
        assert (x_offset > 0.0) == (spec.morphology == 2)


def test_error_table_has_every_robot_and_parameter():
    table = error_table(SPECS).splitlines()
    assert table[0].split(" | ")[1 : 1 + len(PAPER_KEYS)] == list(PAPER_KEYS)
    assert len(table) == 2 + len(SPECS) + 2
    assert {line.split(" | ")[0].strip("| ") for line in table[2 : 2 + len(SPECS)]} == set(SPECS)
