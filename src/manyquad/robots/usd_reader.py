"""Read a robot ``.usda`` back: Newton's importer for the physics, ``manyquad:*`` attributes for the rest.

The leg geometry that the kernels use is read from the *imported Newton model* (joint frames and
the foot sphere's position), not from the attributes, so that our kinematics and the simulated
kinematics cannot disagree. Errors name the file and the prim or attribute at fault.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import newton
import numpy as np
import warp as wp
from pxr import Sdf, Tf, Usd

from manyquad.assets import ASSET_DIR, robot_names
from manyquad.control.constants import LEG_COUNT, LEG_NAMES
from manyquad.errors import ManyquadError
from manyquad.robots.authoring import (
    NAMESPACE,
    ROBOT_ATTRIBUTES,
    ROOT_PATH,
    USD_SCHEMA_VERSION,
    joint_label,
    leg_rows,
    link_names,
    usd_type,
)
from manyquad.robots.geometry import LegGeometry
from manyquad.robots.spec import (
    JOINT_NAMES,
    KNEE_DIRECTIONS,
    TABLES,
    PaperParams,
    SpecField,
    bound_error,
)

FRONT_LEFT, HIND_LEFT = LEG_NAMES.index("FL"), LEG_NAMES.index("HL")


class RobotUsdError(ManyquadError, ValueError):
    """A robot USD file lacks something the tool needs, or has an unexpected layout."""

    def __init__(self, path: str | Path, where: str, message: str):
        self.path = str(path)
        self.where = where
        super().__init__(f"{path}: {where}: {message}")


@dataclass(frozen=True, kw_only=True)
class RobotParams:
    """What the controller and the env need of one robot, as read from its USD file: the spec fields its robot prim
    carries (those declared with a ``usd`` attribute in :mod:`manyquad.robots.spec`; see there for meaning and
    units), by their spec names, and the per-leg ones per leg (FL, FR, HL, HR)."""

    name: str
    display_name: str
    morphology: int
    dof: int
    paper: PaperParams
    """The spec's ``[paper]`` table: the file carries all of it."""
    foot_radius: float
    """``[leg].foot_radius`` [m]."""
    knee_sign: np.ndarray
    """(4,) ``[joints].knee_front``/``knee_hind`` as signs: -1 knee backward (elbow-up), +1 forward."""
    nominal_q: np.ndarray
    """(4, joints_per_leg) ``[nominal].q_front``/``q_hind``, mirrored for the right legs [rad]."""
    nominal_base_z: float
    """``[nominal].base_z`` [m]."""
    max_torque: np.ndarray
    """(4, joints_per_leg) ``[joints].max_torque`` for each leg [N m]."""
    max_velocity: np.ndarray
    """(4, joints_per_leg) ``[joints].max_velocity`` for each leg [rad/s]."""
    sources: tuple[str, ...]
    estimated: tuple[str, ...]
    notes: str

    @property
    def joints_per_leg(self) -> int:
        return self.dof // LEG_COUNT


@dataclass(frozen=True)
class RobotAsset:
    """One robot imported from USD: its parameters, its single-robot Newton builder, its geometry."""

    path: Path
    params: RobotParams
    builder: newton.ModelBuilder
    """Holds the robot standing in its nominal pose; add it to a scene with ``add_world``."""
    geometry: LegGeometry
    """Leg vectors and joint limits read from the imported model."""
    joint_coords: np.ndarray
    """(4, joints_per_leg) indices of the leg joints in the builder's ``joint_q``."""
    joint_dofs: np.ndarray
    """(4, joints_per_leg) indices of the leg joints in the builder's ``joint_qd``."""
    foot_shapes: np.ndarray
    """(4,) shape index of each foot sphere."""
    base_shape: int

    @property
    def total_mass(self) -> float:
        return float(sum(self.builder.body_mass))


USD_SUFFIXES = (".usda", ".usd", ".usdc")
"""File endings that make a robot reference a path (``--robots my_robot.usda``) rather than a library name."""


