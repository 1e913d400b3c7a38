"""Typed robot specs: one TOML file per robot, validated on load.

A spec holds the numbers of ``../shared/robots/reference_params.toml`` for one robot, grouped in
tables (``[paper]``, ``[base]``, ``[leg]``, ``[joints]``, ``[nominal]``, ``[provenance]``). Leg
vectors are given for the front-left leg at zero joint angles (leg straight down) in the base
frame; the other legs follow by mirroring (:meth:`RobotSpec.leg_geometry`). SI units throughout.

The dataclasses below are the robot's one schema: each field declares its name, type, default, meaning and unit,
and (``field(metadata=schema(...))``) its range and its attribute in a robot USD file. The loader here, USD
authoring and reading (``robots/authoring.py``, ``robots/usd_reader.py``), the importer's spec writer and the
field reference (``docs/robot_spec_fields.md``) iterate that declaration (:data:`SPEC_FIELDS`).

Every error names the file and the field: ``a1.toml: [paper].h: ...``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypedDict

import numpy as np

from manyquad.assets import SPEC_DIR
from manyquad.control.constants import LEG_COUNT
from manyquad.errors import ManyquadError
from manyquad.robots.geometry import LegGeometry
from manyquad.robots.stride_check import MAX_MISSED_FRACTION, describe, stride_reach

FRONT_LEGS = (0, 1)
LEFT_LEGS = (0, 2)

# The leg-joint names, in kinematic order; 12-joint robots use the first three.
JOINT_NAMES = ("abd", "hip", "knee", "ankle")

KNEE_DIRECTIONS = {"backward": -1.0, "forward": 1.0}
"""Knee (and ankle) apex direction -> sign of the joint angle on that branch ("elbow-up" = backward)."""


# Each morphology fixes the DoF per leg and the knee directions (front, hind).
class Morphology(TypedDict):
    dof: int
    knee: tuple[str, str]
    """Knee direction of the front and hind legs."""


MORPHOLOGIES: dict[int, Morphology] = {
    1: {"dof": 12, "knee": ("backward", "backward")},
    2: {"dof": 12, "knee": ("backward", "forward")},
    3: {"dof": 16, "knee": ("backward", "forward")},
}

REACH_MARGIN = 0.95
"""The paper's height h must stay below this fraction of the leg's reach within its knee limits."""

STANDING_HEIGHT_TOLERANCE = 0.10
"""The nominal base height must agree with forward kinematics of the nominal pose within this fraction."""


class SpecError(ManyquadError, ValueError):
    """A robot spec is malformed. The message names the file and the field."""

    def __init__(self, source: str, field_name: str, message: str):
        self.source = source
        self.field = field_name
        super().__init__(f"{source}: {field_name}: {message}")


# ---------------------------------------------------------------------------------------------
# The schema: what a spec field declares beyond its dataclass field (name, type, default) and its docstring (meaning,
# unit). Its TOML key is its name, in the table of its class (TABLES).

Bound = Literal["positive", "non-negative"]
Legs = Literal["all", "front", "hind"]


@dataclass(frozen=True)
class Schema:
    """What a spec field declares beyond its name, type, default and docstring."""

    bound: Bound | None = None
    """The value (each entry of a list) must be > 0 ("positive") or >= 0 ("non-negative")."""
    usd: str | None = None
    """The robot prim's attribute ``manyquad:<usd>`` that carries the field in a robot USD file; None: the file
    carries it in its physics prims only (geometry, masses, limits, armature), or not at all."""
    legs: Legs | None = None
    """A per-leg attribute: one value, or one row of joint values, per leg (FL, FR, HL, HR). "all": every leg has
    the field's value; "front"/"hind": the front (hind) legs have this field's value, the other two legs that of the
    field declared with the same attribute and the other of "front"/"hind". In such a pair, joint angles negate the
    abduction on the right legs (:meth:`RobotSpec.nominal_q`) and knee directions are written as their signs
    (:data:`KNEE_DIRECTIONS`). The reader takes a field back from FL's row ("all", "front") or HL's ("hind")."""


def schema(*, bound: Bound | None = None, usd: str | None = None, legs: Legs | None = None) -> dict[str, Schema]:
    """The metadata of a spec field: ``h: float = field(metadata=schema(bound="positive", usd="pattern:height"))``."""
    return {"schema": Schema(bound=bound, usd=usd, legs=legs)}


POSITIVE = schema(bound="positive")
NON_NEGATIVE = schema(bound="non-negative")


@dataclass(frozen=True, kw_only=True)
class PaperParams:
    """The paper's Table I for one robot, in SI units; fixed during training."""

    mass: float = field(metadata=schema(bound="positive", usd="paperMass"))
    """Robot mass the paper reports [kg]."""
    h: float = field(metadata=schema(bound="positive", usd="pattern:height"))
    """Nominal height: hip-pitch axis to foot-sphere centre [m]."""
    step_length: float = field(metadata=schema(bound="positive", usd="pattern:stepLength"))
    """Nominal step length L_step [m]."""
    clearance: float = field(metadata=schema(bound="positive", usd="pattern:clearance"))
    """Maximum foot clearance in swing L_clrnc [m]."""
    penetration: float = field(metadata=schema(bound="non-negative", usd="pattern:penetration"))
    """Maximum ground penetration in stance L_pntr [m]."""
    x_offset: float = field(metadata=schema(bound="non-negative", usd="pattern:xOffset"))
    """Outward x offset of the oscillation's centre x_off [m] (+ front legs, - hind legs)."""
    kp: float = field(metadata=schema(bound="positive", usd="gains:kp"))
    """Joint stiffness [N m/rad]."""
    kd: float = field(metadata=schema(bound="positive", usd="gains:kd"))
    """Joint damping [N m s/rad]."""


