"""Robot files for the importer's tests: a manyquad spec written as MuJoCo MJCF (through ``mujoco.MjSpec``) or as
URDF (a small writer), the way robot description files are laid out: a floating base, one body (link) per leg
segment with a hinge joint, the foot as a jointless link carrying a sphere, masses per body.

:class:`Variant` changes the file but not the robot: axes along -x/-y (limits negated), body frames turned about
z, legs written in another order, a world pose for the base; or it breaks the robot: a leg left out, a tilted
axis, an extra chain (a tail), a collision mesh whose file is missing.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from manyquad.robots.spec import LEFT_LEGS, RobotSpec

LEG_LABELS = ("LF", "RF", "LH", "RH")
"""Leg names in the files (ANYmal's), so that the importer cannot lean on ours."""
TAIL_MASS = 0.1


@dataclass(frozen=True)
class Variant:
    flip: bool = False
    """Left abduction axes along -x and all pitch axes along -y, their limits and angles negated."""
    rotate: bool = False
    """Thigh and lower frames turned +90 deg about z (the joint axes then read (1, 0, 0) or so), and the base
    placed with a 30 deg yaw in the world (MJCF)."""
    leg_order: tuple[int, ...] = (0, 1, 2, 3)
    """Legs (our order FL, FR, HL, HR) in the order they are written; leave one out for a missing leg."""
    tilt_deg: float = 0.0
    """FL abduction axis turned about z by this angle."""
    tail: bool = False
    """An extra chain on the base: a tail with one hinge."""
    keyframe: bool = True
    """MJCF: a "home" keyframe holding the nominal pose."""
    missing_mesh: bool = False
    """A collision mesh on the base whose file does not exist."""


def _rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.reshape(-1))
    return q


@dataclass
class _Body:
    name: str
    parent: int
    """Index of the parent body in the list; -1 for the base."""
    pos: np.ndarray
    """Origin in the base frame [m]."""
    rot: np.ndarray
    """Frame in the base frame."""
    mass: float
    joint: str | None = None
    axis: np.ndarray | None = None
    """Joint axis in the base frame."""
    limits: tuple[float, float] = (0.0, 0.0)
    """In the file's convention (after any flip) [rad]."""
    q_home: float = 0.0
    torque: float = 0.0
    velocity: float = 0.0
    armature: float = 0.0
    foot_radius: float | None = None
    """A collision sphere of this radius at the body's origin."""


def robot_bodies(spec: RobotSpec, variant: Variant = Variant()) -> list[_Body]:
    """The robot's leg bodies, in the base frame, with the variant applied."""
    bodies: list[_Body] = []
    n = spec.joints_per_leg
    seg_mass = [spec.leg.hip_mass, spec.leg.thigh_mass, spec.leg.calf_mass, spec.leg.foot_segment_mass or 0.0][:n]
    roles = ("HAA", "HFE", "KFE", "AFE")
    for leg in variant.leg_order:
        v = spec.leg_vectors(leg)
        limits = spec.joint_limits(leg)
        q_home = spec.nominal_q(leg)
        links = [v["abd_offset"], v["thigh"], v["calf"], v["foot"]][:n]
        pos = v["hip_pos"].copy()
        parent = -1
        for k in range(n):
            axis = np.array([1.0, 0.0, 0.0]) if k == 0 else np.array([0.0, 1.0, 0.0])
            if k == 0 and leg == 0 and variant.tilt_deg:
                axis = _rz(variant.tilt_deg) @ axis
            flip = variant.flip and (k > 0 or leg in LEFT_LEGS)  # HyQ's left abd axes, Mini Cheetah's pitch axes
            sign = -1.0 if flip else 1.0
            lo, hi = limits[k]
            rot = _rz(90.0) if variant.rotate and k > 0 else np.eye(3)
            bodies.append(
                _Body(
                    name=f"{LEG_LABELS[leg]}_{('HIP', 'THIGH', 'SHANK', 'FOOTSEG')[k]}",
                    parent=parent,
                    pos=pos.copy(),
                    rot=rot,
                    mass=seg_mass[k],
                    joint=f"{LEG_LABELS[leg]}_{roles[k]}",
                    axis=sign * axis,
                    limits=(lo, hi) if sign > 0 else (-hi, -lo),
                    q_home=sign * q_home[k],
                    torque=spec.joints.max_torque[k],
                    velocity=spec.joints.max_velocity[k],
                    armature=spec.joints.armature[k],
                )
            )
            parent = len(bodies) - 1
            pos = pos + links[k]
        # The foot: a jointless link carrying the sphere (massless where the spec's foot has no mass).
        foot = _Body(f"{LEG_LABELS[leg]}_FOOT", parent, pos, bodies[parent].rot, spec.leg.foot_mass)
        foot.foot_radius = spec.leg.foot_radius
        bodies.append(foot)
    if variant.tail:
        box_x = spec.base.box[0]
        bodies.append(
            _Body(
                "TAIL",
                -1,
                np.array([-0.5 * box_x, 0.0, 0.0]),
                np.eye(3),
                TAIL_MASS,
                joint="TAIL_JOINT",
                axis=np.array([0.0, 1.0, 0.0]),
                limits=(-1.0, 1.0),
                torque=1.0,
                velocity=1.0,
            )
        )
    return bodies


def _inertia(mass: float) -> list[float]:
    return [max(mass, 1e-3) * 1e-4] * 3


