"""Robots from the files people have: a URDF or MuJoCo MJCF file -> a manyquad robot spec (TOML).

``manyquad robots import ROBOT.urdf|ROBOT.xml -o my_robot.toml`` reads the file with MuJoCo's own parser
(``mujoco.MjSpec.from_file`` reads both URDF and MJCF), compiles it, poses it at zero joint angles and reads the
bodies, joints, limits and masses from the compiled model, in the frame of the robot's base body. It writes a
spec with the sections and fields of ``assets_usd/specs/*.toml``; ``manyquad robots author`` turns it into USD.
See ``docs/robots_import.md`` for the rules, in short:

- **Compiling.** ``fusestatic`` is turned off (MuJoCo would fuse a URDF's floating root into the world): fixed
  links are lumped here instead. A URDF link without ``<inertial>`` is massless, as URDF means it (MuJoCo would
  give it the mass of its collision shapes). Mesh and texture files that cannot be found (``package://`` paths
  are looked up in the folders above the file) or that MuJoCo cannot read (``.dae``) are dropped with the geoms
  that use them, and the spec's notes say so: the legs are read from joints and primitive shapes.
- **Legs.** The base is the deepest body above every hinge joint; the four legs are the serial chains of hinges
  below it. Front/hind and left/right come from the sign of x and y of each chain's first joint (x forward, y
  left, z up in the base body's frame). In each chain the joints are, in tree order, abd (axis along x), hip and
  knee (axes along y), and ankle (along y) on 4-joint legs; an axis more than ``AXIS_TOLERANCE_DEG`` away from
  its role's axis is refused. Joint names are not used to guess roles (vendors disagree: Unitree's "hip" joint
  is the abduction, ANYmal's HFE the hip pitch). ``--joint-map`` says what the file cannot tell (below).
- **Conventions.** Our zero is the file's zero; each angle is ``q = s * q_file`` with ``s = +1`` if the file's
  axis points along our +x (abd) or +y (pitch joints) and ``s = -1`` if it points along -x/-y, and then the
  limits ``[lo, hi]`` become ``[-hi, -lo]``. A leg whose thigh, calf or foot points more than
  ``STRAIGHT_TOLERANCE_DEG`` away from straight down at zero angles (a bent zero pose) is refused, naming the
  joint: re-zero that joint in the file (MJCF ``ref``, or the URDF joint's origin). Unlimited joints get
  +/-3 pi (as in the committed specs).
- **Masses.** Each body's mass goes to the segment of the last leg joint above it (fixed links lumped); bodies
  above the first leg joint go to the base; a jointless foot link carrying the foot geom gives ``foot_mass``.
  The spec keeps masses only: authoring derives inertias from uniform solids (box base, rod links, sphere feet),
  so the file's inertia tensors and centres of mass of the links are not kept (the base's centre of mass is:
  ``box_offset``).
- **Feet.** The foot is the collision sphere of the leg's last segment farthest from its last joint (centre and
  radius); else the far end of a capsule or cylinder there (radius = its radius); else the farthest site, or a
  jointless end link, with radius ``DEFAULT_FOOT_RADIUS_FRACTION`` x calf length (marked estimated).
- **Knee direction** (per front/hind pair), first that applies: ``--joint-map``; a knee range on one side of 0
  (``hi <= 0``: backward, ``lo >= 0``: forward); the sign of the knee in the file's keyframe ("home", "stand",
  or its first); the side of 0 holding at least twice the range of the other; else refused. Ankles the same,
  then the opposite of the knee (the pantograph rule). Morphology follows from dof and knee directions.
- **The rest.** ``[paper]`` from :mod:`manyquad.robots.paper_rule` (``--paper`` overrides), the nominal pose by
  the numpy IK (``control.numpy_control.leg_ik``) of each foot under its hip at height h, torque limits from
  the joints' ``actuatorfrcrange`` (URDF ``effort``) or a motor's force/control range, velocity limits from the
  URDF (MuJoCo drops them), armature from the joints; missing ones from the rule, marked estimated. The base box
  is the largest collision shape on the base, else the box with the base's inertia.

``--joint-map`` is JSON (or a file holding it), all keys optional:
``{"FL_abd": "<file joint>", ..., "lock": ["<file joint>", ...], "knee_front": "backward", "knee_hind":
"forward", "ankle_front": ..., "ankle_hind": ...}``. A ``LEG_role`` key puts that file joint in that role (its
chain becomes that leg; an axis off its role's axis is then accepted and treated as along it, with a note);
``lock`` holds joints at zero as if fixed (a tail, a spine, a passive toe).

Every error names the file and the element: ``quad.urdf: joint 'FL_knee': ...``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from manyquad.control.constants import LEG_COUNT, LEG_NAMES
from manyquad.errors import ManyquadError
from manyquad.robots import paper_rule
from manyquad.robots.spec import (
    FRONT_LEGS,
    JOINT_NAMES,
    KNEE_DIRECTIONS,
    LEFT_LEGS,
    SPEC_FIELDS,
    TABLES,
    BaseParams,
    JointParams,
    LegParams,
    NominalPose,
    PaperParams,
    Provenance,
    RobotSpec,
    SpecError,
    spec_from_dict,
)

AXIS_TOLERANCE_DEG = 5.0
"""A joint axis within this angle of +-x (+-y) counts as along x (y)."""
STRAIGHT_TOLERANCE_DEG = 45.0
"""At zero angles each leg segment must point within this angle of straight down (x-z plane)."""
DEFAULT_FOOT_RADIUS_FRACTION = 0.1
"""Foot radius / calf length where the file has no foot shape (A1 0.1, Spot 0.12, ANYmal 0.09, HyQ 0.06)."""
UNLIMITED = 3.0 * math.pi
"""Limits written for a joint the file leaves unlimited [rad]."""
DOMINANT_SIDE = 2.0
"""A knee range spanning 0 gives the knee direction if one side holds this many times the range of the other."""
MIRROR_TOLERANCE = 1e-4
"""[m] or [kg]: larger differences between the legs and the mirrored front-left leg are noted."""
MESH_FORMATS = (".stl", ".obj", ".msh")
KEYFRAME_NAMES = ("home", "stand", "standing", "default")
PAPER_FIELDS = tuple(f.name for f in dataclasses.fields(PaperParams))
_DIRECTION_KEYS = ("knee_front", "knee_hind", "ankle_front", "ankle_hind")
_ROLE_KEY = re.compile(rf"({'|'.join(LEG_NAMES)})_({'|'.join(JOINT_NAMES)})")


class RobotImportError(ManyquadError, ValueError):
    """A robot file cannot be turned into a spec. The message names the file and the element."""

    def __init__(self, source: str, element: str, message: str):
        self.source = source
        self.element = element
        super().__init__(f"{source}: {element}: {message}")


@dataclass(frozen=True)
class JointMap:
    """What ``--joint-map`` tells the importer (see the module docstring)."""

    roles: dict[str, str] = field(default_factory=dict)
    """``FL_abd``... -> the file's joint name."""
    lock: tuple[str, ...] = ()
    directions: dict[str, str] = field(default_factory=dict)
    """``knee_front``, ``knee_hind``, ``ankle_front``, ``ankle_hind`` -> "backward" or "forward"."""