@dataclass(frozen=True, kw_only=True)
class BaseParams:
    mass: float = field(metadata=POSITIVE)
    """Base (trunk) mass [kg]."""
    box: tuple[float, float, float] = field(metadata=POSITIVE)
    """Collision and inertia box, full extents (x, y, z) [m]."""
    box_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Box centre in the base frame [m]; also the base's centre of mass."""


@dataclass(frozen=True, kw_only=True)
class LegParams:
    """Front-left leg at zero joint angles, in the base frame [m]; masses [kg]."""

    hip_pos: tuple[float, float, float]
    """Abduction (HAA) joint position."""
    abd_offset: tuple[float, float, float]
    """HAA -> hip-pitch (HFE) joint."""
    thigh: tuple[float, float, float]
    """HFE -> knee (KFE) joint."""
    calf: tuple[float, float, float]
    """KFE -> foot-sphere centre (12-DoF) or KFE -> ankle (16-DoF)."""
    foot: tuple[float, float, float] | None = None
    """Ankle -> foot-sphere centre (16-DoF robots only)."""
    hind_mirror_x: bool
    """Hind legs negate the x of abd/thigh/calf/foot vectors (not only of hip_pos)."""
    foot_radius: float = field(metadata=schema(bound="positive", usd="footRadius"))
    """Foot-sphere radius [m]."""
    hip_mass: float = field(metadata=POSITIVE)
    """Hip link (HAA -> HFE) mass [kg]."""
    thigh_mass: float = field(metadata=POSITIVE)
    """Thigh link (HFE -> KFE) mass [kg]."""
    calf_mass: float = field(metadata=POSITIVE)
    """Calf link (KFE -> foot, or -> ankle) mass [kg]."""
    foot_segment_mass: float | None = field(default=None, metadata=POSITIVE)
    """Mass of the foot segment between ankle and foot (16-DoF robots only)."""
    foot_mass: float = field(metadata=NON_NEGATIVE)
    """Foot-sphere mass, lumped into the last link (the calf, or the foot segment)."""