def is_robot_file(ref: str) -> bool:
    """Whether a robot reference names a USD file (any path ending in :data:`USD_SUFFIXES`)."""
    return ref.lower().endswith(USD_SUFFIXES)


def robot_usd_path(ref: str, dirs: Sequence[str | Path] = ()) -> Path:
    """The USD file of a robot reference: a USD file's path, else a library robot's committed file, else
    ``<dir>/<ref>.usda`` in the first of ``dirs`` (a config's ``robot_dirs``) that holds one. The library comes
    first, so a folder cannot silently replace a library robot."""
    if is_robot_file(ref):
        return Path(ref).expanduser()
    library = ASSET_DIR / f"{ref}.usda"
    if library.is_file():
        return library
    for folder in dirs:
        path = Path(folder).expanduser() / f"{ref}.usda"
        if path.is_file():
            return path
    return library


def robot_stem(ref: str) -> str:
    """A robot reference as a file name: a USD file's stem (``my/robot.usda`` -> ``robot``), else the name."""
    return Path(ref).stem if is_robot_file(ref) else ref


def check_robot_ref(ref: str, dirs: Sequence[str | Path] = ()) -> None:
    """Raise a ``ValueError`` naming ``ref`` unless it is an existing USD file, a library robot, or a robot
    ``<ref>.usda`` in one of ``dirs``."""
    if is_robot_file(ref):
        if not robot_usd_path(ref).is_file():
            raise ValueError(f"robot file {ref!r} does not exist")
    elif not robot_usd_path(ref, dirs).is_file():
        known = ", ".join(robot_names())
        where = f"; nor {ref}.usda in {', '.join(str(d) for d in dirs)}" if dirs else ""
        raise ValueError(f"unknown robot {ref!r} (known: {known}{where}; or give the path of a robot .usda file)")


def library_robot_names() -> list[str]:
    return robot_names()


def _usd_error_detail(err: Exception) -> str:
    """The first quoted detail of a USD error ("file:line:col: Expected ...") without the C++ location."""
    for line in str(err).splitlines():
        if " : '" in line:
            return line.split(" : '", 1)[1].rstrip("'")
    return str(err).strip() or type(err).__name__


def _robot_prim(path: Path) -> tuple[Usd.Stage, Usd.Prim]:
    if not path.is_file():
        raise RobotUsdError(path, "<file>", "no such robot USD file")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as err:  # a syntax error: the parser's part of USD's message names the line
        raise RobotUsdError(path, "<stage>", f"not valid USD: {_usd_error_detail(err)}") from err
    if stage is None:
        raise RobotUsdError(path, "<stage>", "cannot be opened as USD")
    prim = stage.GetPrimAtPath(ROOT_PATH)
    if not prim or not prim.IsValid():
        raise RobotUsdError(path, ROOT_PATH, "missing robot prim")
    return stage, prim  # the prim is valid only while its stage lives


def _attribute(path: Path, prim: Usd.Prim, name: str, value_type: Sdf.ValueTypeName, required: bool) -> Any:
    """The value of ``manyquad:<name>`` (arrays as lists), checked for its type; None where it may be missing."""
    attr = prim.GetAttribute(f"{NAMESPACE}:{name}")
    where = f"{ROOT_PATH}.{NAMESPACE}:{name}"
    if not attr or not attr.HasAuthoredValue():
        if not required:
            return None
        raise RobotUsdError(path, where, "missing attribute")
    if attr.GetTypeName() != value_type:
        raise RobotUsdError(path, where, f"must be {value_type}, got {attr.GetTypeName()}")
    value = attr.Get()
    return list(value) if value_type.isArray else value