def parse_joint_map(text: str | None) -> JointMap:
    """A joint map from JSON text, or from a file holding it; None gives the empty map."""
    if text is None:
        return JointMap()
    where = "--joint-map"
    path = Path(text)
    if not text.lstrip().startswith("{") and path.is_file():
        where, text = path.name, path.read_text()
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RobotImportError(where, "<json>", f"neither a file nor valid JSON: {exc}") from None
    if not isinstance(raw, dict):
        raise RobotImportError(where, "<json>", "must be a JSON object")
    roles, directions, lock = {}, {}, ()
    for key, value in raw.items():
        if _ROLE_KEY.fullmatch(key):
            if not isinstance(value, str):
                raise RobotImportError(where, key, f"must name a joint of the file, got {value!r}")
            roles[key] = value
        elif key in _DIRECTION_KEYS:
            if value not in KNEE_DIRECTIONS:
                raise RobotImportError(where, key, f"must be 'backward' or 'forward', got {value!r}")
            directions[key] = value
        elif key == "lock":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise RobotImportError(where, key, "must be a list of joint names")
            lock = tuple(value)
        else:
            raise RobotImportError(
                where,
                key,
                "unknown key (known: FL_abd ... HR_ankle, lock, knee_front, knee_hind, ankle_front, ankle_hind)",
            )
    if len(set(roles.values())) != len(roles):
        raise RobotImportError(where, "<json>", "a joint is given two roles")
    return JointMap(roles, lock, directions)


def parse_paper_overrides(text: str | None) -> dict[str, float]:
    """``key=value,...`` -> ``[paper]`` values (``--paper h=0.3,kp=100``)."""
    out: dict[str, float] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in PAPER_FIELDS:
            raise RobotImportError(
                "--paper", item.strip(), f"must be key=value with key one of {', '.join(PAPER_FIELDS)}"
            )
        try:
            number = float(value)
        except ValueError:
            raise RobotImportError("--paper", key, f"must be a number, got {value.strip()!r}") from None
        if not math.isfinite(number):
            raise RobotImportError("--paper", key, "must be finite")
        out[key] = number
    return out


@dataclass(frozen=True)
class ImportedRobot:
    spec: RobotSpec
    """The validated spec, as read back from :attr:`toml`."""
    toml: str
    """The spec file's text."""
    joints: dict[str, str]
    """Our joint label (``FL_abd``...) -> the file's joint name."""
    notes: tuple[str, ...]
    """What the importer converted, lumped, dropped or could not keep."""


# ---------------------------------------------------------------------------------------------
# Loading


def _load(path: Path) -> tuple[Any, Any, list[str], dict[str, float], str]:
    """Parse and compile ``path``: (model, data at zero angles, notes, URDF velocity limits, model name)."""
    src = path.name
    if not path.is_file():
        raise RobotImportError(str(path), "<file>", "no such robot file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotImportError(src, "<xml>", str(exc)) from None
    if root.tag not in ("robot", "mujoco"):
        raise RobotImportError(src, f"<{root.tag}>", "is neither a URDF <robot> nor an MJCF <mujoco> file")
    urdf = root.tag == "robot"
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError or its own errors, with the element in the text
        raise RobotImportError(src, "<file>", f"MuJoCo cannot read it: {exc}") from None
    spec.compiler.fusestatic = False  # a URDF's root would be fused into the world; we lump fixed links ourselves
    if urdf:  # URDF: a link without <inertial> has no mass (MuJoCo would take its collision shapes' mass)
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    notes = _drop_missing_assets(spec, path)
    try:
        model = spec.compile()
    except Exception as exc:
        raise RobotImportError(src, "<compile>", f"MuJoCo cannot compile it: {exc}") from None
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    for j in range(model.njnt):  # the file's zero angles (MJCF qpos0 holds `ref`, not zero)
        if model.jnt_type[j] in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            data.qpos[model.jnt_qposadr[j]] = 0.0
    mujoco.mj_kinematics(model, data)
    velocity = {}
    for joint in root.iter("joint") if urdf else ():  # MuJoCo drops URDF velocity limits
        limit = joint.find("limit")
        try:
            value = float(limit.get("velocity", "0")) if limit is not None else 0.0
        except ValueError:
            raise RobotImportError(src, f"joint {joint.get('name')!r}", "velocity limit is not a number") from None
        if value > 0.0:
            velocity[joint.get("name", "")] = value
    return model, data, notes, velocity, root.get("name" if urdf else "model", "")


def _drop_missing_assets(spec: Any, path: Path) -> list[str]:
    """Point meshes and textures at files that exist; drop those MuJoCo could not load, with their users."""
    notes = []
    folder = path.parent
    meshdir = spec.meshdir or spec.compiler.meshdir
    dropped = []
    for mesh in list(spec.meshes):
        if not mesh.file:
            continue
        found = _find_asset(mesh.file, folder, meshdir)
        if found is not None and found.suffix.lower() in MESH_FORMATS:
            mesh.file = str(found)
            continue
        users = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname == mesh.name]
        for geom in users:
            spec.delete(geom)
        why = "not found" if found is None else "a format MuJoCo does not read"
        dropped.append(f"{mesh.file} ({why}; {len(users)} geom(s))")
        spec.delete(mesh)
    if dropped:
        notes.append(f"dropped meshes {', '.join(dropped)}: bodies without an <inertial> lose the mass of those geoms")
    texdir = spec.texturedir or spec.compiler.texturedir
    for texture in list(spec.textures):
        if not texture.file or _find_asset(texture.file, folder, texdir) is not None:
            if texture.file:
                texture.file = str(_find_asset(texture.file, folder, texdir))
            continue
        for material in spec.materials:
            material.textures = ["" if t == texture.name else t for t in material.textures]
        notes.append(f"dropped texture {texture.file} (not found)")
        spec.delete(texture)
    return notes


