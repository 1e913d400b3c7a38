"""``manyquad sim2sim``: the exported ONNX policy in native MuJoCo (C, CPU), against our env for the same policy.

Per robot, the MJCF file of :mod:`manyquad.sim.mjcf_export` (the env's Newton model written by MuJoCo; no
actuators) is stepped by ``mujoco.mj_step1``/``mj_step2`` at the physics rate, and the numpy
:class:`~manyquad.evaluation.deploy.DeploymentController` with onnxruntime closes the loop: the policy at the control
rate, CPG, pattern formation and IK at every physics step. Nothing from Warp or Newton runs in the loop (Newton
only imports the robot's USD for its parameters, and writes the MJCF when no ``--mjcf-dir`` is given).

The loop reproduces the env's (``envs/env.py``, ``kernels/env_step.py``, ``kernels/joint_pd.py``):

- **Start and reset:** the env's reset pose without its noise: base at the origin, ``drop_height`` above its
  nominal height, level, yaw 0, at rest; joints at the nominal angles; oscillators at ``r = mu_min``, phase 0,
  previous action -1 (``DeploymentController.reset``). MuJoCo's data is reset too (warm start, applied forces).
- **Torques:** ``tau = clip(Kp (q* - q) + Kd (ff q*' - q'), -tau_max, tau_max)`` with ``ff`` the checkpoint's
  ``pd_velocity_feedforward``, written into ``data.qfrc_applied`` on the leg joints' DOFs before each
  ``mj_step2`` (the env writes the same torque into Newton's ``joint_f``, which SolverMuJoCo copies into
  ``qfrc_applied``).
- **Sensors** (``SensorReadings``), read after ``mj_step1`` (positions and velocities of the current state):
  the base quaternion (MuJoCo's w, x, y, z reordered to x, y, z, w); the linear velocity of the base's centre of
  mass in the base frame (what Newton's free-joint ``joint_qd`` holds, in the world frame: MuJoCo's free-joint
  ``qvel[0:3]`` is the body origin's world velocity, so ``v_b = R^T v_origin + omega_b x c`` with ``c`` the base's
  ``body_ipos``); the angular velocity in the base frame (MuJoCo's ``qvel[3:6]`` already is); the leg joints'
  ``qpos``; foot contacts from the foot sphere's height, as the env's observation: lowest point within
  ``FOOT_CONTACT_HEIGHT`` of the ground (z = 0), not from MuJoCo's contact list, so both sides use one rule.
- **Per control step** (after its physics steps): forward velocity ``dx / control_dt`` of the base origin, tilt
  (base z axis against the world's), a fall as in ``evaluate_step`` (base height below ``min_height_fraction`` of
  its nominal height, tilt above ``max_tilt``, the base box's lowest corner below ``base_contact_height``, or a
  state MuJoCo had to reset itself), the time-out after ``episode_length_s``; a fall or time-out resets the robot,
  a fall is counted. The yaw since reset is measured after the reset, as ``env.metrics()``.

Each side reports per robot ``forward_velocity`` (mean world-x velocity [m/s]), ``falls``, ``tilt_deg`` (mean),
``heading_change_deg`` (mean absolute yaw since reset), and the CPG frequency and duty factor, as
``evaluation.metrics`` defines them, and ``heading_velocity`` (:func:`heading_velocity`: along the robot's own
heading); the env side runs one env per robot with its reset noise off (``yaw_range``, ``joint_noise`` 0,
``random_phase`` False) and full-length episodes (``spread_time_outs`` False) on flat ground, so both start alike.

A policy that observes a velocity command (``deploy.OPTIONAL_BLOCKS``) runs under one fixed ``command`` (``manyquad
sim2sim --command VX,VY,WZ``; required for such a policy, refused for another): the native controller holds it
(``DeploymentController.set_command``), our env holds it as ``play --command`` does (``env.set_command``). Each side
then reports too the :data:`TRACKING_KEYS`: the heading-frame forward and lateral velocity and the yaw rate
measured over each control step as the env measures them (:func:`heading_frame_motion`), and ``tracking_error``,
``yaw_rate_error`` as ``evaluation.tracking`` defines them (:func:`tracking_summary`).

How far the two can agree: the physics agree step by step (``tests/evaluation/test_sim2sim.py``: 1e-4 over a 0.3 s
sweep into the joint limits) and the first observations to 1e-5, but a walking robot is chaotic: such differences
grow to different actions within about 0.3 s, and the heading drifts its own way on each side. The world-x
velocity pays for that drift (cos of the heading): with the committed policy (``policies/paper_h200.pt``), 20 s from
the one start, it differed by more than 10 % on ANYmal-B (-24 %), B1 (+24 %) and LittleDog (-17 %) where the
heading velocity agreed within 2.2 % on all 16 robots; our env alone, from the 8 starts of its default reset noise,
spreads ANYmal-B's world-x velocity over 1.25-1.62 m/s (native MuJoCo from 4 such starts: 1.49-1.63 m/s).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from manyquad.errors import ManyquadError
from manyquad.evaluation.deploy import DeploymentController, PolicyLayout, SensorReadings, policy_layout
from manyquad.sim.cpg_config import CpgConfig

if TYPE_CHECKING:
    import mujoco

    from manyquad.envs.config import EnvConfig
    from manyquad.robots.usd_reader import RobotAsset

SUMMARY_KEYS = (
    "forward_velocity",
    "heading_velocity",
    "falls",
    "tilt_deg",
    "heading_change_deg",
    "cpg_frequency_hz",
    "duty_factor",
)
"""What each side reports per robot (:func:`heading_velocity`; CPG frequency and duty factor: means over time and
legs)."""
TRACKING_KEYS = (
    "command",
    "forward_velocity_h",
    "lateral_velocity_h",
    "yaw_rate",
    "tracking_error",
    "yaw_rate_error",
)
"""What each side reports besides, under a velocity command (:func:`tracking_summary`)."""
Command = tuple[float, float, float]
"""A velocity command: v_x [m/s], v_y [m/s], yaw rate [rad/s] in the heading frame."""


@dataclass(frozen=True, kw_only=True)
class LoopSettings:
    """The env's timing, PD law, reset and fall criteria that the native loop reproduces: built from the policy's
    ``EnvConfig`` (:meth:`from_env_config`), so that the two sides cannot disagree."""

    physics_dt: float
    """Physics, CPG and PD period [s]; the MJCF's timestep must equal it."""
    control_dt: float
    """Policy period [s]."""
    velocity_feedforward: bool
    """The PD tracks the IK targets' rate (``EnvConfig.pd_velocity_feedforward``)."""
    drop_height: float
    """The base starts this far above its nominal height [m]."""
    episode_length_s: float
    """Time-out [s]: the robot is reset, no fall counted."""
    min_height_fraction: float
    max_tilt: float
    """[rad]"""
    base_contact_height: float
    """[m]"""
    foot_contact_height: float
    """A foot touches the ground when its sphere's lowest point is this close to it [m]."""
    cpg: CpgConfig | None = None
    """The CPG filters and frequency floor (``EnvConfig.cpg``); None: those the ONNX file records (``manyquad
    export``: ``CpgConfig.to_metadata``; the paper's CPG for a file without them)."""

    @property
    def substeps(self) -> int:
        return round(self.control_dt / self.physics_dt)

    @classmethod
    def from_env_config(cls, cfg: EnvConfig) -> LoopSettings:
        from manyquad.envs.env import FOOT_CONTACT_HEIGHT

        t = cfg.termination
        return cls(
            physics_dt=cfg.physics_dt,
            control_dt=cfg.control_dt,
            velocity_feedforward=cfg.pd_velocity_feedforward,
            drop_height=cfg.reset.drop_height,
            episode_length_s=cfg.episode_length_s,
            min_height_fraction=t.min_height_fraction,
            max_tilt=t.max_tilt,
            base_contact_height=t.base_contact_height,
            foot_contact_height=FOOT_CONTACT_HEIGHT,
            cpg=cfg.cpg,
        )