def read_spec_values(path: str | Path) -> dict[str, Any]:
    """The spec fields a robot USD file's robot prim carries (:data:`ROBOT_ATTRIBUTES`), checked: nested like
    ``dataclasses.asdict(spec)`` (top-level keys, then a dict per table), in the spec's form (a front/hind pair from
    its per-leg attribute's FL and HL rows, knee signs as directions); a missing optional field gets its default."""
    path = Path(path)
    _stage, prim = _robot_prim(path)
    version = _attribute(path, prim, "schemaVersion", Sdf.ValueTypeNames.Int, required=True)
    if version != USD_SCHEMA_VERSION:
        raise RobotUsdError(path, f"{ROOT_PATH}.{NAMESPACE}:schemaVersion", f"unsupported version {version}")
    raw = {  # a field with a default may be missing: authoring leaves out a field at its default
        name: _attribute(path, prim, name, usd_type(fields[0]), required=_required(fields[0]))
        for name, fields in ROBOT_ATTRIBUTES.items()
    }
    if raw["dof"] not in (12, 16):
        raise RobotUsdError(path, f"{ROOT_PATH}.{NAMESPACE}:dof", f"must be 12 or 16, got {raw['dof']}")
    joints_per_leg = raw["dof"] // LEG_COUNT
    values: dict[str, Any] = {table: {} for table in TABLES}

    def put(f: SpecField, value: Any) -> None:
        (values[f.table] if f.table else values)[f.name] = value

    for name, fields in ROBOT_ATTRIBUTES.items():
        where = f"{ROOT_PATH}.{NAMESPACE}:{name}"
        value = raw[name]
        if fields[0].schema.legs is not None:
            for f, field_value in _per_leg(path, where, fields, value, joints_per_leg).items():
                put(f, field_value)
            if not np.array_equal(leg_rows(values, fields).reshape(-1), value):
                raise RobotUsdError(path, where, "legs disagree with FL and HL (the right legs mirror the left ones)")
            continue
        f = fields[0]
        if value is None:
            value = f.default
        if f.type_name in ("float", "tuple[float, ...]") and not np.all(np.isfinite(value)):
            raise RobotUsdError(path, where, "must be finite")
        message = bound_error(f.schema.bound, value)
        if message is not None:
            raise RobotUsdError(path, where, message)
        put(f, tuple(value) if isinstance(value, list) else value)
    return values


def _required(f: SpecField) -> bool:
    """Whether the attribute of ``f`` must be in the file: per-leg attributes and fields without a default."""
    return f.schema.legs is not None or f.default is dataclasses.MISSING


def _per_leg(
    path: Path, where: str, fields: tuple[SpecField, ...], value: list[float], joints_per_leg: int
) -> dict[SpecField, Any]:
    """The fields of a per-leg attribute: FL's row for "all" and "front" fields, HL's for "hind" ones."""
    directions = all(f.type_name == "str" for f in fields)
    count = 1 if directions else joints_per_leg
    rows = np.asarray(value, dtype=np.float64)
    if rows.size != LEG_COUNT * count:
        raise RobotUsdError(path, where, f"must have {LEG_COUNT * count} entries")
    if not np.all(np.isfinite(rows)):
        raise RobotUsdError(path, where, "must be finite")
    rows = rows.reshape(LEG_COUNT, count)
    out: dict[SpecField, Any] = {}
    for f in fields:
        row = rows[HIND_LEFT if f.schema.legs == "hind" else FRONT_LEFT]
        if directions:
            direction = {sign: name for name, sign in KNEE_DIRECTIONS.items()}.get(float(row[0]))
            if direction is None:
                raise RobotUsdError(path, where, f"must hold signs -1 or +1, got {row[0]}")
            out[f] = direction
        else:
            message = bound_error(f.schema.bound, row.tolist())
            if message is not None:
                raise RobotUsdError(path, where, message)
            out[f] = tuple(float(v) for v in row)
    return out