def _find_asset(name: str, folder: Path, subdir: str) -> Path | None:
    """The asset file ``name`` as MuJoCo would look for it, or through a ROS ``package://`` path."""
    match = re.match(r"package:/+([^/]+)/(.*)", name)
    candidates = []
    if match:  # package://PKG/REST: the package is a folder above the file, or holds it
        package, rest = match.groups()
        for up in [folder, *folder.parents][:5]:
            candidates += [up / rest, up / package / rest]
    else:
        candidates += [Path(name), folder / subdir / name, folder / name]
    candidates.append(folder / subdir / Path(name).name)
    return next((c.resolve() for c in candidates if c.is_file()), None)


# ---------------------------------------------------------------------------------------------
# The tree: base, legs, roles


@dataclass
class _Leg:
    joints: list[int]
    """Joint ids in tree order (abd, hip, knee(, ankle))."""
    bodies: dict[int, int]
    """Body id -> index of the last leg joint above it (its segment)."""
    signs: list[float] = field(default_factory=list)


class _Reader:
    """Reads one compiled model at zero joint angles, in the base body's frame."""

    def __init__(self, model: Any, data: Any, source: str, joint_map: JointMap):
        self.m, self.d, self.src, self.map = model, data, source, joint_map
        self.notes: list[str] = []
        self.estimated: list[str] = []
        names = {model.joint(j).name: j for j in range(model.njnt)}
        for name in (*joint_map.roles.values(), *joint_map.lock):
            if name not in names:
                raise RobotImportError(source, f"--joint-map joint {name!r}", "no joint of that name in the file")
        self.locked = {names[n] for n in joint_map.lock}
        hinge = mujoco.mjtJoint.mjJNT_HINGE
        self.hinges = [j for j in range(model.njnt) if model.jnt_type[j] == hinge and j not in self.locked]
        if not self.hinges:
            raise RobotImportError(source, "<joints>", "no hinge joints: not a legged robot")
        self.children: dict[int, list[int]] = {b: [] for b in range(model.nbody)}
        for b in range(1, model.nbody):
            self.children[int(model.body_parentid[b])].append(b)
        self.base = self._find_base()
        self.rot = data.xmat[self.base].reshape(3, 3).copy()
        self.origin = data.xpos[self.base].copy()

    # names and frames
    def jname(self, j: int) -> str:
        return self.m.joint(j).name or f"#{j}"

    def bname(self, b: int) -> str:
        return self.m.body(b).name or f"#{b}"

    def point(self, p: np.ndarray) -> np.ndarray:
        """A world point in the base frame."""
        return self.rot.T @ (np.asarray(p) - self.origin)

    def axis(self, j: int) -> np.ndarray:
        return self.rot.T @ self.d.xaxis[j]

    def anchor(self, j: int) -> np.ndarray:
        return self.point(self.d.xanchor[j])

    def _joints_of(self, b: int) -> list[int]:
        adr, n = self.m.body_jntadr[b], self.m.body_jntnum[b]
        return [j for j in range(adr, adr + n) if j not in self.locked] if n > 0 else []

    def _subtree(self, b: int) -> list[int]:
        out, stack = [], [b]
        while stack:
            body = stack.pop()
            out.append(body)
            stack += self.children[body]
        return out

    def _find_base(self) -> int:
        """The deepest body above every hinge joint; no leg joint may sit on it or above it."""
        paths = []
        for j in self.hinges:
            b, path = int(self.m.jnt_bodyid[j]), []
            while b != 0:
                path.append(b)
                b = int(self.m.body_parentid[b])
            paths.append(path[::-1])  # root first
        common = 0
        for depth in range(min(len(p) for p in paths)):
            if len({p[depth] for p in paths}) != 1:
                break
            common = paths[0][depth]
        while common != 0 and set(self._joints_of(common)) & set(self.hinges):  # one leg: not its first body
            common = int(self.m.body_parentid[common])
        if common == 0:
            raise RobotImportError(self.src, "<bodies>", "the hinge joints hang from no common base body")
        above = [j for j in self.hinges if int(self.m.jnt_bodyid[j]) in self._ancestors(common, inclusive=True)]
        if above:
            raise RobotImportError(
                self.src,
                f"joint {self.jname(above[0])!r}",
                f"sits on or above the base body {self.bname(common)!r} that all legs share; lock it with "
                f'--joint-map \'{{"lock": ["{self.jname(above[0])}"]}}\' if it is not a leg joint',
            )
        return common

    def _ancestors(self, b: int, inclusive: bool) -> set[int]:
        out = {b} if inclusive else set()
        while b != 0:
            b = int(self.m.body_parentid[b])
            out.add(b)
        return out

    def chains(self) -> list[_Leg]:
        """The serial chains of hinge joints below the base."""
        hinge_bodies = {int(self.m.jnt_bodyid[j]) for j in self.hinges}
        legs = []
        for child in self.children[self.base]:
            if not hinge_bodies & set(self._subtree(child)):
                continue
            joints: list[int] = []
            bodies: dict[int, int] = {}
            body, last = child, -1
            while True:
                for j in range(self.m.body_jntadr[body], self.m.body_jntadr[body] + self.m.body_jntnum[body]):
                    if j in self.locked:
                        continue
                    if j not in self.hinges:
                        raise RobotImportError(
                            self.src, f"joint {self.jname(j)!r}", "is not a hinge: legs of hinge joints only"
                        )
                    joints.append(j)
                    last = len(joints) - 1
                onward = [c for c in self.children[body] if hinge_bodies & set(self._subtree(c))]
                for c in self.children[body]:
                    if c not in onward:  # rigidly attached (fixed links, foot frames): this segment
                        for b in self._subtree(c):
                            bodies[b] = last
                bodies[body] = last
                if len(onward) > 1:
                    names = ", ".join(repr(self.bname(c)) for c in onward)
                    raise RobotImportError(
                        self.src,
                        f"body {self.bname(body)!r}",
                        f"the leg branches here (into {names}): lock the joints of one branch",
                    )
                if not onward:
                    break
                body = onward[0]
            legs.append(_Leg(joints, bodies))
        return legs

    def assign_legs(self, chains: list[_Leg]) -> list[_Leg]:
        """The chains in our leg order (FL, FR, HL, HR): from --joint-map, else the sign of x and y of their
        first joint."""
        if len(chains) != LEG_COUNT:
            found = ", ".join(
                f"{self.jname(c.joints[0])} at ({', '.join(f'{v:.3f}' for v in self.anchor(c.joints[0]))})"
                for c in chains
            )
            raise RobotImportError(
                self.src,
                f"body {self.bname(self.base)!r}",
                f"found {len(chains)} chains of joints below the base, need 4 legs (chains start at: "
                f"{found or 'none'}); lock joints that are not legs with --joint-map '{{\"lock\": [...]}}'",
            )
        ids = {self.m.joint(j).name: j for j in range(self.m.njnt)}
        slot: dict[int, _Leg] = {}
        free = []
        for chain in chains:
            legs = {LEG_NAMES.index(k.split("_")[0]) for k, v in self.map.roles.items() if ids[v] in chain.joints}
            if len(legs) > 1:
                raise RobotImportError(self.src, "--joint-map", f"puts joints of one leg into legs {sorted(legs)}")
            if legs:
                leg = legs.pop()
                if leg in slot:
                    raise RobotImportError(self.src, "--joint-map", f"maps two chains to leg {LEG_NAMES[leg]}")
                slot[leg] = chain
            else:
                free.append(chain)
        for chain in free:
            first = chain.joints[0]
            x, y = self.anchor(first)[:2]
            if abs(x) < 1e-6 or abs(y) < 1e-6:
                raise RobotImportError(
                    self.src,
                    f"joint {self.jname(first)!r}",
                    f"lies at x = {x:.4g}, y = {y:.4g} in the base frame: cannot tell front/hind, left/right; "
                    f'name its leg with --joint-map \'{{"FL_abd": "{self.jname(first)}"}}\'',
                )
            leg = (0 if x > 0 else 2) + (0 if y > 0 else 1)
            if leg in slot:
                raise RobotImportError(
                    self.src,
                    f"joint {self.jname(first)!r}",
                    f"two legs start in the {LEG_NAMES[leg]} quadrant (x {'>' if x > 0 else '<'} 0, "
                    f"y {'>' if y > 0 else '<'} 0); name the legs with --joint-map",
                )
            slot[leg] = chain
        return [slot[leg] for leg in range(LEG_COUNT)]

    def check_roles(self, legs: list[_Leg]) -> int:
        """Check each leg's joints against their roles (tree order) and axes; set the sign of each joint.
        Returns the joints per leg."""
        counts = {len(leg.joints) for leg in legs}
        for i, leg in enumerate(legs):
            n = len(leg.joints)
            if n not in (3, 4):
                names = ", ".join(self.jname(j) for j in leg.joints)
                raise RobotImportError(
                    self.src,
                    f"leg {LEG_NAMES[i]}",
                    f"has {n} joints ({names}); a leg has 3 (abd, hip, knee) or 4 (and ankle): lock the others "
                    "with --joint-map",
                )
        if len(counts) != 1:
            raise RobotImportError(self.src, "<legs>", f"legs have different joint counts {sorted(counts)}")
        mapped = {v: k for k, v in self.map.roles.items()}
        for i, leg in enumerate(legs):
            for k, j in enumerate(leg.joints):
                label = f"{LEG_NAMES[i]}_{JOINT_NAMES[k]}"
                if self.jname(j) in mapped and mapped[self.jname(j)] != label:
                    raise RobotImportError(
                        self.src,
                        f"joint {self.jname(j)!r}",
                        f"--joint-map makes it {mapped[self.jname(j)]}, but it is joint {k + 1} of leg "
                        f"{LEG_NAMES[i]} in tree order ({', '.join(self.jname(x) for x in leg.joints)}), i.e. {label}",
                    )
                leg.signs.append(self._axis_sign(j, 0 if k == 0 else 1, label, self.jname(j) in mapped))
        return counts.pop()

    def _axis_sign(self, j: int, along: int, label: str, mapped: bool) -> float:
        a = self.axis(j)
        a = a / np.linalg.norm(a)
        off = math.degrees(math.acos(min(1.0, abs(a[along]))))
        letter = "xy"[along]
        if off > AXIS_TOLERANCE_DEG:
            if not mapped or abs(a[along]) < 1e-6:
                raise RobotImportError(
                    self.src,
                    f"joint {self.jname(j)!r}",
                    f"as {label} its axis should be along {letter}, but it is ({a[0]:.3f}, {a[1]:.3f}, {a[2]:.3f}) "
                    f"in the base frame, {off:.1f} deg away: ambiguous; confirm its role with --joint-map "
                    f'\'{{"{label}": "{self.jname(j)}"}}\' (its axis is then taken as {letter})',
                )
            self.notes.append(f"{label} ({self.jname(j)}): axis {off:.1f} deg off {letter}, taken as {letter}")
        return 1.0 if a[along] > 0 else -1.0


