"""One robot in native MuJoCo (C, CPU), closed by the numpy deployment controller: the native side of
``manyquad sim2sim`` (:mod:`manyquad.evaluation.sim2sim`) and the robot model of ``manyquad video``.

The robot is the MJCF file of :mod:`manyquad.sim.mjcf_export` (the env's Newton model written by MuJoCo; no
actuators), stepped by ``mujoco.mj_step1``/``mj_step2`` at the physics rate; the
:class:`~manyquad.policy.deploy.DeploymentController` with onnxruntime runs the policy at the control rate and
CPG, pattern formation and IK at every physics step. Nothing from Warp or Newton runs in the loop.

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
- **Perturbations** (``LoopSettings.perturbations``, the env's ``[env.perturbations]``): applied natively with the
  env's draws for the robot's key (:mod:`manyquad.evaluation.native_perturbations`): the model's terms on a copy of
  the mujoco model, the motor and gain factors in the PD above, the latency and the observation noise in the
  controller, the pushes on the free joint's velocity. The loop counts control steps as the env's random numbers do.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from manyquad.control.config import CpgConfig
from manyquad.control.numpy_control import F_MAX_HZ
from manyquad.envs.perturbation_config import PerturbationConfig
from manyquad.envs.perturbation_draws import world_seed_key
from manyquad.errors import ManyquadError
from manyquad.evaluation.native_perturbations import NativePerturbations, PerturbedController
from manyquad.policy.deploy import DeploymentController, SensorReadings

if TYPE_CHECKING:
    import mujoco

    from manyquad.envs.config import EnvConfig
    from manyquad.robots.usd_reader import RobotAsset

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
    pd_gain_scale: Mapping[str, float] = field(default_factory=dict)
    """Robot name -> factor on its PD gains (``EnvConfig.pd_gain_scale``; :func:`manyquad.sim.groups.scale_pd_gains`
    applies it to the asset the loop is given)."""
    frequency_max_hz: Mapping[str, float] | None = None
    """Robot name -> the top of its frequency command range [Hz] (``EnvConfig.frequency_max_hz``; a robot not named:
    the paper's 5 Hz); None: those the ONNX file records (``deploy.FREQUENCY_MAX_METADATA``)."""
    perturbations: PerturbationConfig = field(default_factory=PerturbationConfig)
    """The env's perturbations (``EnvConfig.perturbations``), applied natively (``native_perturbations``)."""
    seed: int = 0
    """The env's seed (``EnvConfig.seed``): with the robot's key, the perturbations' draws."""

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
            pd_gain_scale=dict(cfg.pd_gain_scale),
            frequency_max_hz=dict(cfg.frequency_max_hz),
            perturbations=cfg.perturbations,
            seed=cfg.seed,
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
        seed_key: int | None = None,
    ):
        """``command``: the velocity command the controller holds (a commanded policy's; kept through resets).
        ``seed_key``: the robot's env's key into the random numbers of ``settings.perturbations``
        (``envs.perturbation_draws.world_seed_key``; default: that of the first env of ``asset``'s robot)."""
        import mujoco

        self.mujoco = mujoco
        self.robot, self.params, self.settings = robot, asset.params, settings
        perturbations = None
        if settings.perturbations != PerturbationConfig():
            key = world_seed_key(asset.params.name, 0) if seed_key is None else seed_key
            perturbations = NativePerturbations(settings.perturbations, settings.seed, key, settings.control_dt)
        self.perturbations = perturbations
        """The env's perturbations of this robot, drawn as the env's (``native_perturbations``); None: none."""
        self.model = m = (
            robot.model
            if perturbations is None
            else perturbations.perturbed_model(robot.model, robot.base_body, robot.joint_dof)
        )
        self.data = mujoco.MjData(m)
        ceilings = settings.frequency_max_hz
        self.controller = (DeploymentController if perturbations is None else PerturbedController)(
            asset.params,
            asset.geometry,
            onnx_path,
            physics_dt=settings.physics_dt,
            decimation=settings.substeps,
            cpg=settings.cpg,
            frequency_max_hz=None if ceilings is None else ceilings.get(asset.params.name, F_MAX_HZ),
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
        self.counter = 0
        """Control steps since the loop was built (the env's random-number counter)."""
        self.torque_scale, self.kp_scale, self.kd_scale = 1.0, 1.0, 1.0
        self.push_steps_left = 0
        self.push_velocity = np.zeros(3)
        """The push of the last control step, world frame [m/s] (zero without one)."""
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
        p = self.perturbations
        if p is not None:
            draws = p.reset_draws(self.counter)
            self.torque_scale, self.kp_scale, self.kd_scale = draws.torque_scale, draws.kp_scale, draws.kd_scale
            assert isinstance(self.controller, PerturbedController)
            self.controller.set_latency(draws.latency_steps)
            self.push_steps_left = draws.push_steps_left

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
        push = self._perturb_step()
        kp, kd = self.kp * self.kp_scale, self.kd * self.kd_scale
        for substep in range(self.settings.substeps):
            mujoco.mj_step1(m, d)  # positions and velocities of the current state: the sensors
            reading = self.sensors()
            if substep == 0 and push is not None:  # after the observation, before the physics, as the env
                d.qvel[r.base_dof : r.base_dof + 3] += push
                mujoco.mj_step1(m, d)  # the forces of the pushed velocity
            q_des = c.step(reading)
            tau = kp * (q_des - reading.joint_q) + kd * (self.feedforward * c.qd_des - d.qvel[r.joint_dof])
            d.qfrc_applied[r.joint_dof] = self.torque_scale * np.clip(tau, -self.tau_max, self.tau_max)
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
        self.counter += 1
        return step

    def _perturb_step(self) -> np.ndarray | None:
        """The env's push countdown at this control step; the push due now, if any, and the noise of the
        observation the policy sees now (written at the end of the last step, or at the start: counter 0)."""
        p, self.push_velocity = self.perturbations, np.zeros(3)
        if p is None:
            return None
        if p.cfg.noise_on:
            assert isinstance(self.controller, PerturbedController)
            self.controller.noise = p.actor_noise(max(self.counter - 1, 0), self.controller)
        if not p.cfg.pushes_on:
            return None
        self.push_steps_left -= 1
        if self.push_steps_left > 0:
            return None
        self.push_velocity, self.push_steps_left = p.push(self.counter, self._base_yaw())
        return self.push_velocity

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