@dataclass(frozen=True, kw_only=True)
class JointParams:
    """Joint limits (left legs, rad), and per-joint [abd, hip, knee(, ankle)] actuator limits."""

    abd_limits: tuple[float, float]
    """Abduction (HAA) range of the left legs [rad]; the right legs mirror it."""
    hip_limits_front: tuple[float, float]
    """Hip-pitch (HFE) range of the front legs [rad]."""
    hip_limits_hind: tuple[float, float]
    """Hip-pitch (HFE) range of the hind legs [rad]."""
    knee_limits_front: tuple[float, float]
    """Knee (KFE) range of the front legs [rad] (< 0: knee back)."""
    knee_limits_hind: tuple[float, float]
    """Knee (KFE) range of the hind legs [rad]."""
    ankle_limits_front: tuple[float, float] | None = None
    """Ankle range of the front legs [rad] (16-DoF robots only)."""
    ankle_limits_hind: tuple[float, float] | None = None
    """Ankle range of the hind legs [rad] (16-DoF robots only)."""
    max_torque: tuple[float, ...] = field(metadata=schema(bound="positive", usd="joint:maxTorque", legs="all"))
    """Torque limit per leg joint [N m]."""
    max_velocity: tuple[float, ...] = field(metadata=schema(bound="positive", usd="joint:maxVelocity", legs="all"))
    """Velocity limit per leg joint [rad/s]."""
    armature: tuple[float, ...] = field(metadata=NON_NEGATIVE)
    """Reflected rotor inertia per leg joint [kg m^2] (keeps explicit PD stable on light links)."""
    knee_front: str = field(metadata=schema(usd="kneeSign", legs="front"))
    """Knee apex direction of the front legs: "backward" (knee < 0, elbow-up) or "forward"."""
    knee_hind: str = field(metadata=schema(usd="kneeSign", legs="hind"))
    """Knee apex direction of the hind legs: "backward" or "forward" (morphology 2: forward)."""
    ankle_front: str | None = None
    """Ankle apex direction of the front legs (16-DoF robots only): "backward" or "forward"."""
    ankle_hind: str | None = None
    """Ankle apex direction of the hind legs (16-DoF robots only)."""


@dataclass(frozen=True, kw_only=True)
class NominalPose:
    q_front: tuple[float, ...] = field(metadata=schema(usd="nominal:jointQ", legs="front"))
    """Standing joint angles of the front-left leg [rad]."""
    q_hind: tuple[float, ...] = field(metadata=schema(usd="nominal:jointQ", legs="hind"))
    """Standing joint angles of the hind-left leg [rad]."""
    base_z: float = field(metadata=schema(bound="positive", usd="nominal:baseZ"))
    """Base height when standing in this pose [m]."""
    origin: str
    """Where the pose comes from (a source, or derived by IK at the paper's h)."""