# ---------------------------------------------------------------------------------------------
# Reading one leg


def _limits(r: _Reader, j: int, sign: float) -> tuple[float, float]:
    if not r.m.jnt_limited[j]:
        return (-UNLIMITED, UNLIMITED)
    lo, hi = (float(v) for v in r.m.jnt_range[j])
    return (lo, hi) if sign > 0 else (-hi, -lo)


def _torque(r: _Reader, j: int) -> float | None:
    """The joint's torque limit [N m]: its actuatorfrcrange (URDF effort), else a motor's force or control range."""
    m = r.m
    if m.jnt_actfrclimited[j]:
        return float(np.max(np.abs(m.jnt_actfrcrange[j])))
    for a in range(m.nu):
        if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or m.actuator_trnid[a, 0] != j:
            continue
        gear = abs(float(m.actuator_gear[a, 0]))
        if m.actuator_forcelimited[a]:
            return gear * float(np.max(np.abs(m.actuator_forcerange[a])))
        motor = m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        if motor and m.actuator_ctrllimited[a]:
            return gear * abs(float(m.actuator_gainprm[a, 0])) * float(np.max(np.abs(m.actuator_ctrlrange[a])))
    return None


def _segment_masses(r: _Reader, leg: _Leg, foot_body: int | None) -> tuple[list[float], float]:
    """Mass per segment (one per joint) and the foot link's mass [kg]."""
    masses = [0.0] * len(leg.joints)
    foot = 0.0
    for body, seg in leg.bodies.items():
        mass = float(r.m.body_mass[body])
        if body == foot_body:
            foot = mass
        elif seg >= 0:
            masses[seg] += mass
    return masses, foot


