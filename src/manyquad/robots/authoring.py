"""Write a robot spec as a USD articulation that Newton's importer reads (``ModelBuilder.add_usd``).

Layout of every file (the loader checks it):

- ``/Robot``: ``UsdPhysics.ArticulationRootAPI``, self-collision off, and the robot's parameters
  as ``manyquad:*`` custom attributes (:data:`ROBOT_ATTRIBUTES`: the spec fields declared with a ``usd``
  attribute in :mod:`manyquad.robots.spec`), so that the file alone carries everything the tool needs.
- Bodies, flat siblings under ``/Robot``: ``base``, then per leg ``<LEG>_hip``, ``<LEG>_thigh``,
  ``<LEG>_calf`` (and ``<LEG>_foot`` on 16-joint robots), LEG in FL, FR, HL, HR. Each body's
  origin is its parent joint; all frames are aligned with the base at zero joint angles.
- Collision shapes: a box on the base, capsules on thigh, calf (and foot segment), a sphere
  ``foot`` at the foot centre on the last link. The abduction link carries mass only.
- Joints ``/Robot/joints/<LEG>_<joint>``, joint in ``abd`` (about +x), ``hip``, ``knee``,
  ``ankle`` (about +y): revolute, limits in degrees, an ``angular`` drive holding the nominal
  pose with the robot's Kp/Kd and torque limit, ``newton:armature``.

The robot is placed with straight legs standing on z = 0, so a USD viewer shows it upright.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import newton_usd_schemas  # noqa: F401  (registers Newton's schemas: their attributes are then not "custom")
import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics

from manyquad.control.constants import LEG_COUNT, LEG_NAMES
from manyquad.files import write_text
from manyquad.robots import inertia
from manyquad.robots.spec import (
    FRONT_LEGS,
    JOINT_NAMES,
    KNEE_DIRECTIONS,
    LEFT_LEGS,
    SPEC_FIELDS,
    RobotSpec,
    SpecField,
)

USD_SCHEMA_VERSION = 1
ROOT_PATH = "/Robot"
NAMESPACE = "manyquad"

USD_TYPES = {
    "str": Sdf.ValueTypeNames.String,
    "int": Sdf.ValueTypeNames.Int,
    "float": Sdf.ValueTypeNames.Double,
    "tuple[str, ...]": Sdf.ValueTypeNames.StringArray,
    "tuple[float, ...]": Sdf.ValueTypeNames.DoubleArray,
}
"""A robot-prim attribute's USD type by its spec field's annotation; per-leg attributes are ``double[]``."""


def _robot_attributes() -> dict[str, tuple[SpecField, ...]]:
    attributes: dict[str, list[SpecField]] = {}
    for f in SPEC_FIELDS:
        if f.schema.usd is not None:
            attributes.setdefault(f.schema.usd, []).append(f)
    return {name: tuple(fields) for name, fields in attributes.items()}


ROBOT_ATTRIBUTES: dict[str, tuple[SpecField, ...]] = _robot_attributes()
"""The robot prim's attributes ``manyquad:<name>`` and the spec fields each carries (one, or a per-leg front/hind
pair), from the spec's declaration (``schema(usd=...)`` in :mod:`manyquad.robots.spec`), in spec order. The prim
also carries ``manyquad:schemaVersion`` (:data:`USD_SCHEMA_VERSION`)."""


def usd_type(f: SpecField) -> Sdf.ValueTypeName:
    """The USD type of the attribute that carries ``f``."""
    if f.schema.legs is not None:
        return Sdf.ValueTypeNames.DoubleArray
    if f.type_name not in USD_TYPES:
        raise TypeError(f"{f.where}: no USD type for a {f.type_name} attribute (add one to USD_TYPES)")
    return USD_TYPES[f.type_name]


def leg_rows(values: Mapping[str, Any], fields: tuple[SpecField, ...]) -> np.ndarray:
    """(4, k) values of a per-leg attribute, legs FL, FR, HL, HR, from its fields' values in ``values`` (a spec as
    nested mapping, ``dataclasses.asdict(spec)``): the layout :attr:`Schema.legs` describes."""
    by_legs = {f.schema.legs: f.get(values) for f in fields}
    rows = []
    for leg in range(LEG_COUNT):
        pair = "all" not in by_legs
        value = by_legs["all"] if not pair else by_legs["front" if leg in FRONT_LEGS else "hind"]
        if isinstance(value, str):
            rows.append([KNEE_DIRECTIONS[value]])
            continue
        row = [float(v) for v in value]
        if pair and leg not in LEFT_LEGS:  # joint angles: the right legs negate the abduction
            row[0] = -row[0]
        rows.append(row)
    return np.array(rows, dtype=np.float64)


def usd_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """The robot prim's ``manyquad:*`` attribute values of a spec given as nested mapping (``dataclasses.asdict``):
    name -> value, lists for arrays. A field at its default is left out: the reader gives the default back."""
    out: dict[str, Any] = {}
    for name, fields in ROBOT_ATTRIBUTES.items():
        f = fields[0]
        value = f.get(values)
        if f.schema.legs is not None:
            out[name] = leg_rows(values, fields).reshape(-1).tolist()
        elif value != f.default:
            out[name] = list(value) if isinstance(value, tuple) else value
    return out


THIGH_RADIUS_FRACTION = 0.08
"""Capsule radius as a fraction of the link length (thigh capped at 1.5 foot radii)."""


def link_names(dof: int) -> tuple[str, ...]:
    return ("hip", "thigh", "calf", "foot")[: 3 if dof == 12 else 4]


def joint_label(leg: int, joint: int) -> str:
    """The documented joint name, e.g. ``FL_knee``."""
    return f"{LEG_NAMES[leg]}_{JOINT_NAMES[joint]}"


def straight_leg_height(spec: RobotSpec) -> float:
    """Base height with all joints at zero and the lowest foot on the ground [m]."""
    zeros = np.zeros(spec.joints_per_leg)
    return float(-min(spec.foot_position_base(i, zeros)[2] for i in range(LEG_COUNT)) + spec.leg.foot_radius)


def author_stage(spec: RobotSpec) -> Usd.Stage:
    """Build the robot's USD stage in memory."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, ROOT_PATH)
    stage.SetDefaultPrim(root.GetPrim())
    root_prim = root.GetPrim()
    UsdPhysics.ArticulationRootAPI.Apply(root_prim)
    root_prim.AddAppliedSchema("NewtonArticulationRootAPI")
    root_prim.CreateAttribute("newton:selfCollisionEnabled", Sdf.ValueTypeNames.Bool).Set(False)
    root_prim.SetDocumentation(f"{spec.display_name}, authored by manyquad from {spec.source}")
    version = root_prim.CreateAttribute(f"{NAMESPACE}:schemaVersion", Sdf.ValueTypeNames.Int, custom=True)
    version.Set(USD_SCHEMA_VERSION)
    for name, value in usd_values(dataclasses.asdict(spec)).items():
        value_type = usd_type(ROBOT_ATTRIBUTES[name][0])
        root_prim.CreateAttribute(f"{NAMESPACE}:{name}", value_type, custom=True).Set(value)

    origin = np.array([0.0, 0.0, straight_leg_height(spec)])
    base_props = inertia.box(spec.base.mass, np.array(spec.base.box), np.array(spec.base.box_offset))
    base = _body(stage, "base", origin, base_props)
    cube = UsdGeom.Cube.Define(stage, f"{base}/collision")
    cube.CreateSizeAttr(1.0)
    cube.AddTranslateOp().Set(Gf.Vec3d(*spec.base.box_offset))
    cube.AddScaleOp().Set(Gf.Vec3f(*spec.base.box))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())

    for leg in range(LEG_COUNT):
        _author_leg(stage, spec, leg, origin, base)
    return stage