@dataclass(frozen=True, kw_only=True)
class Provenance:
    sources: tuple[str, ...] = field(metadata=schema(usd="provenance:sources"))
    """Where the numbers come from (repository@commit:path, paper tables, datasheets)."""
    estimated: tuple[str, ...] = field(metadata=schema(usd="provenance:estimated"))
    """Fields that are estimates, not read from a source: kept visible for every user of the spec."""
    notes: str = field(default="", metadata=schema(usd="provenance:notes"))
    """Free text: decisions and caveats of this spec."""
    leg_scale_applied: float = field(default=1.0, metadata=POSITIVE)
    """Leg vectors already scaled by this factor from the source (LittleDog: 1.25)."""


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    name: str = field(metadata=schema(usd="name"))
    """Identifier: lower case, the file's stem (``a1``)."""
    display_name: str = field(metadata=schema(usd="displayName"))
    """Human-readable name (``Unitree A1``)."""
    morphology: int = field(metadata=schema(usd="morphology"))
    """1: 3-DoF legs, knees back; 2: front knees back, hind knees forward (ANYmal's X); 3: 4-DoF legs."""
    dof: int = field(metadata=schema(usd="dof"))
    """Leg joints in all: 12 (morphologies 1 and 2) or 16 (morphology 3)."""
    paper: PaperParams
    base: BaseParams
    leg: LegParams
    joints: JointParams
    nominal: NominalPose
    provenance: Provenance
    source: str = field(default="<memory>", compare=False)
    """The file it was read from (for error messages; not a TOML key)."""

    @property
    def joints_per_leg(self) -> int:
        return self.dof // LEG_COUNT

    @property
    def segments(self) -> int:
        return 3 if self.dof == 16 else 2

    @property
    def total_mass(self) -> float:
        leg = self.leg
        per_leg = leg.hip_mass + leg.thigh_mass + leg.calf_mass + leg.foot_mass + (leg.foot_segment_mass or 0.0)
        return self.base.mass + LEG_COUNT * per_leg

    def leg_vectors(self, leg: int) -> dict[str, np.ndarray]:
        """The kinematic vectors of one leg (0..3), mirrored from the front-left leg."""
        hind = leg not in FRONT_LEGS
        right = leg not in LEFT_LEGS
        out = {}
        for key in ("hip_pos", "abd_offset", "thigh", "calf", "foot"):
            value = getattr(self.leg, key)
            v = np.zeros(3) if value is None else np.array(value, dtype=np.float64)
            if right:
                v[1] = -v[1]
            if hind and (key == "hip_pos" or self.leg.hind_mirror_x):
                v[0] = -v[0]
            out[key] = v
        return out

    def joint_limits(self, leg: int) -> np.ndarray:
        """(joints_per_leg, 2) limits [rad] of one leg; right legs mirror the abduction range."""
        j = self.joints
        front = leg in FRONT_LEGS
        lo, hi = j.abd_limits
        rows = [(lo, hi) if leg in LEFT_LEGS else (-hi, -lo)]
        rows.append(j.hip_limits_front if front else j.hip_limits_hind)
        rows.append(j.knee_limits_front if front else j.knee_limits_hind)
        if self.dof == 16:
            ankle = j.ankle_limits_front if front else j.ankle_limits_hind
            assert ankle is not None  # the loader requires ankle limits of a 16-joint spec
            rows.append(ankle)
        return np.array(rows, dtype=np.float64)

    def nominal_q(self, leg: int) -> np.ndarray:
        """Standing joint angles of one leg [rad]; right legs negate the abduction."""
        q = np.array(self.nominal.q_front if leg in FRONT_LEGS else self.nominal.q_hind, dtype=np.float64)
        if leg not in LEFT_LEGS:
            q[0] = -q[0]
        return q

    def knee_sign(self, leg: int) -> float:
        return KNEE_DIRECTIONS[self.joints.knee_front if leg in FRONT_LEGS else self.joints.knee_hind]

    def leg_geometry(self) -> LegGeometry:
        vecs = [self.leg_vectors(i) for i in range(LEG_COUNT)]
        limits = np.stack([self.joint_limits(i) for i in range(LEG_COUNT)])
        return LegGeometry(
            **{k: np.stack([v[k] for v in vecs]) for k in ("hip_pos", "abd_offset", "thigh", "calf", "foot")},
            segments=np.full(LEG_COUNT, self.segments, dtype=np.int32),
            knee_sign=np.array([self.knee_sign(i) for i in range(LEG_COUNT)]),
            joint_lower=limits[:, :, 0].copy(),
            joint_upper=limits[:, :, 1].copy(),
        )

    def foot_position_base(self, leg: int, q: np.ndarray) -> np.ndarray:
        """Forward kinematics in float64 [m]: foot-sphere centre in the base frame (validation, authoring)."""
        v = self.leg_vectors(leg)
        p = v["foot"]
        if self.dof == 16:
            p = _rot_y(q[3]) @ p
        p = _rot_y(q[1]) @ (v["thigh"] + _rot_y(q[2]) @ (v["calf"] + p))
        return v["hip_pos"] + _rot_x(q[0]) @ (v["abd_offset"] + p)

    def standing_height(self) -> float:
        """Base height at which the nominal pose puts the feet on the ground (mean over the legs) [m]."""
        feet_z = [self.foot_position_base(i, self.nominal_q(i))[2] for i in range(LEG_COUNT)]
        return float(-np.mean(feet_z) + self.leg.foot_radius)

    def reach(self, leg: int = 0) -> float:
        """Largest HFE -> foot distance in the sagittal plane allowed by the knee limits and branch [m]."""
        v = self.leg_vectors(leg)
        first = v["thigh"] + (v["foot"] if self.dof == 16 else 0.0)  # pantograph: foot parallel to thigh
        lo, hi = self.joint_limits(leg)[2]
        if self.knee_sign(leg) < 0:
            hi = min(hi, 0.0)
        else:
            lo = max(lo, 0.0)
        qk = np.linspace(lo, hi, 2001)
        c, s = np.cos(qk), np.sin(qk)
        cx, cz = v["calf"][0], v["calf"][2]
        x = first[0] + c * cx + s * cz
        z = first[2] - s * cx + c * cz
        return float(np.max(np.hypot(x, z)))


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