def _foot(r: _Reader, leg: _Leg, label: str) -> tuple[np.ndarray, float | None, int | None, str]:
    """Foot centre (base frame), radius (None: use the default), the jointless body carrying it, and how found."""
    m, d = r.m, r.d
    last = len(leg.joints) - 1
    segment = [b for b, s in leg.bodies.items() if s == last]
    joint_body = int(m.jnt_bodyid[leg.joints[-1]])
    knee = r.anchor(leg.joints[-1])

    def carrier(body: int) -> int | None:
        return None if body == joint_body or m.body_jntnum[body] > 0 else body

    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in segment and (m.geom_contype[g] or m.geom_conaffinity[g])]
    best = None
    for kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        for g in (g for g in geoms if m.geom_type[g] == kind):
            radius = float(m.geom_size[g, 0])
            centre = r.point(d.geom_xpos[g])
            if kind != mujoco.mjtGeom.mjGEOM_SPHERE:  # the far end of the shape's axis (local z)
                tip = r.rot.T @ d.geom_xmat[g].reshape(3, 3)[:, 2] * float(m.geom_size[g, 1])
                ends = [centre + tip, centre - tip]
                centre = max(ends, key=lambda p: float(np.linalg.norm(p - knee)))
                if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:  # a sphere inside the flat end, touching it
                    centre = centre + radius * (ends[0] + ends[1] - 2 * centre) / max(np.linalg.norm(2 * tip), 1e-12)
            distance = float(np.linalg.norm(centre - knee))
            if best is None or distance > best[0]:
                best = (distance, centre, radius, carrier(int(m.geom_bodyid[g])), f"{kind.name[7:].lower()} geom")
        if best is not None:
            return best[1], best[2], best[3], best[4]
    sites = [s for s in range(m.nsite) if m.site_bodyid[s] in segment]
    if sites:
        s = max(sites, key=lambda s: float(np.linalg.norm(r.point(d.site_xpos[s]) - knee)))
        return r.point(d.site_xpos[s]), None, carrier(int(m.site_bodyid[s])), f"site {m.site(s).name!r}"
    ends = [b for b in segment if b != joint_body and not r.children[b]]
    if ends:
        b = max(ends, key=lambda b: float(np.linalg.norm(r.point(d.xpos[b]) - knee)))
        return r.point(d.xpos[b]), None, carrier(b), f"end link {r.bname(b)!r}"
    raise RobotImportError(
        r.src,
        f"joint {r.jname(leg.joints[-1])!r}",
        f"leg {label}: no foot below it (no sphere, capsule or cylinder collision geom, site, or end link)",
    )


def _direction(
    r: _Reader, key: str, joints: list[int], signs: list[float], limits: tuple[float, float], fallback: str | None
) -> str:
    """Knee (or ankle) direction of a front or hind pair, by the rules of the module docstring."""
    if key in r.map.directions:
        return r.map.directions[key]
    lo, hi = limits
    if hi <= 0.0:
        return "backward"
    if lo >= 0.0:
        return "forward"
    m = r.m
    if m.nkey > 0:
        names = [m.key(k).name for k in range(m.nkey)]
        k = next((names.index(n) for n in KEYFRAME_NAMES if n in names), 0)
        q = [s * float(m.key_qpos[k, m.jnt_qposadr[j]]) for j, s in zip(joints, signs, strict=True)]
        if all(v < 0 for v in q) or all(v > 0 for v in q):
            r.notes.append(f"{key} from keyframe {names[k] or k!r}")
            return "backward" if q[0] < 0 else "forward"
    if -lo >= DOMINANT_SIDE * hi:
        return "backward"
    if hi >= DOMINANT_SIDE * -lo:
        return "forward"
    if fallback is not None:
        return fallback
    raise RobotImportError(
        r.src,
        f"joint {r.jname(joints[0])!r}",
        f"cannot tell {key.replace('_', ' ')}: its range [{lo:.3f}, {hi:.3f}] rad spans both sides of 0 and no "
        f'keyframe bends it; give --joint-map \'{{"{key}": "backward"}}\' (knee < 0, apex back) or "forward"',
    )


# ---------------------------------------------------------------------------------------------
# The spec


