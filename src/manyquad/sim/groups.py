"""Newton models by topology group: every robot of a mix, many worlds, one SolverMuJoCo per group.

SolverMuJoCo steps many worlds at once only when they share one topology (same bodies, joints,
shapes); per-world masses, link offsets, sizes, limits and gains may differ. So the robots of a
mix are split into groups by topology (:func:`group_by_topology`: all 12-joint robots in one,
the 16-joint robots in another), and each group gets its own model, solver and state.

A group exposes, on the device, which robot each world holds and where its joints sit, for the
batched kernels: arrays are world-major, legs ordered FL, FR, HL, HR.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import newton
import numpy as np
import warp as wp

from manyquad.control.constants import LEG_COUNT
from manyquad.robots.usd_reader import RobotAsset, load_robot_usd, read_robot_params, robot_usd_path
from manyquad.sim.terrain_config import GROUND_CONTACTS

CONTROL_MODES = ("torque", "drive")
"""``torque``: our PD kernel writes ``control.joint_f`` (explicit PD; the solver has no actuators).
``drive``: Newton's joint-target drive (MuJoCo position actuators, damping integrated implicitly)."""


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    physics_dt: float = 0.001
    """Physics step [s] (1 kHz, the paper's PD rate)."""
    control_mode: str = "torque"
    """One of :data:`CONTROL_MODES`."""
    njmax: int | None = 160
    """Constraint rows per world for MuJoCo. Newton's estimate (64) overflows once a fallen robot's links
    touch the ground: 17 shapes x up to 4 contacts x 4 pyramid rows would be the worst case."""
    nconmax: int | None = 48
    """Contacts per world for MuJoCo."""
    fixed_base_lift: float | None = None
    """If set, weld each base in the air, this fraction of its h above its nominal height (tests)."""
    ground_contact: str = "all"
    """One of :data:`GROUND_CONTACTS`."""
    newton_contacts: bool = False
    """Contacts from Newton's collision pipeline (``use_mujoco_contacts=False``) instead of MuJoCo's own: needed for
    a triangle-mesh ground, which MuJoCo would collide as its convex hull (``sim.terrain_grid``)."""

    def __post_init__(self):
        if self.control_mode not in CONTROL_MODES:
            raise ValueError(f"SimConfig.control_mode must be one of {CONTROL_MODES}, got {self.control_mode!r}")
        if self.ground_contact not in GROUND_CONTACTS:
            raise ValueError(f"SimConfig.ground_contact must be one of {GROUND_CONTACTS}, got {self.ground_contact!r}")
        if not 0.0 < self.physics_dt <= 0.01:
            raise ValueError(f"SimConfig.physics_dt must be in (0, 0.01] s, got {self.physics_dt}")


def topology_key(asset: RobotAsset) -> tuple[int, int, int]:
    """Robots with equal keys can share one SolverMuJoCo: (bodies, joint coords, shapes)."""
    b = asset.builder
    return (b.body_count, b.joint_coord_count, b.shape_count)


def group_by_topology(assets: Mapping[str, RobotAsset]) -> list[list[str]]:
    """Robot names grouped by topology, groups ordered by joint count, names in given order."""
    groups: dict[tuple, list[str]] = {}
    for name, asset in assets.items():
        groups.setdefault(topology_key(asset), []).append(name)
    return [groups[k] for k in sorted(groups, key=lambda k: (k[1], k))]