def read_robot_params(path: str | Path) -> RobotParams:
    """The ``manyquad:*`` parameters of a robot USD file, checked."""
    v = read_spec_values(path)

    def per_leg(where: str) -> np.ndarray:
        """(4, k) rows of the per-leg attribute that carries the field ``where`` (``[joints].max_torque``)."""
        (fields,) = [fields for fields in ROBOT_ATTRIBUTES.values() if where in {f.where for f in fields}]
        return leg_rows(v, fields)

    return RobotParams(
        name=v["name"],
        display_name=v["display_name"],
        morphology=v["morphology"],
        dof=v["dof"],
        paper=PaperParams(**v["paper"]),
        foot_radius=v["leg"]["foot_radius"],
        knee_sign=per_leg("[joints].knee_front")[:, 0],
        nominal_q=per_leg("[nominal].q_front"),
        nominal_base_z=v["nominal"]["base_z"],
        max_torque=per_leg("[joints].max_torque"),
        max_velocity=per_leg("[joints].max_velocity"),
        sources=v["provenance"]["sources"],
        estimated=v["provenance"]["estimated"],
        notes=v["provenance"]["notes"],
    )


MASS_ATTRIBUTES = ("physics:mass", "physics:diagonalInertia")
"""Authored mass properties that must be positive and finite (Newton would replace bad ones silently)."""


def check_mass_properties(path: str | Path) -> None:
    """Every authored body mass [kg] and principal inertia [kg m^2] under the robot is positive and finite: a
    RobotUsdError naming the prim and attribute otherwise (before anything is built from the file)."""
    path = Path(path)
    stage, robot = _robot_prim(path)
    for prim in Usd.PrimRange(robot):
        for name in MASS_ATTRIBUTES:
            attr = prim.GetAttribute(name)
            if not attr or not attr.HasAuthoredValue():
                continue
            value = attr.Get()
            values = [float(value)] if name == "physics:mass" else [float(v) for v in value]
            if not all(math.isfinite(v) and v > 0.0 for v in values):
                shown = ", ".join(f"{v:.6g}" for v in values)
                raise RobotUsdError(path, f"{prim.GetPath()}.{name}", f"must be positive and finite, got {shown}")
    del stage  # the prims above live only as long as their stage