def import_robot(
    path: str | Path,
    *,
    name: str | None = None,
    joint_map: JointMap | None = None,
    paper: dict[str, float] | None = None,
    spec_file: str | None = None,
) -> ImportedRobot:
    """Read a URDF or MJCF robot and return its spec (validated) and spec-file text.

    ``name``: the robot's name (a lower-case identifier; default: from the file name); ``paper``: ``[paper]``
    values that override the rule's; ``spec_file``: the spec's file name for messages (default ``NAME.toml``).
    """
    path = Path(path)
    src = path.name
    name = name or default_name(path)
    if not name.isidentifier() or name != name.lower():
        raise RobotImportError(src, "--name", f"must be a lower-case identifier, got {name!r}")
    model, data, load_notes, velocity, model_name = _load(path)
    r = _Reader(model, data, src, joint_map or JointMap())
    r.notes += load_notes
    legs = r.assign_legs(r.chains())
    n = r.check_roles(legs)
    for i, leg in enumerate(legs):
        flipped = [JOINT_NAMES[k] for k, s in enumerate(leg.signs) if s < 0]
        if flipped:
            r.notes.append(f"{LEG_NAMES[i]} {'/'.join(flipped)}: file axes along -x/-y, angles and limits negated")

    leg_table, shift = _leg_table(r, legs, n)
    base_mass, com, box = _base(r, legs, shift)
    total_mass = float(np.sum(model.body_mass[_robot_bodies(r)]))
    joint_table, morphology = _joint_table(r, legs, velocity, total_mass, leg_table)
    raw: dict[str, Any] = {
        "name": name,
        "display_name": model_name or name,
        "morphology": morphology,
        "dof": LEG_COUNT * n,
        "paper": {},
        "base": {"mass": base_mass, "box": box, "box_offset": com},
        "leg": leg_table,
        "joints": joint_table,
        "nominal": {},
        "provenance": {},
    }
    raw["paper"], raw["nominal"] = _paper_and_nominal(raw, total_mass, paper or {})
    rule_keys = [k for k in paper_rule.PAPER_KEYS if k not in (paper or {})]
    if rule_keys:
        r.estimated.insert(0, f"[paper] {', '.join(rule_keys)}: from manyquad.robots.paper_rule (fitted on Table I)")
    r.estimated.append("nominal pose: derived by IK at h, not from the file")
    r.estimated.append(
        "link inertias: not kept from the file; derived from the collision geometry as uniform solids "
        "(see manyquad.robots.authoring)"
    )
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    raw["provenance"] = {
        "sources": [f"{path} (sha256 {digest}), read by manyquad robots import (MuJoCo {mujoco.__version__})"],
        "estimated": r.estimated,
        "notes": "; ".join(r.notes),
    }
    text = spec_toml(raw, src)
    try:
        spec = spec_from_dict(tomllib.loads(text), source=spec_file or f"{name}.toml")
    except SpecError as exc:
        raise RobotImportError(src, "<spec>", f"the imported spec is not valid: {exc}") from None
    labels = {
        f"{LEG_NAMES[i]}_{JOINT_NAMES[k]}": r.jname(j) for i, leg in enumerate(legs) for k, j in enumerate(leg.joints)
    }
    return ImportedRobot(spec, text, labels, tuple(r.notes))


def _leg_vectors(r: _Reader, leg: _Leg, label: str, centre: np.ndarray) -> dict[str, np.ndarray]:
    """One leg's vectors at zero angles (base frame); refuses a segment that does not point down."""
    points = [*(r.anchor(j) for j in leg.joints), centre]
    n = len(leg.joints)
    v = {"hip_pos": points[0], "abd_offset": points[1] - points[0], "thigh": points[2] - points[1]}
    v["calf"] = points[3] - points[2]
    v["foot"] = points[4] - points[3] if n == 4 else np.zeros(3)
    for k, key in enumerate(("thigh", "calf", "foot")[: n - 1]):
        bend = math.degrees(math.atan2(abs(v[key][0]), -v[key][2]))
        if bend > STRAIGHT_TOLERANCE_DEG:
            raise RobotImportError(
                r.src,
                f"joint {r.jname(leg.joints[k + 1])!r}",
                f"at zero angles the {label} {key} points {bend:.0f} deg from straight down: manyquad's zero pose "
                "has the legs straight down; re-zero this joint in the file (MJCF ref, or the URDF joint origin) "
                "and import again",
            )
    return v


def _leg_table(r: _Reader, legs: list[_Leg], n: int) -> tuple[dict[str, Any], np.ndarray]:
    """The ``[leg]`` table (the FL leg; the others checked against its mirror) and the hip-centring shift."""
    geo, masses, feet = [], [], []
    for i, leg in enumerate(legs):
        centre, radius, carrier, how = _foot(r, leg, LEG_NAMES[i])
        geo.append(_leg_vectors(r, leg, LEG_NAMES[i], centre))
        masses.append(_segment_masses(r, leg, carrier))
        feet.append((radius, how))
    foot_radius, foot_how = feet[0]
    # Centre the hips on the base origin in x and y where the file does not (the spec mirrors the FL leg).
    shift = np.mean([g["hip_pos"] for g in geo], axis=0) * np.array([1.0, 1.0, 0.0])
    if np.linalg.norm(shift) > 1e-9:
        for g in geo:
            g["hip_pos"] = g["hip_pos"] - shift
        r.notes.append(f"base origin moved by ({shift[0]:.4f}, {shift[1]:.4f}, 0) m to the centre of the hips")
    fl, hl = geo[0], geo[2]
    links = ("abd_offset", "thigh", "calf", "foot")
    same = sum(abs(hl[k][0] - fl[k][0]) for k in links)
    mirrored = sum(abs(hl[k][0] + fl[k][0]) for k in links)
    hind_mirror_x = bool(mirrored < same - 1e-9)
    r.notes += _mirror_notes(geo, masses, hind_mirror_x)
    if foot_radius is None:
        foot_radius = DEFAULT_FOOT_RADIUS_FRACTION * math.hypot(fl["calf"][0], fl["calf"][2])
        r.estimated.append(
            f"foot_radius: no foot shape in the file; {DEFAULT_FOOT_RADIUS_FRACTION} x calf length at the {foot_how}"
        )
    r.notes.append(f"foot from the {foot_how}")
    segments, foot_mass = masses[0]
    mass_keys = ("hip_mass", "thigh_mass", "calf_mass", "foot_segment_mass")[:n]
    for k, key in enumerate(mass_keys):
        if segments[k] <= 0.0:
            joint = r.jname(legs[0].joints[k])
            raise RobotImportError(r.src, f"joint {joint!r}", f"the segment it moves has no mass ([leg].{key} = 0)")
    table: dict[str, Any] = {k: fl[k] for k in ("hip_pos", "abd_offset", "thigh", "calf")}
    if n == 4:
        table["foot"] = fl["foot"]
    table.update(hind_mirror_x=hind_mirror_x, foot_radius=foot_radius)
    table.update(zip(mass_keys, segments, strict=True))
    table["foot_mass"] = foot_mass
    return table, shift


