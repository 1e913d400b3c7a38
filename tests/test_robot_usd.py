"""Robot USD files: committed files match their specs; Newton's importer reads what the specs say."""

import math
import re

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd

from manyquad.assets import ASSET_DIR, SPEC_DIR
from manyquad.robots import load_spec
from manyquad.robots.authoring import usda_text, write_usda
from manyquad.robots.usd_reader import RobotUsdError, library_robot_names, load_robot_usd, read_robot_params

ROBOTS = sorted(p.stem for p in SPEC_DIR.glob("*.toml"))


def test_every_spec_has_a_usd_file():
    assert library_robot_names() == ROBOTS


PRINCIPAL_AXES = re.compile(r"quatf physics:principalAxes = \([^)]*\)")
NUMBER = re.compile(r"-?\d+(?:\.\d*)?(?:e[-+]?\d+)?")


def _numbers(text: str) -> np.ndarray:
    return np.array([float(n) for n in NUMBER.findall(text)])


def _inertia_tensors(text: str) -> dict[str, np.ndarray]:
    """Each body's inertia tensor R diag R^T from its diagonal inertia and principal axes (float64)."""
    stage = Usd.Stage.Open(Sdf.Layer.CreateAnonymous(".usda"))
    stage.GetRootLayer().ImportFromString(text)
    tensors = {}
    for prim in stage.Traverse():
        axes = prim.GetAttribute("physics:principalAxes")
        if axes.IsValid():
            q = axes.Get()
            rot = np.array(Gf.Matrix3d(Gf.Rotation(Gf.Quatd(q))).GetTranspose(), dtype=np.float64)
            diag = np.array(prim.GetAttribute("physics:diagonalInertia").Get(), dtype=np.float64)
            tensors[str(prim.GetPath())] = rot @ np.diag(diag) @ rot.T
    return tensors


@pytest.mark.parametrize("name", ROBOTS)
def test_committed_usd_matches_its_spec(name):
    """Text for text with numbers to 1e-9, except the principal axes. Another machine's libm and LAPACK give other
    last digits and another eigenvector sign (three committed files differed so on one), so numbers compare
    within float64 rounding and principal axes by the inertia tensor they give."""
    expected = usda_text(load_spec(SPEC_DIR / f"{name}.toml"))
    committed = (ASSET_DIR / f"{name}.usda").read_text()
    stale = f"{name}.usda is stale: run `manyquad robots author --all`"
    got_text, want_text = PRINCIPAL_AXES.sub("", committed), PRINCIPAL_AXES.sub("", expected)
    assert NUMBER.sub("#", got_text) == NUMBER.sub("#", want_text), stale
    np.testing.assert_allclose(_numbers(got_text), _numbers(want_text), rtol=1e-9, atol=1e-12, err_msg=stale)
    want, got = _inertia_tensors(expected), _inertia_tensors(committed)
    assert got.keys() == want.keys() and len(got) > 0, stale
    for body, tensor in want.items():
        scale = float(np.abs(tensor).max())
        np.testing.assert_allclose(got[body], tensor, rtol=0, atol=1e-6 * scale, err_msg=f"{stale} ({body})")


@pytest.mark.parametrize("name", ROBOTS)
def test_imported_model_matches_spec(name):
    spec = load_spec(SPEC_DIR / f"{name}.toml")
    asset = load_robot_usd(ASSET_DIR / f"{name}.usda")
    assert asset.total_mass == pytest.approx(spec.total_mass, rel=0.01)
    assert asset.total_mass == pytest.approx(spec.paper.mass, rel=0.06)
    assert asset.params.dof == spec.dof
    assert asset.joint_coords.size == spec.dof
    geometry, expected = asset.geometry, spec.leg_geometry()
    for key in ("hip_pos", "abd_offset", "thigh", "calf", "foot"):
        np.testing.assert_allclose(getattr(geometry, key), getattr(expected, key), atol=1e-6, err_msg=key)
    np.testing.assert_allclose(geometry.joint_lower, expected.joint_lower, atol=1e-6)
    np.testing.assert_allclose(geometry.joint_upper, expected.joint_upper, atol=1e-6)
    np.testing.assert_array_equal(geometry.knee_sign, expected.knee_sign)
    b = asset.builder
    # Torque limits, armature and the drive's gains as authored (gains come back per radian).
    dofs = asset.joint_dofs.reshape(-1)
    np.testing.assert_allclose(np.array(b.joint_effort_limit)[dofs], np.tile(spec.joints.max_torque, 4), rtol=1e-6)
    np.testing.assert_allclose(np.array(b.joint_armature)[dofs], np.tile(spec.joints.armature, 4), atol=1e-7)
    np.testing.assert_allclose(np.array(b.joint_target_ke)[dofs], spec.paper.kp, rtol=1e-5)
    # Parameters read back from the manyquad:* attributes, in the controller's per-leg form.
    p = asset.params
    assert p.paper == spec.paper
    assert (p.foot_radius, p.nominal_base_z) == (spec.leg.foot_radius, spec.nominal.base_z)
    np.testing.assert_array_equal(p.knee_sign, [spec.knee_sign(i) for i in range(4)])
    np.testing.assert_array_equal(p.nominal_q, np.stack([spec.nominal_q(i) for i in range(4)]))
    np.testing.assert_array_equal(p.max_torque, np.tile(spec.joints.max_torque, (4, 1)))
    np.testing.assert_array_equal(p.max_velocity, np.tile(spec.joints.max_velocity, (4, 1)))