@dataclass
class RobotGroup:
    """One topology group: a Newton model of many heterogeneous worlds and its solver."""

    robots: list[str]
    """Robot names of this group; ``world_robot`` indexes into it."""
    assets: list[RobotAsset]
    world_robot_np: np.ndarray
    """(worlds,) robot index per world (host copy)."""
    model: newton.Model
    solver: newton.solvers.SolverMuJoCo
    state_0: newton.State
    state_1: newton.State
    control: newton.Control
    device: wp.Device
    config: SimConfig
    # Device index arrays for batched kernels (world-major):
    world_robot: wp.array = field(repr=False)
    """(worlds,) int32 robot index per world."""
    q_index: wp.array = field(repr=False)
    """(worlds, joints) int32 column of each leg joint in ``joint_q.reshape((worlds, coord_stride))``."""
    qd_index: wp.array = field(repr=False)
    """(worlds, joints) int32 column of each leg joint in ``joint_qd.reshape((worlds, dof_stride))``."""
    base_body: wp.array = field(repr=False)
    """(worlds,) int32 body index of each world's base."""
    foot_shape: wp.array = field(repr=False)
    """(worlds, 4) int32 shape index of each foot sphere."""
    base_shape: wp.array = field(repr=False)
    """(worlds,) int32 shape index of each base box."""
    collision: newton.CollisionPipeline | None = field(default=None, repr=False)
    """Newton's collision pipeline with ``SimConfig.newton_contacts`` (else None: MuJoCo finds its contacts)."""
    contacts: newton.Contacts | None = field(default=None, repr=False)
    """The pipeline's contact buffer, filled before every physics step."""

    def physics_step(self, state_in: newton.State, state_out: newton.State, dt: float) -> None:
        """One physics step of the group's solver (with Newton's contacts first, if the group uses them)."""
        if self.collision is not None:
            assert self.contacts is not None
            self.collision.collide(state_in, self.contacts)
        self.solver.step(state_in, state_out, self.control, self.contacts, dt)

    @property
    def world_count(self) -> int:
        return len(self.world_robot_np)

    @property
    def joint_count(self) -> int:
        """Leg joints per world (12 or 16)."""
        return self.assets[0].params.dof

    @property
    def coord_stride(self) -> int:
        return self.model.joint_coord_count // self.world_count

    @property
    def dof_stride(self) -> int:
        return self.model.joint_dof_count // self.world_count

    @property
    def body_stride(self) -> int:
        return self.model.body_count // self.world_count

    def worlds_of(self, robot: str) -> np.ndarray:
        return np.flatnonzero(self.world_robot_np == self.robots.index(robot))

    def world_param(self, read) -> np.ndarray:
        """A per-world numpy array of ``read(asset)``, e.g. ``group.world_param(lambda a: a.params.paper.h)``."""
        per_robot = [np.asarray(read(a)) for a in self.assets]
        return np.stack([per_robot[r] for r in self.world_robot_np])


def load_assets(
    names: Sequence[str],
    usd_dir: str | Path | None = None,
    config: SimConfig | None = None,
    robot_dirs: Sequence[str | Path] = (),
    gain_scale: Mapping[str, float] | None = None,
) -> dict[str, RobotAsset]:
    """Import each named robot once: from ``usd_dir`` if given, else as :func:`robot_usd_path` finds it (a USD
    path, the committed library, or a folder of ``robot_dirs``); ``gain_scale``: robot name -> factor on its file's
    PD gains (:func:`scale_pd_gains`)."""
    gain_scale = gain_scale or {}
    unknown = sorted(set(gain_scale) - set(names))
    if unknown:
        raise ValueError(f"gain scale names robots not in the mix: {', '.join(unknown)}")
    lift = (config or SimConfig()).fixed_base_lift
    assets = {}
    for name in names:
        path = Path(usd_dir) / f"{name}.usda" if usd_dir else robot_usd_path(name, robot_dirs)
        height = None
        if lift is not None:
            params = read_robot_params(path)
            height = params.nominal_base_z + lift * params.paper.h
        asset = load_robot_usd(path, fixed_base_height=height)
        assets[name] = scale_pd_gains(asset, gain_scale[name]) if name in gain_scale else asset
    return assets


def scale_pd_gains(asset: RobotAsset, scale: float) -> RobotAsset:
    """The asset with Kp times ``scale`` and Kd times its square root: the joint gets stiffer with the damping ratio
    of a PD about a fixed load kept (zeta = Kd / (2 sqrt(Kp m)))."""
    if not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"{asset.path}: PD gain scale must be finite and positive, got {scale}")
    paper = asset.params.paper
    paper = dataclasses.replace(paper, kp=paper.kp * scale, kd=paper.kd * math.sqrt(scale))
    return dataclasses.replace(asset, params=dataclasses.replace(asset.params, paper=paper))