def _joint_table(
    r: _Reader, legs: list[_Leg], velocity: dict[str, float], mass: float, leg_table: dict[str, Any]
) -> tuple[dict[str, Any], int]:
    """The ``[joints]`` table (limits of FL for the front legs, HL for the hind legs) and the morphology."""
    n = len(legs[0].joints)
    lim = [[_limits(r, j, s) for j, s in zip(leg.joints, leg.signs, strict=True)] for leg in legs]
    for i in (1, 3):  # right legs: the mirror of the left ones
        if max(abs(lim[i][0][0] + lim[0][0][1]), abs(lim[i][0][1] + lim[0][0][0])) > 1e-6:
            r.notes.append(f"{LEG_NAMES[i]} abd limits {_fmt_pair(lim[i][0])} are not the mirror of FL's")
    if max(abs(a - b) for a, b in zip(lim[2][0], lim[0][0], strict=True)) > 1e-6:
        r.notes.append(f"HL abd limits {_fmt_pair(lim[2][0])} differ from FL's; the spec keeps FL's")

    def direction(key: str, k: int, fallback: str | None) -> str:
        a, b = (0, 1) if key.endswith("front") else (2, 3)
        pair = [legs[a].joints[k], legs[b].joints[k]]
        return _direction(r, key, pair, [legs[a].signs[k], legs[b].signs[k]], lim[a][k], fallback)

    table: dict[str, Any] = {
        "abd_limits": lim[0][0],
        "hip_limits_front": lim[0][1],
        "hip_limits_hind": lim[2][1],
        "knee_limits_front": lim[0][2],
        "knee_limits_hind": lim[2][2],
    }
    directions = {"knee_front": direction("knee_front", 2, None), "knee_hind": direction("knee_hind", 2, None)}
    if n == 4:
        table.update(ankle_limits_front=lim[0][3], ankle_limits_hind=lim[2][3])
        opposite = {"backward": "forward", "forward": "backward"}  # the pantograph rule, ankle = -knee
        directions["ankle_front"] = direction("ankle_front", 3, opposite[directions["knee_front"]])
        directions["ankle_hind"] = direction("ankle_hind", 3, opposite[directions["knee_hind"]])
    morphology = _morphology(r.src, n, directions["knee_front"], directions["knee_hind"])

    length = sum(math.hypot(leg_table[k][0], leg_table[k][2]) for k in ("thigh", "calf", "foot") if k in leg_table)
    guess = paper_rule.rule_values(paper_rule.RobotFeatures(mass, length, length, morphology))
    joints = legs[0].joints
    torque = [_torque(r, j) for j in joints]
    if None in torque:
        r.estimated.append("max_torque: not in the file; from manyquad.robots.paper_rule")
    if any(r.jname(j) not in velocity for j in joints):
        r.estimated.append("max_velocity: not in the file; from manyquad.robots.paper_rule")
    armature = [float(r.m.dof_armature[r.m.jnt_dofadr[j]]) for j in joints]
    if not any(armature):
        r.estimated.append("armature: none in the file; 0 (light robots may need some with explicit PD)")
    table["max_torque"] = [guess["max_torque"] if t is None else t for t in torque]
    table["max_velocity"] = [velocity.get(r.jname(j), guess["max_velocity"]) for j in joints]
    table["armature"] = armature
    table.update(directions)
    return table, morphology


def _paper_and_nominal(raw: dict[str, Any], mass: float, overrides: dict[str, float]) -> tuple[dict, dict]:
    """``[paper]`` by the rule (with overrides) and the nominal pose by IK of each foot under its hip at h."""
    from manyquad.control.numpy_control import leg_arrays, leg_ik

    tup: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list | tuple | np.ndarray) else v for k, v in raw["leg"].items()
    }
    joints: dict[str, Any] = {k: tuple(v) if isinstance(v, list | tuple) else v for k, v in raw["joints"].items()}
    n = len(joints["max_torque"])
    placeholder_paper = PaperParams(
        mass=mass, h=1.0, step_length=1.0, clearance=1.0, penetration=0.0, x_offset=0.0, kp=1.0, kd=1.0
    )
    draft = RobotSpec(
        name=raw["name"],
        display_name=raw["display_name"],
        morphology=raw["morphology"],
        dof=raw["dof"],
        paper=placeholder_paper,
        base=BaseParams(mass=raw["base"]["mass"], box=tuple(raw["base"]["box"])),
        leg=LegParams(**tup),
        joints=JointParams(**joints),
        nominal=NominalPose(q_front=(0.0,) * n, q_hind=(0.0,) * n, base_z=1.0, origin=""),
        provenance=Provenance(sources=(), estimated=()),
    )
    values = paper_rule.rule_values(paper_rule.RobotFeatures.of_spec(draft, mass=mass))
    # 3 significant digits: the rule is no better than that (docs/robots_import.md); h rounds down, to stay reachable
    rounded = {k: float(f"{values[k]:.3g}") for k in paper_rule.PAPER_KEYS}
    rounded["h"] = math.floor(values["h"] * 1000.0) / 1000.0
    paper = {"mass": mass, **rounded, **overrides}
    geometry = draft.leg_geometry()
    target = np.stack([np.zeros(LEG_COUNT), geometry.foot_lateral, np.full(LEG_COUNT, -paper["h"])], axis=1)
    q = leg_ik(
        leg_arrays(geometry), target, geometry.joint_lower.reshape(-1), geometry.joint_upper.reshape(-1)
    ).reshape(LEG_COUNT, n)
    q_front, q_hind = q[0], q[2]  # the left legs, FL and HL
    posed = dataclasses.replace(
        draft, nominal=dataclasses.replace(draft.nominal, q_front=tuple(q_front), q_hind=tuple(q_hind))
    )
    nominal = {
        "q_front": [round(float(v), 6) for v in q_front],
        "q_hind": [round(float(v), 6) for v in q_hind],
        "base_z": posed.standing_height(),
        "origin": "derived: IK placing each foot under its hip-pitch axis at height h (manyquad robots import)",
    }
    return paper, nominal


def _robot_bodies(r: _Reader) -> list[int]:
    """The bodies of the robot: the subtree of the world's child that holds the base."""
    b = r.base
    while r.m.body_parentid[b] != 0:
        b = int(r.m.body_parentid[b])
    return r._subtree(b)