# ---------------------------------------------------------------------------------------------
# Parsing and validation


TABLES: dict[str, type] = {
    "paper": PaperParams,
    "base": BaseParams,
    "leg": LegParams,
    "joints": JointParams,
    "nominal": NominalPose,
    "provenance": Provenance,
}
"""Each table of a spec file and the dataclass it is read into, in file order."""


@dataclass(frozen=True)
class SpecField:
    """One key of a spec file: a field of :class:`RobotSpec` (``table == ""``) or of the class of one of its tables."""

    table: str
    field: dataclasses.Field

    @property
    def name(self) -> str:
        return self.field.name

    @property
    def where(self) -> str:
        """How messages name the field: ``[paper].h``, or ``name`` at the top level."""
        return f"[{self.table}].{self.name}" if self.table else self.name

    @property
    def type_name(self) -> str:
        """The annotation as written (this module defers annotations), e.g. ``tuple[float, ...]``."""
        return str(self.field.type)

    @property
    def schema(self) -> Schema:
        return self.field.metadata.get("schema", Schema())

    @property
    def default(self) -> Any:
        """The default value, or ``dataclasses.MISSING`` for a required field."""
        if self.field.default_factory is not dataclasses.MISSING:
            return self.field.default_factory()
        return self.field.default

    def get(self, values: Mapping[str, Any]) -> Any:
        """The field's value in a nested mapping of a spec: parsed TOML, or ``dataclasses.asdict(spec)``."""
        return (values[self.table] if self.table else values)[self.name]


SPEC_FIELDS: tuple[SpecField, ...] = (
    *(SpecField("", f) for f in dataclasses.fields(RobotSpec) if f.name not in TABLES and f.compare),
    *(SpecField(table, f) for table, cls in TABLES.items() for f in dataclasses.fields(cls)),
)
"""Every key of a spec file, in the order of the library's files: the top-level keys (not ``source``), then each
table's."""


def bound_error(bound: Bound | None, value: Any) -> str | None:
    """What breaks ``bound`` in ``value`` (a number or a list of numbers; None passes), or None if nothing does."""
    if bound is None or value is None:
        return None
    entries = value if isinstance(value, tuple | list) else (value,)
    if bound == "positive" and any(v <= 0.0 for v in entries):
        return f"must be positive, got {value}"
    if bound == "non-negative" and any(v < 0.0 for v in entries):
        return f"must not be negative, got {value}"
    return None


def _base_type(f: SpecField) -> str:
    """The annotation without ``| None`` (a field that may be None is the ankle's: 16-joint robots only)."""
    return f.type_name.removesuffix(" | None")


def _parse_table(source: str, table: str, cls: type, raw: Any) -> Any:
    if not isinstance(raw, dict):
        raise SpecError(source, f"[{table}]", "must be a table")
    fields = [f for f in SPEC_FIELDS if f.table == table]
    unknown = sorted(set(raw) - {f.name for f in fields})
    if unknown:
        known = ", ".join(f.name for f in fields)
        raise SpecError(source, f"[{table}].{unknown[0]}", f"unknown field (known: {known})")
    values = {}
    for f in fields:
        if f.name not in raw:
            if f.default is dataclasses.MISSING:
                raise SpecError(source, f.where, "missing required field")
            continue
        values[f.name] = _coerce(source, f.where, raw[f.name], f.type_name)
    return cls(**values)


def _coerce(source: str, where: str, value: Any, type_name: str) -> Any:
    """Check one TOML value against the dataclass field's annotation (given as a string)."""
    if value is None:
        return None
    if type_name.startswith("tuple[float"):
        if not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise SpecError(source, where, f"must be a list of numbers, got {value!r}")
        if any(not math.isfinite(v) for v in value):
            raise SpecError(source, where, "must be finite")
        return tuple(float(v) for v in value)
    if type_name.startswith("tuple[str"):
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise SpecError(source, where, "must be a list of strings")
        return tuple(value)
    if type_name.startswith("float"):
        if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
            raise SpecError(source, where, f"must be a finite number, got {value!r}")
        return float(value)
    if type_name.startswith("bool"):
        if not isinstance(value, bool):
            raise SpecError(source, where, f"must be true or false, got {value!r}")
        return value
    if type_name.startswith("str"):
        if not isinstance(value, str):
            raise SpecError(source, where, f"must be a string, got {value!r}")
        return value
    raise AssertionError(f"unhandled field type {type_name}")  # a programming error, not bad input