def _world_layout(mix: Mapping[str, int], names: list[str]) -> np.ndarray:
    """World -> robot index, robots interleaved so that any prefix of worlds mixes every robot."""
    order = []
    remaining = {n: mix[n] for n in names}
    while any(remaining.values()):
        for i, n in enumerate(names):
            if remaining[n] > 0:
                order.append(i)
                remaining[n] -= 1
    return np.array(order, dtype=np.int32)


def solver_options(config: SimConfig) -> dict[str, Any]:
    """The ``SolverMuJoCo`` keyword arguments of every group (``sim.mjcf_export`` writes that same solver's MJCF)."""
    options: dict[str, Any] = {"separate_worlds": True, "njmax": config.njmax, "nconmax": config.nconmax}
    if config.newton_contacts:
        options["use_mujoco_contacts"] = False
    return options


def build_model(
    robots: Sequence[RobotAsset],
    world_robot: np.ndarray,
    device: wp.Device | str | None,
    config: SimConfig,
    ground: Callable[[newton.ModelBuilder], None] | None = None,
) -> newton.Model:
    """The scene of a group: world ``w`` holds ``robots[world_robot[w]]`` (without its drives in torque mode), then
    the ground (``ground``, default Newton's ground plane), finalized on ``device``."""
    builders = [a.builder for a in robots]
    if config.control_mode == "torque":
        builders = [_without_drives(b) for b in builders]
    if config.ground_contact == "feet_and_base":
        builders = [_only_feet_and_base_collide(b, a) for b, a in zip(builders, robots, strict=True)]
    scene = newton.ModelBuilder()
    for r in world_robot:
        scene.add_world(builders[r])
    if ground is None:
        scene.add_ground_plane()
    else:
        ground(scene)
    return scene.finalize(device=device)


def build_group(
    names: list[str],
    mix: Mapping[str, int],
    assets: Mapping[str, RobotAsset],
    device: str | wp.Device | None = None,
    config: SimConfig | None = None,
    ground: Callable[[newton.ModelBuilder], None] | None = None,
) -> RobotGroup:
    """One model holding ``mix[name]`` worlds of each robot in ``names`` (which must share a topology).

    ``ground`` adds the ground to the scene builder, after the worlds, as global shapes (default: Newton's
    ground plane at z = 0; see :func:`manyquad.sim.terrain.make_ground`).
    """
    config = config or SimConfig()
    device = wp.get_device(device)
    keys = {topology_key(assets[n]) for n in names}
    if len(keys) != 1:
        raise ValueError(f"robots {names} do not share one topology (bodies, coords, shapes): {sorted(keys)}")
    world_robot = _world_layout(mix, names)
    model = build_model([assets[n] for n in names], world_robot, device, config, ground)
    assert model.shape_world is not None and model.joint_q is not None and model.joint_qd is not None  # robots: joints
    solver = newton.solvers.SolverMuJoCo(model, **solver_options(config))

    group_assets = [assets[n] for n in names]
    worlds = len(world_robot)
    shape_world = model.shape_world.numpy()
    shape_stride = int(np.count_nonzero(shape_world == 0))  # global shapes (the ground) belong to no world
    first = group_assets[0]
    # Same topology: every world's joints sit at the same columns; per-world arrays stay general.
    q_cols = np.tile(first.joint_coords.reshape(1, -1), (worlds, 1))
    qd_cols = np.tile(first.joint_dofs.reshape(1, -1), (worlds, 1))
    body_stride = model.body_count // worlds
    shape_offset = int(np.flatnonzero(shape_world == 0)[0])
    foot_shape = shape_offset + np.arange(worlds)[:, None] * shape_stride + first.foot_shapes[None, :]
    base_shape = shape_offset + np.arange(worlds) * shape_stride + first.base_shape

    def dev(a: np.ndarray) -> wp.array:
        return wp.array(np.ascontiguousarray(a, dtype=np.int32), dtype=wp.int32, device=device)

    collision = contacts = None
    if config.newton_contacts:
        collision = newton.CollisionPipeline(model, rigid_contact_max=solver.get_max_contact_count())
        contacts = collision.contacts()
    state_0, state_1 = model.state(), model.state()
    # Body poses of the standing pose. Newton's own annotations disagree: Model.joint_q is wp.array[wp.float32],
    # eval_fk takes wp.array[float] (the same arrays to Warp, whose kernel `float` is float32).
    newton.eval_fk(model, model.joint_q, model.joint_qd, state_0)  # type: ignore[arg-type]
    return RobotGroup(
        robots=list(names),
        assets=group_assets,
        world_robot_np=world_robot,
        model=model,
        solver=solver,
        state_0=state_0,
        state_1=state_1,
        control=model.control(),
        device=device,
        config=config,
        world_robot=dev(world_robot),
        q_index=dev(q_cols),
        qd_index=dev(qd_cols),
        base_body=dev(np.arange(worlds) * body_stride),
        foot_shape=dev(foot_shape.reshape(worlds, LEG_COUNT)),
        base_shape=dev(base_shape),
        collision=collision,
        contacts=contacts,
    )