def _author_leg(stage: Usd.Stage, spec: RobotSpec, leg: int, origin: np.ndarray, base: str) -> None:
    v = spec.leg_vectors(leg)
    r_foot = spec.leg.foot_radius
    three_segments = spec.dof == 16
    lengths = {k: math.hypot(v[k][0], v[k][2]) for k in ("thigh", "calf", "foot")}
    r_thigh = min(THIGH_RADIUS_FRACTION * lengths["thigh"], 1.5 * r_foot)
    r_calf = min(THIGH_RADIUS_FRACTION * lengths["calf"], r_foot)
    r_seg = min(THIGH_RADIUS_FRACTION * lengths["foot"], r_foot)

    # (link, its vector to the next joint or foot, mass properties, capsule radius)
    leg_mass = spec.leg
    last = "foot" if three_segments else "calf"
    links = [
        ("hip", v["abd_offset"], inertia.rod(leg_mass.hip_mass, np.zeros(3), v["abd_offset"], r_thigh), None),
        ("thigh", v["thigh"], inertia.rod(leg_mass.thigh_mass, np.zeros(3), v["thigh"], r_thigh), r_thigh),
        ("calf", v["calf"], inertia.rod(leg_mass.calf_mass, np.zeros(3), v["calf"], r_calf), r_calf),
    ]
    if three_segments:
        if leg_mass.foot_segment_mass is None:  # the spec loader requires it for 16 joints
            raise ValueError(f"{spec.name}: a 16-joint robot needs [leg].foot_segment_mass")
        links.append(("foot", v["foot"], inertia.rod(leg_mass.foot_segment_mass, np.zeros(3), v["foot"], r_seg), r_seg))
    name, vec, props, radius = links[-1]
    links[-1] = (name, vec, inertia.combine(props, inertia.sphere(leg_mass.foot_mass, vec, r_foot)), radius)

    parent, parent_pos = base, origin
    pos = origin + v["hip_pos"]
    q_nominal = spec.nominal_q(leg)
    limits = spec.joint_limits(leg)
    for j, (link, vec, props, radius) in enumerate(links):
        body = _body(stage, f"{LEG_NAMES[leg]}_{link}", pos, props)
        if radius is not None:
            # The last capsule stops one foot radius short of the foot centre, so that the foot touches first.
            trim = r_foot if link == last else 0.0
            _capsule(stage, f"{body}/collision", vec, radius, trim)
        _revolute(stage, spec, leg, j, parent, body, pos - parent_pos, limits[j], q_nominal[j])
        parent, parent_pos = body, pos
        pos = pos + vec
    sphere = UsdGeom.Sphere.Define(stage, f"{parent}/foot")
    sphere.CreateRadiusAttr(r_foot)
    sphere.AddTranslateOp().Set(Gf.Vec3d(*links[-1][1]))
    UsdPhysics.CollisionAPI.Apply(sphere.GetPrim())