def test_inertia_is_positive_definite_and_aligned():
    asset = load_robot_usd(ASSET_DIR / "anymal_b.usda")
    for i, inertia in enumerate(asset.builder.body_inertia):
        values = np.linalg.eigvalsh(np.array(inertia).reshape(3, 3))
        assert values.min() > 0.0, asset.builder.body_label[i]
        assert values.max() <= values.sum() - values.max() + 1e-9  # triangle inequality of a real body


def _edited_copy(tmp_path, name, edit):
    path = tmp_path / f"{name}.usda"
    write_usda(load_spec(SPEC_DIR / f"{name}.toml"), path)
    layer = Sdf.Layer.FindOrOpen(str(path))
    stage = Usd.Stage.Open(layer)
    edit(stage)
    layer.Save()
    return path


def test_missing_attribute_is_named(tmp_path):
    path = _edited_copy(tmp_path, "go1", lambda s: s.GetPrimAtPath("/Robot").RemoveProperty("manyquad:pattern:height"))
    with pytest.raises(RobotUsdError, match=r"go1.usda: /Robot.manyquad:pattern:height: missing attribute"):
        read_robot_params(path)


def test_wrong_attribute_length_is_named(tmp_path):
    path = _edited_copy(
        tmp_path, "go1", lambda s: s.GetPrimAtPath("/Robot").GetAttribute("manyquad:kneeSign").Set([-1.0, -1.0])
    )
    with pytest.raises(RobotUsdError, match=r"manyquad:kneeSign: must have 4 entries"):
        read_robot_params(path)


def test_unexpected_joint_layout_is_named(tmp_path):
    def rename_knee(stage):
        Sdf.CopySpec(stage.GetRootLayer(), "/Robot/joints/HL_knee", stage.GetRootLayer(), "/Robot/joints/HL_kfe")
        stage.RemovePrim("/Robot/joints/HL_knee")

    path = _edited_copy(tmp_path, "a1", rename_knee)
    with pytest.raises(RobotUsdError, match=r"a1.usda: joints: unexpected joint layout.*HL_knee.*HL_kfe"):
        load_robot_usd(path)


def test_wrong_joint_axis_is_named(tmp_path):
    path = _edited_copy(
        tmp_path, "a1", lambda s: s.GetPrimAtPath("/Robot/joints/FR_hip").GetAttribute("physics:axis").Set("X")
    )
    with pytest.raises(RobotUsdError, match=r"/Robot/joints/FR_hip: axis must be"):
        load_robot_usd(path)


@pytest.mark.parametrize(
    "prim, attribute, value, shown",
    [
        ("/Robot/base", "physics:mass", -4.7, "-4.7"),
        ("/Robot/FL_thigh", "physics:mass", float("nan"), "nan"),
        ("/Robot/HR_calf", "physics:diagonalInertia", Gf.Vec3f(1e-4, 0.0, 1e-4), "0.0001, 0, 0.0001"),
    ],
)
def test_a_mass_or_inertia_that_is_not_positive_is_named(tmp_path, prim, attribute, value, shown):
    """Newton's importer would replace such a value by its own estimate and say nothing a user sees."""
    path = _edited_copy(tmp_path, "a1", lambda s: s.GetPrimAtPath(prim).GetAttribute(attribute).Set(value))
    with pytest.raises(RobotUsdError, match=rf"a1.usda: {prim}.{attribute}: must be positive and finite, got {shown}$"):
        load_robot_usd(path)


def test_limits_are_authored_in_degrees():
    stage = Usd.Stage.Open(str(ASSET_DIR / "a1.usda"))
    upper = stage.GetPrimAtPath("/Robot/joints/FL_knee").GetAttribute("physics:upperLimit").Get()
    spec = load_spec(SPEC_DIR / "a1.toml")
    assert upper == pytest.approx(math.degrees(spec.joints.knee_limits_front[1]), rel=1e-6)