def spec_from_dict(raw: dict[str, Any], source: str = "<memory>") -> RobotSpec:
    """Build and validate a spec from parsed TOML; ``source`` names the file in errors."""
    top_level = [f for f in SPEC_FIELDS if not f.table]
    unknown = sorted(set(raw) - {f.name for f in top_level} - set(TABLES))
    if unknown:
        raise SpecError(source, unknown[0], "unknown field")
    for f in top_level:
        if f.name not in raw:
            raise SpecError(source, f.name, "missing required field")
    for f in top_level:
        value = raw[f.name]
        if f.type_name == "str" and (not isinstance(value, str) or not value):
            raise SpecError(source, f.name, "must be a non-empty string")
        if f.type_name == "int" and (not isinstance(value, int) or isinstance(value, bool)):
            raise SpecError(source, f.name, f"must be an integer, got {value!r}")
    tables = {}
    for table, cls in TABLES.items():
        if table not in raw:
            raise SpecError(source, f"[{table}]", "missing required table")
        tables[table] = _parse_table(source, table, cls, raw[table])
    spec = RobotSpec(**{f.name: raw[f.name] for f in top_level}, **tables, source=source)
    validate(spec)
    return spec


def validate(spec: RobotSpec) -> None:
    """Raise :class:`SpecError` naming the first field that breaks a rule."""
    src = spec.source
    if not spec.name.isidentifier() or spec.name != spec.name.lower():
        raise SpecError(src, "name", f"must be a lower-case identifier, got {spec.name!r}")
    if spec.morphology not in MORPHOLOGIES:
        raise SpecError(src, "morphology", f"must be one of {sorted(MORPHOLOGIES)}, got {spec.morphology}")
    morph = MORPHOLOGIES[spec.morphology]
    if spec.dof != morph["dof"]:
        raise SpecError(src, "dof", f"morphology {spec.morphology} has {morph['dof']} joints, got {spec.dof}")
    n = spec.joints_per_leg

    values = dataclasses.asdict(spec)
    _validate_shapes(spec, values, n)  # lengths first: the bounds index into the vectors
    _validate_bounds(spec, values)

    j = spec.joints
    for where, direction, expected in (
        ("[joints].knee_front", j.knee_front, morph["knee"][0]),
        ("[joints].knee_hind", j.knee_hind, morph["knee"][1]),
    ):
        if direction not in KNEE_DIRECTIONS:
            raise SpecError(src, where, f"must be 'backward' or 'forward', got {direction!r}")
        if direction != expected:
            raise SpecError(src, where, f"morphology {spec.morphology} needs {expected!r}, got {direction!r}")
    if spec.dof == 16:
        for where, ankle in (("[joints].ankle_front", j.ankle_front), ("[joints].ankle_hind", j.ankle_hind)):
            if ankle not in KNEE_DIRECTIONS:
                raise SpecError(src, where, f"must be 'backward' or 'forward', got {ankle!r}")

    for f in SPEC_FIELDS:
        lim = f.get(values)
        if _base_type(f) == "tuple[float, float]" and lim is not None and lim[0] >= lim[1]:
            raise SpecError(src, f.where, f"lower limit {lim[0]} must be below upper limit {lim[1]}")

    # The nominal pose lies inside the limits, on the knee branch of its leg.
    for leg, table_key in ((0, "q_front"), (2, "q_hind")):
        q, limits = spec.nominal_q(leg), spec.joint_limits(leg)
        for k in range(n):
            if not limits[k, 0] <= q[k] <= limits[k, 1]:
                raise SpecError(
                    src,
                    f"[nominal].{table_key}",
                    f"{JOINT_NAMES[k]} angle {q[k]:.4f} lies outside the joint limits "
                    f"[{limits[k, 0]:.4f}, {limits[k, 1]:.4f}]",
                )
        if q[2] * spec.knee_sign(leg) <= 0.0:
            raise SpecError(src, f"[nominal].{table_key}", f"knee angle {q[2]:.4f} is not on the knee branch")

    reach = min(spec.reach(leg) for leg in range(LEG_COUNT))
    if spec.paper.h > REACH_MARGIN * reach:
        raise SpecError(
            src,
            "[paper].h",
            f"h = {spec.paper.h:.4f} m is not reachable with margin: the leg reaches {reach:.4f} m within its "
            f"knee limits, and h must stay below {REACH_MARGIN:.0%} of that ({REACH_MARGIN * reach:.4f} m)",
        )

    reach_of_stride = stride_reach(spec.leg_geometry(), spec.paper)
    if reach_of_stride.missed_fraction > MAX_MISSED_FRACTION:
        raise SpecError(src, "[paper]", f"{describe(reach_of_stride)}: more than {MAX_MISSED_FRACTION:.0%}")

    height = spec.standing_height()
    if abs(height - spec.nominal.base_z) > STANDING_HEIGHT_TOLERANCE * spec.nominal.base_z:
        raise SpecError(
            src,
            "[nominal].base_z",
            f"{spec.nominal.base_z:.4f} m disagrees with the nominal pose, which stands at {height:.4f} m",
        )