def _without_drives(robot: newton.ModelBuilder) -> newton.ModelBuilder:
    """A copy of the robot whose leg joints have no built-in drive (our PD kernel applies torques)."""
    robot = copy.deepcopy(robot)
    for j, joint_type in enumerate(robot.joint_type):
        mode = newton.JointTargetMode.EFFORT if joint_type == newton.JointType.REVOLUTE else newton.JointTargetMode.NONE
        for d in range(robot.joint_qd_start[j], robot.joint_qd_start[j] + sum(robot.joint_dof_dim[j])):
            robot.joint_target_mode[d] = int(mode)
            robot.joint_target_ke[d] = 0.0
            robot.joint_target_kd[d] = 0.0
    return robot


def _only_feet_and_base_collide(robot: newton.ModelBuilder, asset: RobotAsset) -> newton.ModelBuilder:
    """A copy of the robot whose shapes other than the feet and the base collide with nothing."""
    robot = copy.deepcopy(robot)
    keep = {int(shape) for shape in asset.foot_shapes} | {int(asset.base_shape)}
    for shape in range(robot.shape_count):
        if shape not in keep:
            robot.shape_flags[shape] &= ~int(newton.ShapeFlags.COLLIDE_SHAPES)
    return robot


def build_groups(
    mix: Mapping[str, int],
    device: str | wp.Device | None = None,
    config: SimConfig | None = None,
    usd_dir: str | Path | None = None,
    groups: Sequence[Sequence[str]] | None = None,
    ground: Callable[[newton.ModelBuilder], None] | None = None,
    robot_dirs: Sequence[str | Path] = (),
    gain_scale: Mapping[str, float] | None = None,
) -> list[RobotGroup]:
    """One :class:`RobotGroup` per topology group of ``mix`` ({robot name: world count}).

    ``ground``: passed to each :func:`build_group` (default: Newton's ground plane); ``robot_dirs``: folders of
    robot ``.usda`` files that names may refer to; ``gain_scale``: per robot, a factor on its PD gains
    (:func:`load_assets`).
    """
    for name, count in mix.items():
        if not isinstance(count, int) or count < 1:
            raise ValueError(f"robot mix: {name!r} needs a positive integer world count, got {count!r}")
    if not mix:
        raise ValueError("robot mix is empty")
    assets = load_assets(list(mix), usd_dir, config, robot_dirs, gain_scale)
    groups = groups or group_by_topology(assets)
    return [build_group(list(g), mix, assets, device, config, ground) for g in groups]