@dataclass(frozen=True)
class MjcfRobot:
    """An exported robot's MuJoCo model and where our quantities sit in it (found by name)."""

    path: Path
    model: mujoco.MjModel
    joint_qpos: np.ndarray
    """(J,) ``qpos`` address of each leg joint, leg-major ``[abd, hip, knee(, ankle)]`` for FL, FR, HL, HR."""
    joint_dof: np.ndarray
    """(J,) ``qvel``/``qfrc_applied`` address of each leg joint."""
    base_body: int
    base_qpos: int
    """``qpos`` address of the base's free joint (position, then quaternion w, x, y, z)."""
    base_dof: int
    """``qvel`` address of the base's free joint (origin velocity in the world, angular velocity in the body)."""
    base_geom: int
    foot_geoms: np.ndarray
    """(4,) the foot spheres, FL, FR, HL, HR."""


def load_mjcf_robot(path: str | Path, dof: int, physics_dt: float) -> MjcfRobot:
    """Load an exported robot and map our joint layout and shapes to its joints and geoms by name;
    :class:`ManyquadError` naming the file if it is not such a robot or its timestep is not ``physics_dt`` [s]."""
    import mujoco

    from manyquad.sim import mjcf_export as names

    path = Path(path)
    if not path.is_file():
        raise ManyquadError(f"{path}: no such MJCF file (write it with `manyquad export --mjcf DIR`)")
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ManyquadError(f"{path}: MuJoCo cannot load it: {str(exc).splitlines()[0]}") from None
    if not math.isclose(model.opt.timestep, physics_dt, rel_tol=1e-9):
        raise ManyquadError(f"{path}: timestep {model.opt.timestep:g} s, the policy's physics step is {physics_dt:g} s")

    def joint(name: str, kind: int) -> int:
        index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if index < 0 or model.jnt_type[index] != kind:
            raise ManyquadError(f"{path}: no {mujoco.mjtJoint(kind).name} joint named {name!r}")
        return index

    legs, hinge = range(4), mujoco.mjtJoint.mjJNT_HINGE
    joints = [joint(names.mjcf_joint_name(leg, j), hinge) for leg in legs for j in range(dof // 4)]
    base_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.mjcf_base_body_name())
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if base_body < 0 or len(free) != 1 or model.jnt_bodyid[free[0]] != base_body:
        raise ManyquadError(f"{path}: expected one free joint, on the body {names.mjcf_base_body_name()!r}")
    geom_of = {names.mjcf_geom_label(model.geom(g).name): g for g in range(model.ngeom)}

    def geom(label: str, kind: int) -> int:
        index = geom_of.get(label)
        if index is None or model.geom_type[index] != kind:
            raise ManyquadError(f"{path}: no {mujoco.mjtGeom(kind).name} geom named {label}_<index>")
        return index

    return MjcfRobot(
        path=path,
        model=model,
        joint_qpos=model.jnt_qposadr[joints].copy(),
        joint_dof=model.jnt_dofadr[joints].copy(),
        base_body=base_body,
        base_qpos=int(model.jnt_qposadr[free[0]]),
        base_dof=int(model.jnt_dofadr[free[0]]),
        base_geom=geom(names.base_geom_label(), mujoco.mjtGeom.mjGEOM_BOX),
        foot_geoms=np.array([geom(names.foot_geom_label(leg, dof), mujoco.mjtGeom.mjGEOM_SPHERE) for leg in legs]),
    )


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.array([q[1], q[2], q[3], q[0]])


def _yaw(q_wxyz: np.ndarray) -> float:
    w, x, y, z = q_wxyz
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class NativeLoop:
    """One robot in native MuJoCo, closed by the deployment controller (module docstring): :meth:`control_step`."""

    def __init__(
        self,
        robot: MjcfRobot,
        asset: RobotAsset,
        onnx_path: str | Path,
        settings: LoopSettings,
        command: Command | None = None,
    ):
        """``command``: the velocity command the controller holds (a commanded policy's; kept through resets)."""
        import mujoco

        self.mujoco = mujoco
        self.robot, self.params, self.settings = robot, asset.params, settings
        self.model = m = robot.model
        self.data = mujoco.MjData(m)
        self.controller = DeploymentController(
            asset.params,
            asset.geometry,
            onnx_path,
            physics_dt=settings.physics_dt,
            decimation=settings.substeps,
            cpg=settings.cpg,
        )
        if command is not None:
            self.controller.set_command(command)
        self.kp, self.kd = float(asset.params.paper.kp), float(asset.params.paper.kd)
        self.tau_max = asset.params.max_torque.reshape(-1)
        self.feedforward = 1.0 if settings.velocity_feedforward else 0.0
        self.com_b = m.body_ipos[robot.base_body].copy()  # the base's centre of mass in its frame
        self.foot_radius = m.geom_size[robot.foot_geoms, 0]
        self.box_half = m.geom_size[robot.base_geom]
        self.episode_steps = round(settings.episode_length_s / settings.control_dt)
        self.reset()

    def reset(self) -> None:
        """The env's reset pose without noise; MuJoCo's data (warm start, applied forces, warnings) from scratch."""
        d, r = self.data, self.robot
        self.mujoco.mj_resetData(self.model, d)
        height = self.params.nominal_base_z + self.settings.drop_height
        d.qpos[r.base_qpos : r.base_qpos + 7] = [0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0]
        d.qpos[r.joint_qpos] = self.params.nominal_q.reshape(-1)
        self.controller.reset()
        self.episode = 0

    def sensors(self) -> SensorReadings:
        """The readings of the current state; body and geom poses must be current (``mj_step1``)."""
        d, r = self.data, self.robot
        rot = d.xmat[r.base_body].reshape(3, 3)
        v = r.base_dof
        omega_b = d.qvel[v + 3 : v + 6].copy()
        return SensorReadings(
            base_quat=_wxyz_to_xyzw(d.qpos[r.base_qpos + 3 : r.base_qpos + 7]),
            base_lin_vel_b=rot.T @ d.qvel[v : v + 3] + np.cross(omega_b, self.com_b),
            base_ang_vel_b=omega_b,
            joint_q=d.qpos[r.joint_qpos].copy(),
            foot_contact=self._foot_contact().astype(np.float64),
        )

    def _foot_contact(self) -> np.ndarray:
        height = self.data.geom_xpos[self.robot.foot_geoms, 2] - self.foot_radius
        return height < self.settings.foot_contact_height

    def control_step(self) -> dict[str, Any]:
        """The control period's physics steps, then the env's metrics of that step (``forward_velocity`` [m/s],
        ``lin_vel_h`` (2,) [m/s] and ``yaw_rate`` [rad/s] (:func:`heading_frame_motion`), ``tilt`` [rad], ``fell``,
        ``done`` (a fall or the time-out), ``contact`` (4,), ``omega`` (4,) [rad/s]), and the base's ``yaw`` [rad]
        and ``base_xy`` [m] after any reset."""
        mujoco, m, d, r, c = self.mujoco, self.model, self.data, self.robot, self.controller
        xy_start, yaw_start = d.qpos[r.base_qpos : r.base_qpos + 2].copy(), self._base_yaw()
        for _ in range(self.settings.substeps):
            mujoco.mj_step1(m, d)  # positions and velocities of the current state: the sensors
            reading = self.sensors()
            q_des = c.step(reading)
            tau = self.kp * (q_des - reading.joint_q) + self.kd * (self.feedforward * c.qd_des - d.qvel[r.joint_dof])
            d.qfrc_applied[r.joint_dof] = np.clip(tau, -self.tau_max, self.tau_max)
            mujoco.mj_step2(m, d)
        mujoco.mj_kinematics(m, d)  # body and geom poses of the new state
        tilt = math.acos(min(max(d.xmat[r.base_body][8], -1.0), 1.0))  # R[2, 2]: the base z axis' world z
        box_rot = d.geom_xmat[r.base_geom].reshape(3, 3)
        lowest = d.geom_xpos[r.base_geom, 2] - float(np.abs(box_rot[2]) @ self.box_half)
        s = self.settings
        fell = bool(
            d.qpos[r.base_qpos + 2] < s.min_height_fraction * self.params.nominal_base_z
            or tilt > s.max_tilt
            or lowest < s.base_contact_height
            or d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0  # MuJoCo reset a diverged state itself
            or not np.all(np.isfinite(d.qpos))
        )
        displacement = d.qpos[r.base_qpos : r.base_qpos + 2] - xy_start
        lin_vel_h, yaw_rate = heading_frame_motion(displacement, yaw_start, self._base_yaw(), s.control_dt)
        step = {
            "forward_velocity": displacement[0] / s.control_dt,
            "lin_vel_h": lin_vel_h,
            "yaw_rate": yaw_rate,
            "tilt": tilt,
            "fell": fell,
            "contact": self._foot_contact(),
            "omega": c.omega.copy(),
        }
        self.episode += 1
        step["done"] = fell or self.episode >= self.episode_steps
        if step["done"]:
            self.reset()
        step["yaw"] = self._base_yaw()
        step["base_xy"] = d.qpos[r.base_qpos : r.base_qpos + 2].copy()
        return step

    def _base_yaw(self) -> float:
        q = self.robot.base_qpos
        return _yaw(self.data.qpos[q + 3 : q + 7])


def heading_frame_motion(
    displacement_xy: np.ndarray, yaw_start: float, yaw_end: float, control_dt: float
) -> tuple[np.ndarray, float]:
    """The env's measure of a control step (``kernels/base_motion.py``): the base origin's world displacement
    ``displacement_xy`` (2,) [m] as the mean velocity (v_x, v_y) [m/s] in the heading frame of the step's middle
    (``yaw_start`` plus half the turn, wrapped to [-pi, pi]), and the mean yaw rate, turn / ``control_dt`` [rad/s]."""
    turned = math.atan2(math.sin(yaw_end - yaw_start), math.cos(yaw_end - yaw_start))
    heading = yaw_start + 0.5 * turned
    c, s = math.cos(heading), math.sin(heading)
    dx, dy = float(displacement_xy[0]), float(displacement_xy[1])
    return np.array([c * dx + s * dy, -s * dx + c * dy]) / control_dt, turned / control_dt


def tracking_summary(command: np.ndarray, lin_vel_h: np.ndarray, yaw_rate: np.ndarray) -> dict[str, Any]:
    """:data:`TRACKING_KEYS` of one robot's control steps, as ``evaluation.tracking`` defines them (means over the
    steps, resets included): ``command`` (steps, 3) the command before each step, ``lin_vel_h`` (steps, 2) [m/s] and
    ``yaw_rate`` (steps,) [rad/s] measured over each; ``forward_velocity_h``, ``lateral_velocity_h`` [m/s] and
    ``yaw_rate`` [rad/s] are the measured means in the heading frame, ``command`` the mean command."""
    from manyquad.evaluation.tracking import step_errors  # here: the native-only path stays without torch and Warp

    linear_error, yaw_error = step_errors(command, lin_vel_h, yaw_rate)
    return {
        "command": [float(x) for x in np.mean(command, axis=0)],
        "forward_velocity_h": float(np.mean(lin_vel_h[:, 0])),
        "lateral_velocity_h": float(np.mean(lin_vel_h[:, 1])),
        "yaw_rate": float(np.mean(yaw_rate)),
        "tracking_error": float(np.mean(linear_error)),
        "yaw_rate_error": float(np.mean(yaw_error)),
    }


def heading_velocity(base_xy: np.ndarray, yaw: np.ndarray, done: np.ndarray, control_dt: float) -> float:
    """Mean velocity of the base along its heading [m/s]: per control step, its horizontal displacement projected
    on the direction of its yaw at the step's start, over ``control_dt`` [s]. Unlike the world-x velocity it does
    not depend on how far the robot drifted off the x axis, which the policy (no heading in its observation) does
    not control. ``base_xy`` (steps, 2) [m] and ``yaw`` (steps,) [rad] after each step (after a reset, if
    ``done``, whose steps are left out); each episode starts at the origin with yaw 0."""
    start_xy = np.vstack([np.zeros((1, 2)), base_xy[:-1]])
    start_yaw = np.concatenate([[0.0], yaw[:-1]])
    step = base_xy - start_xy
    along = (step[:, 0] * np.cos(start_yaw) + step[:, 1] * np.sin(start_yaw)) / control_dt
    kept = ~done.astype(bool)
    return float(np.mean(along[kept])) if kept.any() else 0.0


def episode_ends(fell: np.ndarray, episode_steps: int) -> np.ndarray:
    """Which control steps ended an episode (a fall, or the time-out ``episode_steps`` after the last reset), as
    the env decides them without spread time-outs."""
    done = np.zeros(len(fell), dtype=bool)
    length = 0
    for t, f in enumerate(fell):
        length += 1
        done[t] = bool(f) or length >= episode_steps
        length = 0 if done[t] else length
    return done


def native_series(loop: NativeLoop, seconds: float) -> dict[str, np.ndarray]:
    """``seconds`` [s] of control steps of the loop: each key of :meth:`NativeLoop.control_step` as an array
    (steps, ...), float64."""
    steps = [loop.control_step() for _ in range(max(1, round(seconds / loop.settings.control_dt)))]
    return {key: np.array([step[key] for step in steps], dtype=np.float64) for key in steps[0]}


def native_summary(series: dict[str, np.ndarray], control_dt: float, command: Command | None = None) -> dict[str, Any]:
    """The :data:`SUMMARY_KEYS` of :func:`native_series`' arrays, and with ``command`` the :data:`TRACKING_KEYS`."""
    summary = {
        "forward_velocity": float(np.mean(series["forward_velocity"])),
        "heading_velocity": heading_velocity(series["base_xy"], series["yaw"], series["done"], control_dt),
        "falls": int(np.sum(series["fell"])),
        "tilt_deg": math.degrees(float(np.mean(series["tilt"]))),
        "heading_change_deg": math.degrees(float(np.mean(np.abs(series["yaw"])))),
        "cpg_frequency_hz": float(np.mean(series["omega"]) / (2.0 * math.pi)),
        "duty_factor": float(np.mean(series["contact"])),
    }
    if command is not None:
        held = np.broadcast_to(np.asarray(command, dtype=np.float64), (len(series["yaw_rate"]), 3))
        summary |= tracking_summary(held, series["lin_vel_h"], series["yaw_rate"])
    return summary


def run_native(
    robot: MjcfRobot,
    asset: RobotAsset,
    onnx_path: str | Path,
    seconds: float,
    settings: LoopSettings,
    command: Command | None = None,
) -> dict[str, Any]:
    """``seconds`` of the policy on one robot in native MuJoCo (module docstring), under ``command`` if given; its
    summary (:func:`native_summary`)."""
    loop = NativeLoop(robot, asset, onnx_path, settings, command)
    return native_summary(native_series(loop, seconds), settings.control_dt, command)


def env_summaries(
    checkpoint: str | Path, robots: Sequence[str], seconds: float, device: str = "cpu", command: Command | None = None
) -> dict[str, dict[str, Any]]:
    """Our env for the checkpoint's policy: one env per robot, reset noise off, flat ground; per robot the
    :data:`SUMMARY_KEYS` of ``evaluation.metrics``, and with ``command`` (held by the env, as ``play --command``)
    the :data:`TRACKING_KEYS` of the env's own measures."""
    import torch

    from manyquad.evaluation.evaluate import evaluate
    from manyquad.evaluation.policy_env import make_policy_env
    from manyquad.sim.terrain_config import TerrainConfig
    from manyquad.training.policy_file import load_policy_checkpoint

    _, cfg = load_policy_checkpoint(checkpoint, device)
    reset = dataclasses.replace(
        cfg.env.reset, yaw_range=0.0, joint_noise=0.0, random_phase=False, spread_time_outs=False
    )  # every episode the full length, as the native loop's (and evaluation_env_config's, which this replaces)
    policy_env = make_policy_env(checkpoint, robots, device=device, reset=reset, terrain=TerrainConfig())
    if command is not None:
        policy_env.env.set_command(torch.as_tensor(command, dtype=torch.float32))
    result = evaluate(policy_env, seconds)
    rec, episode_steps = result.recording, policy_env.env_config.max_episode_length
    summaries = {}
    for row in result.rows:
        (env,) = rec.rows_of(row["robot"])
        done = episode_ends(rec.data["fell"][:, env], episode_steps)
        base_xy, yaw = rec.data["base_pos_w"][:, env, :2], rec.data["yaw_since_reset"][:, env]  # yaw at reset: 0
        summaries[row["robot"]] = {
            "forward_velocity": row["forward_velocity"],
            "heading_velocity": heading_velocity(base_xy, yaw, done, rec.control_dt),
            **{key: row[key] for key in ("falls", "tilt_deg", "heading_change_deg")},
            "cpg_frequency_hz": row["cpg_frequency_hz"]["mean"],
            "duty_factor": row["duty_factor"]["mean"],
        }
        if command is not None:
            measured = (rec.data[key][:, env] for key in ("command", "lin_vel_h", "yaw_rate"))
            summaries[row["robot"]] |= tracking_summary(*measured)
    return summaries


def check_onnx_policy(path: str | Path) -> PolicyLayout:
    """The layout of the ONNX policy ``path`` (what it observes); :class:`ManyquadError` (one line, naming the file)
    unless it is one that onnxruntime loads and the deployment controller drives (``deploy.policy_layout``)."""
    import onnxruntime

    path = Path(path)
    if not path.is_file():
        raise ManyquadError(f"{path}: no such ONNX file")
    try:
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for unreadable or invalid models
        raise ManyquadError(f"{path}: not an ONNX model onnxruntime can load: {str(exc).splitlines()[0]}") from None
    try:
        return policy_layout(session, path)
    except ValueError as exc:
        raise ManyquadError(str(exc)) from None


def check_command(policy: str | Path, layout: PolicyLayout, command: Command | None) -> None:
    """:class:`ManyquadError` naming the policy if it observes a velocity command and none is given, or is given
    one that it does not observe."""
    if layout.observes_command and command is None:
        raise ManyquadError(
            f"{policy}: the policy observes a velocity command (trained with [env.commands]); pass --command VX,VY,WZ"
            " (v_x [m/s], v_y [m/s], yaw rate [rad/s]), e.g. --command 0.5,0,0"
        )
    if command is not None and not layout.observes_command:
        raise ManyquadError(
            f"--command: {policy} observes no velocity command (trained without [env.commands]): it cannot follow one"
        )


def sim2sim(
    robots: Sequence[str],
    *,
    onnx: str | Path | None = None,
    checkpoint: str | Path | None = None,
    seconds: float = 20.0,
    mjcf_dir: str | Path | None = None,
    command: Command | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Per robot: ``native`` (MuJoCo) and ``env`` (ours; None without a checkpoint) summaries and the ratio
    ``velocity_ratio`` = native / ours of the forward velocity.

    ``onnx``: the policy (default: the checkpoint's actor, exported to a temporary file). ``checkpoint``: runs our
    env too, and gives the loop its settings (else ``EnvConfig``'s defaults, and the CPG the ONNX file records).
    ``mjcf_dir``: ``<robot>.xml`` files of ``manyquad export --mjcf`` (default: exported to a temporary folder
    first). ``command``: the velocity command both sides hold, required by a policy that observes one and refused
    by one that does not (:func:`check_command`); the summaries then hold the :data:`TRACKING_KEYS` too.
    """
    from manyquad.envs.config import EnvConfig
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

    if onnx is None and checkpoint is None:
        raise ManyquadError("sim2sim needs --onnx or --checkpoint")
    say = progress or (lambda _: None)
    if checkpoint is not None:
        from manyquad.training.policy_file import load_policy_checkpoint

        settings = LoopSettings.from_env_config(load_policy_checkpoint(checkpoint, "cpu")[1].env)
    else:
        settings = dataclasses.replace(LoopSettings.from_env_config(EnvConfig()), cpg=None)  # the ONNX file's
    policy_name = onnx if onnx is not None else checkpoint
    with tempfile.TemporaryDirectory(prefix="manyquad_sim2sim_") as tmp:
        if onnx is None:
            from manyquad.evaluation.export import export_onnx

            assert checkpoint is not None
            onnx = export_onnx(checkpoint, Path(tmp) / "policy.onnx")[0]
        assert policy_name is not None
        check_command(policy_name, check_onnx_policy(onnx), command)
        ours: dict[str, dict[str, Any]] = {}
        if checkpoint is not None:
            start = time.perf_counter()
            ours = env_summaries(checkpoint, robots, seconds, command=command)
            say(f"our env: {len(robots)} robot(s), {seconds:g} s each, in {time.perf_counter() - start:.0f} s")
        rows = []
        for name in robots:
            start = time.perf_counter()
            asset = load_robot_usd(robot_usd_path(name))
            path = _mjcf_file(name, mjcf_dir, Path(tmp), settings.physics_dt)
            robot = load_mjcf_robot(path, asset.params.dof, settings.physics_dt)
            native = run_native(robot, asset, onnx, seconds, settings, command)
            rows.append(_row(name, native, ours.get(name)))
            say(f"{_progress_line(rows[-1])}; {seconds:g} s in {time.perf_counter() - start:.1f} s")
    return rows


def _mjcf_file(name: str, mjcf_dir: str | Path | None, tmp: Path, physics_dt: float) -> Path:
    """``mjcf_dir/<robot>.xml``, or without ``mjcf_dir`` the robot exported into ``tmp`` now."""
    from manyquad.robots.usd_reader import robot_stem

    if mjcf_dir is not None:
        return Path(mjcf_dir) / f"{robot_stem(name)}.xml"
    from manyquad.sim.mjcf_export import export_mjcf

    return export_mjcf(name, tmp / f"{robot_stem(name)}.xml", physics_dt=physics_dt)


def _row(name: str, native: dict[str, Any], env: dict[str, Any] | None) -> dict[str, Any]:
    ratio = None
    if env is not None and env["forward_velocity"] != 0.0:
        ratio = native["forward_velocity"] / env["forward_velocity"]
    return {"robot": name, "native": native, "env": env, "velocity_ratio": ratio}


def _progress_line(row: dict[str, Any]) -> str:
    native, env = row["native"], row["env"]
    text = f"{row['robot']}: native MuJoCo v_x {native['forward_velocity']:.3f} m/s, {native['falls']} falls"
    if "tracking_error" in native:
        text += f", err_v {native['tracking_error']:.3f} m/s, err_wz {native['yaw_rate_error']:.3f} rad/s"
    if env is not None:
        text += f" (ours {env['forward_velocity']:.3f} m/s, {env['falls']} falls"
        if "tracking_error" in env:
            text += f", err_v {env['tracking_error']:.3f} m/s, err_wz {env['yaw_rate_error']:.3f} rad/s"
        text += ")"
    return text