def _validate_bounds(spec: RobotSpec, values: Mapping[str, Any]) -> None:
    """The ranges the fields declare (``schema(bound=...)``), and positive link lengths."""
    for f in SPEC_FIELDS:
        message = bound_error(f.schema.bound, f.get(values))
        if message is not None:
            raise SpecError(spec.source, f.where, message)
    for key in ("thigh", "calf", "foot"):
        vec = getattr(spec.leg, key)
        if vec is not None and math.hypot(vec[0], vec[2]) <= 0.0:
            raise SpecError(spec.source, f"[leg].{key}", f"link length (x-z norm) must be positive, got {vec}")


def _validate_shapes(spec: RobotSpec, values: Mapping[str, Any], n: int) -> None:
    """List lengths by annotation: 3-vectors, [lower, upper] pairs and per-joint lists (``tuple[float, ...]``, n
    entries); a field that may be None is the ankle's: 16-joint robots need it, 12-joint robots must not have it."""
    src = spec.source
    for f in SPEC_FIELDS:
        value, kind = f.get(values), _base_type(f)
        if value is None:
            continue
        if kind == "tuple[float, float, float]" and len(value) != 3:
            raise SpecError(src, f.where, f"must have 3 entries, got {len(value)}")
        if kind == "tuple[float, float]" and len(value) != 2:
            raise SpecError(src, f.where, f"must be [lower, upper], got {len(value)} entries")
        if kind == "tuple[float, ...]" and len(value) != n:
            raise SpecError(src, f.where, f"must have {n} entries for a {spec.dof}-joint robot")
    for f in SPEC_FIELDS:
        if f.type_name == _base_type(f):
            continue
        if spec.dof == 16 and f.get(values) is None:
            raise SpecError(src, f.where, "missing required field for a 16-joint robot")
        if spec.dof == 12 and f.get(values) is not None:
            raise SpecError(src, f.where, "only 16-joint robots have an ankle")


def load_spec(path: str | Path) -> RobotSpec:
    """Load and validate one robot spec from a TOML file."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(str(path), "<file>", "no such robot spec file")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SpecError(path.name, "<toml>", str(err)) from err
    spec = spec_from_dict(raw, source=path.name)
    if spec.name != path.stem:
        raise SpecError(path.name, "name", f"must match the file name {path.stem!r}, got {spec.name!r}")
    return spec


def load_all_specs(spec_dir: str | Path = SPEC_DIR) -> dict[str, RobotSpec]:
    """All specs of a folder, by name, in file-name order."""
    paths = sorted(Path(spec_dir).glob("*.toml"))
    if not paths:
        raise FileNotFoundError(f"no robot specs (*.toml) in {spec_dir}")
    return {p.stem: load_spec(p) for p in paths}