def _body(stage: Usd.Stage, name: str, world_pos: np.ndarray, props: inertia.MassProperties) -> str:
    path = f"{ROOT_PATH}/{name}"
    xform = UsdGeom.Xform.Define(stage, path)
    xform.AddTranslateOp().Set(Gf.Vec3d(*world_pos))
    prim = xform.GetPrim()
    UsdPhysics.RigidBodyAPI.Apply(prim)
    mass_api = UsdPhysics.MassAPI.Apply(prim)
    diag, axes = props.principal()
    mass_api.CreateMassAttr(props.mass)
    mass_api.CreateCenterOfMassAttr(Gf.Vec3f(*props.com))
    mass_api.CreateDiagonalInertiaAttr(Gf.Vec3f(*diag))
    rot = Gf.Matrix3d(*axes.T.flatten().tolist())  # rows of Gf matrices are the principal axes
    mass_api.CreatePrincipalAxesAttr(Gf.Quatf(rot.ExtractRotation().GetQuat()))
    return path


def _capsule(stage: Usd.Stage, path: str, vec: np.ndarray, radius: float, trim: float) -> None:
    """Capsule from the body origin along ``vec``, its far end ``trim`` short of the vector's tip."""
    length = float(np.linalg.norm(vec))
    axis = vec / length
    span = length - trim
    radius = min(radius, 0.45 * span)
    capsule = UsdGeom.Capsule.Define(stage, path)
    capsule.CreateAxisAttr("Z")
    capsule.CreateRadiusAttr(radius)
    capsule.CreateHeightAttr(span - 2.0 * radius)  # the cylinder part; the caps add one radius each
    capsule.AddTranslateOp().Set(Gf.Vec3d(*(0.5 * span * axis)))
    rotation = Gf.Rotation(Gf.Vec3d(0.0, 0.0, 1.0), Gf.Vec3d(*axis))
    capsule.AddOrientOp().Set(Gf.Quatf(rotation.GetQuat()))
    UsdPhysics.CollisionAPI.Apply(capsule.GetPrim())


def _revolute(
    stage: Usd.Stage,
    spec: RobotSpec,
    leg: int,
    joint: int,
    parent: str,
    child: str,
    offset: np.ndarray,
    limits: np.ndarray,
    q_nominal: float,
) -> None:
    rev = UsdPhysics.RevoluteJoint.Define(stage, f"{ROOT_PATH}/joints/{joint_label(leg, joint)}")
    rev.CreateBody0Rel().SetTargets([parent])
    rev.CreateBody1Rel().SetTargets([child])
    rev.CreateLocalPos0Attr(Gf.Vec3f(*offset))
    rev.CreateLocalRot0Attr(Gf.Quatf(1.0, 0.0, 0.0, 0.0))
    rev.CreateLocalPos1Attr(Gf.Vec3f(0.0, 0.0, 0.0))
    rev.CreateLocalRot1Attr(Gf.Quatf(1.0, 0.0, 0.0, 0.0))
    rev.CreateAxisAttr("X" if joint == 0 else "Y")
    rev.CreateLowerLimitAttr(math.degrees(limits[0]))  # UsdPhysics revolute limits are in degrees
    rev.CreateUpperLimitAttr(math.degrees(limits[1]))
    prim = rev.GetPrim()
    drive = UsdPhysics.DriveAPI.Apply(prim, "angular")  # Newton reads only the "angular" instance
    drive.CreateTypeAttr("force")
    drive.CreateStiffnessAttr(spec.paper.kp * math.pi / 180.0)  # drive gains are per degree
    drive.CreateDampingAttr(spec.paper.kd * math.pi / 180.0)
    drive.CreateMaxForceAttr(spec.joints.max_torque[joint])
    drive.CreateTargetPositionAttr(math.degrees(q_nominal))
    prim.AddAppliedSchema("NewtonJointAPI")
    prim.CreateAttribute("newton:armature", Sdf.ValueTypeNames.Float).Set(spec.joints.armature[joint])
    prim.CreateAttribute("newton:velocityLimit", Sdf.ValueTypeNames.Float).Set(
        math.degrees(spec.joints.max_velocity[joint])  # deg/s for revolute joints
    )


def usda_text(spec: RobotSpec) -> str:
    """The robot's ``.usda`` file content (deterministic: a test compares it with the committed file)."""
    stage = author_stage(spec)  # keep the stage alive: its layer is only weakly referenced
    return stage.GetRootLayer().ExportToString()


def write_usda(spec: RobotSpec, path: str | Path) -> Path:
    return write_text(path, usda_text(spec))