def _base(r: _Reader, legs: list[_Leg], shift: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Base mass, centre of mass and box (base frame, after the hip-centring shift)."""
    m, d = r.m, r.d
    in_legs = {b for leg in legs for b, s in leg.bodies.items() if s >= 0}
    bodies = [b for b in _robot_bodies(r) if b not in in_legs]
    mass = float(sum(m.body_mass[b] for b in bodies))
    if mass <= 0.0:
        raise RobotImportError(r.src, f"body {r.bname(r.base)!r}", "the base has no mass")
    points = [r.point(d.xipos[b]) for b in bodies]
    com = sum((m.body_mass[b] * p for b, p in zip(bodies, points, strict=True)), np.zeros(3)) / mass
    kinds = mujoco.mjtGeom
    half_sizes = {  # int keys: the model's geom_type holds ints
        int(kinds.mjGEOM_BOX): lambda s: s,
        int(kinds.mjGEOM_ELLIPSOID): lambda s: s,
        int(kinds.mjGEOM_SPHERE): lambda s: np.full(3, s[0]),
        int(kinds.mjGEOM_CYLINDER): lambda s: np.array([s[0], s[0], s[1]]),
        int(kinds.mjGEOM_CAPSULE): lambda s: np.array([s[0], s[0], s[1] + s[0]]),
    }
    best = None
    for g in range(m.ngeom):
        if m.geom_bodyid[g] not in bodies or not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        if int(m.geom_type[g]) not in half_sizes:
            continue
        rot = r.rot.T @ d.geom_xmat[g].reshape(3, 3)
        half = np.abs(rot) @ half_sizes[int(m.geom_type[g])](m.geom_size[g])
        if best is None or np.prod(half) > np.prod(best):
            best = half
    if best is not None:
        return mass, com - shift, 2.0 * best
    # No shape on the base: the box of equal mass and (diagonal) inertia about the centre of mass.
    inertia = np.zeros((3, 3))
    for b, p in zip(bodies, points, strict=True):
        rot = r.rot.T @ d.ximat[b].reshape(3, 3)
        dp = p - com
        inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T + m.body_mass[b] * (dp @ dp * np.eye(3) - np.outer(dp, dp))
    ixx, iyy, izz = np.diag(inertia)
    ext = np.sqrt(np.maximum(6.0 / mass * np.array([iyy + izz - ixx, ixx + izz - iyy, ixx + iyy - izz]), 1e-6))
    r.estimated.append("base box: no collision shape on the base; the box of the base's inertia")
    return mass, com - shift, ext


def _mirror_notes(geo: list[dict], masses: list, hind_mirror_x: bool) -> list[str]:
    """Where the legs differ from the mirrored FL leg (the spec keeps FL's numbers)."""
    worst, where = 0.0, ""
    for i in range(1, LEG_COUNT):
        for key in ("hip_pos", "abd_offset", "thigh", "calf", "foot"):
            v = geo[0][key].copy()
            if i not in LEFT_LEGS:
                v[1] = -v[1]
            if i not in FRONT_LEGS and (key == "hip_pos" or hind_mirror_x):
                v[0] = -v[0]
            diff = float(np.max(np.abs(v - geo[i][key])))
            if diff > worst:
                worst, where = diff, f"{LEG_NAMES[i]} {key}"
    notes = []
    if worst > MIRROR_TOLERANCE:
        notes.append(f"legs are not mirrors of FL: up to {1000 * worst:.1f} mm ({where}); the spec keeps FL's")
    leg_mass = [sum(s) + f for s, f in masses]
    if max(leg_mass) - min(leg_mass) > MIRROR_TOLERANCE:
        notes.append(f"leg masses differ ({', '.join(f'{v:.4f}' for v in leg_mass)} kg); the spec keeps FL's")
    return notes


def _morphology(src: str, n: int, knee_front: str, knee_hind: str) -> int:
    if n == 3 and knee_front == "backward":
        return 1 if knee_hind == "backward" else 2
    if n == 4 and (knee_front, knee_hind) == ("backward", "forward"):
        return 3
    raise RobotImportError(
        src,
        "<knees>",
        f"{4 * n} joints with front knees {knee_front} and hind knees {knee_hind}: no manyquad morphology "
        "(1: 12 joints, all backward; 2: 12 joints, front backward, hind forward; 3: 16 joints, front backward, "
        "hind forward); if the file's knee ranges mislead, give knee_front/knee_hind in --joint-map",
    )


def default_name(path: str | Path) -> str:
    """A robot name (lower-case identifier) from a file name: ``Go2-Robot.urdf`` -> ``go2_robot``."""
    name = re.sub(r"[^0-9a-z_]+", "_", Path(path).stem.lower()).strip("_") or "robot"
    return f"robot_{name}" if name[0].isdigit() else name


def _fmt_pair(pair: tuple[float, float]) -> str:
    return f"[{pair[0]:.4f}, {pair[1]:.4f}]"


# ---------------------------------------------------------------------------------------------
# Writing the spec file


_COMMENTS = {
    "paper": "from manyquad.robots.paper_rule unless given with --paper",
    "leg": "front-left leg, zero joint angles (leg straight down), base frame [m]; masses [kg]",
    "joints": "limits [rad] of the left legs; per-joint lists are [abd, hip, knee(, ankle)]",
    "nominal": "standing pose of the left legs [rad]",
}


def spec_toml(raw: dict[str, Any], source: str) -> str:
    """The spec file's text, laid out as ``assets_usd/specs/*.toml``."""
    lines = [
        f"# {raw['display_name']}: robot spec for manyquad (SI units), imported from {source} by",
        "# `manyquad robots import`; check the [provenance] notes and estimates before training.",
        f"# `manyquad robots author {raw['name']}.toml -o {raw['name']}.usda` writes it as USD.",
    ]
    declared = {table: [f.name for f in SPEC_FIELDS if f.table == table] for table in ("", *TABLES)}
    for key in declared[""]:
        lines.append(f"{key} = {_toml_value(raw[key])}")
    for table in TABLES:
        comment = f"  # {_COMMENTS[table]}" if table in _COMMENTS else ""
        lines += ["", f"[{table}]{comment}"]
        unknown = set(raw[table]) - set(declared[table])
        assert not unknown, f"[{table}]: the importer wrote keys the spec does not declare: {sorted(unknown)}"
        for key in (k for k in declared[table] if k in raw[table]):
            value = raw[table][key]
            if isinstance(value, list | tuple) and value and isinstance(value[0], str):
                lines.append(f"{key} = [")
                lines += [f"    {_toml_value(v)}," for v in value]
                lines.append("]")
            else:
                lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        number = float(value) if abs(float(value)) > 1e-12 else 0.0  # no -0 or 1e-17 from rounding in frames
        text = f"{number:.10g}"
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {value!r}")