def write_mjcf(spec: RobotSpec, variant: Variant = Variant()) -> str:
    """The robot as MJCF text: a free base, the legs, motors with the torque limits, a "home" keyframe."""
    s = mujoco.MjSpec()
    s.modelname = spec.display_name
    s.compiler.degree = False
    base_rot = _rz(30.0) if variant.rotate else np.eye(3)
    base = s.worldbody.add_body(name="trunk", pos=[0.2, -0.1, 1.0], quat=_quat(base_rot))
    base.add_freejoint(name="root")
    base.explicitinertial = True
    base.mass = spec.base.mass
    base.ipos = list(spec.base.box_offset)
    base.inertia = _inertia(spec.base.mass)
    base.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=0.5 * np.array(spec.base.box), pos=list(spec.base.box_offset))
    bodies = robot_bodies(spec, variant)
    made, home = [], [0.2, -0.1, 1.0, *_quat(base_rot)]
    for body in bodies:
        parent = bodies[body.parent] if body.parent >= 0 else None
        parent_pos, parent_rot = (np.zeros(3), np.eye(3)) if parent is None else (parent.pos, parent.rot)
        b = (base if parent is None else made[body.parent]).add_body(
            name=body.name,
            pos=parent_rot.T @ (body.pos - parent_pos),
            quat=_quat(parent_rot.T @ body.rot),
        )
        if body.mass > 0.0:  # ipos too: MuJoCo writes an <inertial> only with all three set
            b.mass, b.ipos, b.inertia = body.mass, [0.0, 0.0, 0.0], _inertia(body.mass)
            b.explicitinertial = True
        if body.joint is not None:
            j = b.add_joint(
                name=body.joint,
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=body.rot.T @ body.axis,
                range=list(body.limits),
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                armature=body.armature,
            )
            s.add_actuator(
                name=f"{body.joint}_motor",
                target=j.name,
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                ctrlrange=[-body.torque, body.torque],
                ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            )
            home.append(body.q_home)
        if body.foot_radius is not None:
            # A massless MJCF body would take the sphere's mass (density 1000): then the sphere goes on the segment.
            holder = b if body.mass > 0.0 else made[body.parent]
            pos = np.zeros(3) if body.mass > 0.0 else bodies[body.parent].rot.T @ (body.pos - bodies[body.parent].pos)
            holder.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[body.foot_radius, 0, 0], pos=pos)
        made.append(b)
    if variant.keyframe:
        s.add_key(name="home", qpos=home)
    return s.to_xml()


def write_urdf(spec: RobotSpec, variant: Variant = Variant()) -> str:
    """The robot as URDF text: a massless root link fixed to the trunk (as Unitree's files), revolute joints with
    effort and velocity limits, feet as fixed links with a collision sphere."""
    robot = ET.Element("robot", name=spec.name)
    ET.SubElement(robot, "link", name="base")
    trunk = ET.SubElement(robot, "link", name="trunk")
    _inertial(trunk, spec.base.mass, np.array(spec.base.box_offset))
    collision = ET.SubElement(trunk, "collision")
    ET.SubElement(collision, "origin", xyz=_xyz(spec.base.box_offset), rpy="0 0 0")
    ET.SubElement(ET.SubElement(collision, "geometry"), "box", size=_xyz(spec.base.box))
    if variant.missing_mesh:
        visual = ET.SubElement(ET.SubElement(trunk, "visual"), "geometry")
        ET.SubElement(visual, "mesh", filename="package://robot_description/meshes/trunk.dae")
        mesh = ET.SubElement(ET.SubElement(trunk, "collision"), "geometry")
        ET.SubElement(mesh, "mesh", filename="package://robot_description/meshes/trunk.stl")
    _joint(robot, "base_to_trunk", "fixed", "base", "trunk", np.zeros(3), 0.0)
    bodies = robot_bodies(spec, variant)
    for body in bodies:
        link = ET.SubElement(robot, "link", name=body.name)
        if body.mass > 0.0:
            _inertial(link, body.mass, np.zeros(3))
        if body.foot_radius is not None:
            geometry = ET.SubElement(ET.SubElement(link, "collision"), "geometry")
            ET.SubElement(geometry, "sphere", radius=_num(body.foot_radius))
        parent = bodies[body.parent] if body.parent >= 0 else None
        parent_pos, parent_rot = (np.zeros(3), np.eye(3)) if parent is None else (parent.pos, parent.rot)
        yaw = math.degrees(math.atan2((parent_rot.T @ body.rot)[1, 0], (parent_rot.T @ body.rot)[0, 0]))
        joint = _joint(
            robot,
            body.joint or f"{body.name}_fixed",
            "revolute" if body.joint else "fixed",
            "trunk" if parent is None else parent.name,
            body.name,
            parent_rot.T @ (body.pos - parent_pos),
            yaw,
        )
        if body.joint is not None:
            assert body.axis is not None
            ET.SubElement(joint, "axis", xyz=_xyz(body.rot.T @ body.axis))
            lo, hi = body.limits
            ET.SubElement(
                joint, "limit", lower=_num(lo), upper=_num(hi), effort=_num(body.torque), velocity=repr(body.velocity)
            )
    return ET.tostring(robot, encoding="unicode")


def _inertial(link: ET.Element, mass: float, com: np.ndarray) -> None:
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_xyz(com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=_num(mass))
    i = _inertia(mass)[0]
    ET.SubElement(inertial, "inertia", ixx=_num(i), iyy=_num(i), izz=_num(i), ixy="0", ixz="0", iyz="0")


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, xyz: np.ndarray, yaw_deg: float):
    joint = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=_xyz(xyz), rpy=f"0 0 {_num(math.radians(yaw_deg))}")
    return joint


def _xyz(v) -> str:
    return " ".join(_num(x) for x in v)


def _num(x: float) -> str:
    return repr(float(x))  # full precision (numpy 2 scalars would print as np.float64(...))