def load_robot_usd(path: str | Path, fixed_base_height: float | None = None) -> RobotAsset:
    """Import a robot USD file through ``ModelBuilder.add_usd`` and check its layout.

    ``fixed_base_height``: weld the base to the world at this height [m] (legs in the air, for
    tests of the control layer); by default the base floats, standing at its nominal height.
    """
    path = Path(path)
    params = read_robot_params(path)
    check_mass_properties(path)
    builder = newton.ModelBuilder()
    fixed = fixed_base_height is not None
    try:
        import_result = builder.add_usd(
            str(path),
            enable_self_collisions=False,
            floating=not fixed,
            xform=wp.transform((0.0, 0.0, fixed_base_height), wp.quat_identity()) if fixed else None,
            override_root_xform=fixed,
        )
    except Exception as err:  # the importer's own errors, with the file named
        raise RobotUsdError(path, "<import>", f"Newton's USD importer failed: {err}") from err
    n = params.joints_per_leg
    labels = list(builder.joint_label)
    expected = [f"{ROOT_PATH}/joints/{joint_label(leg, j)}" for leg in range(LEG_COUNT) for j in range(n)]
    revolute = [i for i, t in enumerate(builder.joint_type) if t == newton.JointType.REVOLUTE]
    found = [labels[i] for i in revolute]
    if found != expected:
        missing = sorted(set(expected) - set(found))
        extra = sorted(set(found) - set(expected))
        raise RobotUsdError(
            path,
            "joints",
            f"unexpected joint layout: expected {len(expected)} revolute joints named <LEG>_<joint> "
            f"(LEG in {LEG_NAMES}, joint in {JOINT_NAMES[:n]}) in that order; missing {missing}, unexpected {extra}",
        )
    root_type = newton.JointType.FIXED if fixed else newton.JointType.FREE
    if len(labels) != len(expected) + 1 or builder.joint_type[0] != root_type:
        raise RobotUsdError(path, "joints", "expected one floating base (free joint) and the leg joints only")

    body_of = {label: i for i, label in enumerate(builder.body_label)}
    links = link_names(params.dof)
    vectors = {k: np.zeros((LEG_COUNT, 3)) for k in ("hip_pos", "abd_offset", "thigh", "calf", "foot")}
    vector_of_joint = ("hip_pos", "abd_offset", "thigh", "calf")  # joint j sits at the end of this vector
    coords = np.zeros((LEG_COUNT, n), dtype=np.int32)
    dofs = np.zeros((LEG_COUNT, n), dtype=np.int32)
    lower = np.zeros((LEG_COUNT, n))
    upper = np.zeros((LEG_COUNT, n))
    foot_shapes = np.zeros(LEG_COUNT, dtype=np.int32)
    for leg in range(LEG_COUNT):
        parent = f"{ROOT_PATH}/base"
        for j in range(n):
            ji = revolute[leg * n + j]
            where = expected[leg * n + j]
            child = f"{ROOT_PATH}/{LEG_NAMES[leg]}_{links[j]}"
            if builder.joint_parent[ji] != body_of.get(parent) or builder.joint_child[ji] != body_of.get(child):
                raise RobotUsdError(path, where, f"must connect {parent} to {child}")
            axis = np.asarray(builder.joint_axis[builder.joint_qd_start[ji]], dtype=np.float64)
            want = np.array([1.0, 0.0, 0.0]) if j == 0 else np.array([0.0, 1.0, 0.0])
            if not np.allclose(axis, want, atol=1e-6):
                raise RobotUsdError(path, where, f"axis must be {want.tolist()}, got {axis.tolist()}")
            x_p, x_c = builder.joint_X_p[ji], builder.joint_X_c[ji]
            if not (_is_pure_translation(x_p) and _is_pure_translation(x_c) and np.allclose(x_c[:3], 0, atol=1e-7)):
                raise RobotUsdError(path, where, "joint frames must be aligned with the base at zero angles")
            vectors[vector_of_joint[j]][leg] = np.asarray(x_p[:3], dtype=np.float64)
            coords[leg, j] = builder.joint_q_start[ji]
            dofs[leg, j] = builder.joint_qd_start[ji]
            lower[leg, j] = builder.joint_limit_lower[dofs[leg, j]]
            upper[leg, j] = builder.joint_limit_upper[dofs[leg, j]]
            parent = child
        foot_path = f"{parent}/foot"
        shape = import_result["path_shape_map"].get(foot_path)
        if shape is None:
            raise RobotUsdError(path, foot_path, "missing foot sphere")
        foot_shapes[leg] = shape
        vectors["calf" if n == 3 else "foot"][leg] = np.asarray(builder.shape_transform[shape][:3], dtype=np.float64)
    base_shape = import_result["path_shape_map"].get(f"{ROOT_PATH}/base/collision")
    if base_shape is None:
        raise RobotUsdError(path, f"{ROOT_PATH}/base/collision", "missing base collision box")

    geometry = LegGeometry(
        **vectors,
        segments=np.full(LEG_COUNT, 3 if n == 4 else 2, dtype=np.int32),
        knee_sign=params.knee_sign.copy(),
        joint_lower=lower,
        joint_upper=upper,
    )
    _set_standing_pose(builder, params, coords, floating=not fixed)
    return RobotAsset(
        path=path,
        params=params,
        builder=builder,
        geometry=geometry,
        joint_coords=coords,
        joint_dofs=dofs,
        foot_shapes=foot_shapes,
        base_shape=int(base_shape),
    )


def _is_pure_translation(x) -> bool:
    q = np.asarray(x[3:7], dtype=np.float64)
    return bool(np.allclose(np.abs(q), [0.0, 0.0, 0.0, 1.0], atol=1e-6))


def _set_standing_pose(builder: newton.ModelBuilder, params: RobotParams, coords: np.ndarray, floating: bool) -> None:
    """Initial state: base at the nominal height, level, joints at the nominal pose (targets too)."""
    if floating:
        builder.joint_q[0:7] = [0.0, 0.0, params.nominal_base_z, 0.0, 0.0, 0.0, 1.0]
    for leg in range(LEG_COUNT):
        for j in range(params.joints_per_leg):
            builder.joint_q[coords[leg, j]] = float(params.nominal_q[leg, j])
