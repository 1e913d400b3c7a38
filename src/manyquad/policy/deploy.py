"""A deployment controller in numpy: sensor readings in, joint targets out at 1 kHz, the ONNX policy at 100 Hz.

The same pipeline as the simulated env (``ManyQuadrupedEnv``, ``control/controller.py``): every ``decimation``-th call
assembles the observation (``kernels/observation_layout.py``, ``OBS_LAYOUT``) from the sensors and the oscillators'
state, runs the policy (actor mean, observation normalizer inside the ONNX graph), maps its output to the oscillators'
commands; every call then advances the oscillators by one physics step, forms the foot targets and solves the IK
(:mod:`manyquad.control.numpy_control`). No warp, no torch, no newton: numpy and onnxruntime only.

The policy's sizes say its layout (``kernels/observation_layout.py``, ``kernels/action_layout.py``): 8 actions (the
paper's) or 16 (steering: each leg's stride direction too, ``kernels/pattern.py``); the observation is the paper's
53 entries (``previous_action`` of the action's size), then the heading (2, ``observe_heading``) and the velocity
command (3, ``[env.commands]``; set it with :meth:`DeploymentController.set_command`) if the policy takes them. An
estimator-free policy (``[env] actor_observes_lin_vel = false``) takes all of these but ``root_lin_vel_b`` (3 fewer);
its file says so in its metadata (:data:`ACTOR_OBSERVES_LIN_VEL_METADATA`), since its sizes alone could be those of
a policy that observes the velocity (50 + 3 = 53).

Timing, as in the env: the policy call at step ``k`` (``k % decimation == 0``) sees the sensors of that instant,
the oscillators' state before this step's update, the previous raw action and the previous frequency command.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from manyquad.control import numpy_control as nc
from manyquad.control.config import METADATA_PREFIX, CpgConfig, check_frequency_ceilings
from manyquad.kernels.observation_layout import (
    COMMAND_OBS_DIM,
    HEADING_OBS_DIM,
    OBS_DIM,
    OBS_LAYOUT,
    OBS_SCALE_DR,
    OBS_SCALE_OMEGA,
)

if TYPE_CHECKING:
    import onnxruntime

    from manyquad.robots.geometry import LegGeometry
    from manyquad.robots.usd_reader import RobotParams

OPTIONAL_BLOCKS = {
    0: (False, False),
    HEADING_OBS_DIM: (True, False),
    COMMAND_OBS_DIM: (False, True),
    HEADING_OBS_DIM + COMMAND_OBS_DIM: (True, True),
}
"""Entries beyond the paper's block -> (observes the heading, observes the command)."""
FREQUENCY_TAU_METADATA = METADATA_PREFIX + "frequency_tau_s"
"""ONNX metadata key under which ``manyquad export`` records a policy's ``[env.cpg] frequency_tau_s`` [s] (only
where it is > 0: a file without it was trained without the frequency filter; ``CpgConfig.to_metadata``)."""
AMPLITUDE_TAU_METADATA = METADATA_PREFIX + "amplitude_tau_s"
"""ONNX metadata key of ``[env.cpg] amplitude_tau_s`` [s], recorded likewise (only where it is > 0)."""
FREQUENCY_MIN_METADATA = METADATA_PREFIX + "frequency_min_hz"
"""ONNX metadata key of ``[env.cpg] frequency_min_hz`` [Hz], recorded likewise (only where it is > 0)."""
PD_GAIN_SCALE_METADATA = "manyquad.pd_gain_scale."
"""Prefix of the ONNX metadata keys under which ``manyquad export`` records ``[env] pd_gain_scale``, one key per
robot (``manyquad.pd_gain_scale.laikago`` = ``'2.0'``): the policy was trained with that robot's file gains times
the factor (Kp x s, Kd x sqrt(s), ``manyquad.sim.groups.scale_pd_gains``), and its joint PD must use them too."""


FREQUENCY_MAX_METADATA = "manyquad.frequency_max_hz."
"""Prefix of the ONNX metadata keys under which ``manyquad export`` records ``[env] frequency_max_hz``, one key per
robot (``manyquad.frequency_max_hz.spot_micro`` = ``'7.0'``): that robot's frequency action maps onto [f_min, this]
instead of the paper's [f_min, 5 Hz]."""


def per_robot_metadata(prefix: str, values: Mapping[str, float]) -> dict[str, str]:
    """``{prefix + robot: repr(value)}``, one key per robot (empty for an empty mapping)."""
    return {prefix + name: repr(float(value)) for name, value in sorted(values.items())}


def per_robot_from_metadata(prefix: str, metadata: Mapping[str, str], source: str = "metadata") -> dict[str, float]:
    """Inverse of :func:`per_robot_metadata`; other keys are ignored. A value that is not a finite positive number
    raises ``ValueError`` naming the key and ``source``."""
    values = {}
    for key, text in metadata.items():
        if not key.startswith(prefix):
            continue
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{source}: {key} must be a finite positive number, got {text!r}")
        values[key.removeprefix(prefix)] = value
    return values


def pd_gain_scale_metadata(scale: Mapping[str, float]) -> dict[str, str]:
    """``{PD_GAIN_SCALE_METADATA + robot: repr(factor)}`` (empty for the file gains everywhere, the paper's)."""
    return per_robot_metadata(PD_GAIN_SCALE_METADATA, scale)


def pd_gain_scale_from_metadata(metadata: Mapping[str, str], source: str = "metadata") -> dict[str, float]:
    """Inverse of :func:`pd_gain_scale_metadata`; other keys are ignored. A factor that is not a finite positive
    number raises ``ValueError`` naming the key and ``source``."""
    return per_robot_from_metadata(PD_GAIN_SCALE_METADATA, metadata, source)


START_IN_GAIT_METADATA = "manyquad.reset.start_in_gait"
"""ONNX metadata key under which ``manyquad export`` records ``[env.reset] start_in_gait`` (``'1'``, only where it is
on): the policy was trained from episodes started in its coupling gait's phases, so the controller starts there."""


def start_in_gait_metadata(start_in_gait: bool) -> dict[str, str]:
    """``{START_IN_GAIT_METADATA: '1'}`` where the policy starts in its gait, else empty (the paper's start)."""
    return {START_IN_GAIT_METADATA: "1"} if start_in_gait else {}


def start_in_gait_from_metadata(metadata: Mapping[str, str], source: str = "metadata") -> bool:
    """Inverse of :func:`start_in_gait_metadata`; ``ValueError`` naming the key and ``source`` for a value other than
    ``'0'`` or ``'1'``."""
    text = metadata.get(START_IN_GAIT_METADATA, "0")
    if text not in ("0", "1"):
        raise ValueError(f"{source}: {START_IN_GAIT_METADATA} must be '0' or '1', got {text!r}")
    return text == "1"


ACTOR_OBSERVES_LIN_VEL_METADATA = "manyquad.actor_observes_lin_vel"
"""ONNX metadata key under which ``manyquad export`` records ``[env] actor_observes_lin_vel`` (``'1'`` or ``'0'``,
always): ``'0'``, an estimator-free policy, takes the observation without ``root_lin_vel_b``. A file without it
(exported before the key existed) observes the velocity, as its size says."""
LIN_VEL_OBS_DIM = dict(OBS_LAYOUT)["root_lin_vel_b"]
"""Entries of the base's linear velocity in the observation (3), which an estimator-free policy leaves out."""


def actor_observes_lin_vel_metadata(observes: bool) -> dict[str, str]:
    """``{ACTOR_OBSERVES_LIN_VEL_METADATA: '1'}`` for a policy that observes the base's linear velocity, else
    ``'0'``."""
    return {ACTOR_OBSERVES_LIN_VEL_METADATA: "1" if observes else "0"}


def actor_observes_lin_vel_from_metadata(metadata: Mapping[str, str], source: str = "metadata") -> bool | None:
    """Inverse of :func:`actor_observes_lin_vel_metadata`; None for a file without the key; ``ValueError`` naming
    the key and ``source`` for a value other than ``'0'`` or ``'1'``."""
    text = metadata.get(ACTOR_OBSERVES_LIN_VEL_METADATA)
    if text is None:
        return None
    if text not in ("0", "1"):
        raise ValueError(f"{source}: {ACTOR_OBSERVES_LIN_VEL_METADATA} must be '0' or '1', got {text!r}")
    return text == "1"


@dataclass(frozen=True)
class PolicyLayout:
    """What an ONNX policy's sizes and metadata say it takes and gives (module docstring)."""

    obs_dim: int
    action_dim: int
    """8 (the paper's) or 16 (steering)."""
    observes_heading: bool
    observes_command: bool
    observes_lin_vel: bool = True
    """The observation holds ``root_lin_vel_b`` (False: estimator-free, :data:`ACTOR_OBSERVES_LIN_VEL_METADATA`)."""


def policy_layout(session: onnxruntime.InferenceSession, source: str | Path) -> PolicyLayout:
    """The layout of the policy of an onnxruntime ``session`` (its output size probed with a zero observation, its
    metadata read for :data:`ACTOR_OBSERVES_LIN_VEL_METADATA`; without the key, the velocity is observed);
    ValueError naming ``source`` if this controller drives no such policy: actions other than 8 or 16, or an
    observation other than the paper's block (less ``root_lin_vel_b`` for an estimator-free policy) plus one of
    :data:`OPTIONAL_BLOCKS`."""
    policy_input = session.get_inputs()[0]
    obs_dim = int(policy_input.shape[-1])
    probe = np.zeros((1, obs_dim), dtype=np.float32)
    action_dim = int(session.run(None, {policy_input.name: probe})[0].shape[-1])
    if action_dim not in nc.ACTION_REST:
        raise ValueError(
            f"{source}: the policy gives {action_dim} actions; this controller drives"
            f" {nc.ACTION_DIM} (the paper's) or {nc.STEERING_ACTION_DIM} (steering)"
        )
    recorded = actor_observes_lin_vel_from_metadata(session.get_modelmeta().custom_metadata_map, str(source))
    observes_lin_vel = recorded is not False
    base = OBS_DIM - nc.ACTION_DIM + action_dim - (0 if observes_lin_vel else LIN_VEL_OBS_DIM)
    if obs_dim - base not in OPTIONAL_BLOCKS:
        sizes = ", ".join(str(base + extra) for extra in OPTIONAL_BLOCKS)
        if recorded is None:
            raise ValueError(
                f"{source}: the policy takes {obs_dim} observation entries; with {action_dim} actions"
                f" this controller assembles {sizes} (the paper's, + heading 2, + command 3, + both)"
            )
        observed = "observes" if observes_lin_vel else "does not observe (estimator-free)"
        raise ValueError(
            f"{source}: its metadata {ACTOR_OBSERVES_LIN_VEL_METADATA} = {recorded:d} says the policy {observed} the"
            f" base's linear velocity, which with {action_dim} actions makes {sizes} observation entries, but the"
            f" policy takes {obs_dim}: the metadata and the policy disagree (re-export it with manyquad export)"
        )
    return PolicyLayout(obs_dim, action_dim, *OPTIONAL_BLOCKS[obs_dim - base], observes_lin_vel=observes_lin_vel)


@dataclass(frozen=True)
class SensorReadings:
    """What the robot measures at one physics step (SI units, base frame = the base body's axes)."""

    base_quat: np.ndarray
    """(4,) base orientation in the world, quaternion (x, y, z, w)."""
    base_lin_vel_b: np.ndarray | None
    """(3,) base linear velocity in the base frame [m/s] (the simulator's: of the base's centre of mass). Unused by
    an estimator-free policy (:attr:`DeploymentController.observes_lin_vel` False), for which it may be None: a
    robot without a velocity estimator has none to give."""
    base_ang_vel_b: np.ndarray
    """(3,) base angular velocity in the base frame [rad/s]."""
    joint_q: np.ndarray
    """(J,) leg joint angles [rad], leg-major ``[abd, hip, knee(, ankle)]`` for FL, FR, HL, HR."""
    foot_contact: np.ndarray
    """(4,) 1 where a foot touches the ground, else 0."""


class DeploymentController:
    """CPG-RL controller of one robot: :meth:`step` at the physics rate returns the joint targets."""

    def __init__(
        self,
        params: RobotParams,
        geometry: LegGeometry,
        onnx_path: str | Path,
        *,
        physics_dt: float = 0.001,
        decimation: int = 10,
        dtype: type = np.float32,
        initial_phase: np.ndarray | None = None,
        cpg: CpgConfig | None = None,
        frequency_max_hz: float | None = None,
    ):
        """``params``, ``geometry``: the robot's (``RobotAsset.params``/``.geometry``, read from its USD file).

        ``physics_dt`` [s]: the period of :meth:`step` (1 kHz); the policy runs every ``decimation`` calls (100 Hz).
        ``dtype``: float32 reproduces the simulation's Warp kernels to rounding; float64 computes the exact maths.
        ``cpg``: the CPG commands' low-pass filters and frequency floor (``EnvConfig.cpg``); None: the ones the
        policy was trained with, as ``manyquad export`` records them in the ONNX file (``CpgConfig.to_metadata``:
        :data:`FREQUENCY_TAU_METADATA` and the like; the paper's CPG for a file without them). A config overrides
        them.
        ``frequency_max_hz``: the top of this robot's frequency command range [Hz]; None: the one recorded for
        ``params.name`` (:data:`FREQUENCY_MAX_METADATA`, ``EnvConfig.frequency_max_hz``), else the paper's 5 Hz.
        ``initial_phase``: the legs' phases [rad] at the start (and at :meth:`reset` without ``theta``); None: the
        coupling gait's phases where the file records that the policy was trained starting in them
        (:data:`START_IN_GAIT_METADATA`), else 0 for every leg.
        """
        import onnxruntime

        if decimation < 1:
            raise ValueError(f"decimation must be >= 1, got {decimation}")
        self.dtype = np.dtype(dtype)
        self.dt = float(physics_dt)
        self.decimation = int(decimation)
        f = self._array
        self.joint_count = int(params.dof)
        self.h, self.step_length = float(params.paper.h), float(params.paper.step_length)
        self.clearance, self.penetration = float(params.paper.clearance), float(params.paper.penetration)
        self.x_offset = float(params.paper.x_offset)
        self.geometry = nc.leg_arrays(geometry, self.dtype)
        self.joint_lower = f(geometry.joint_lower).reshape(-1)
        self.joint_upper = f(geometry.joint_upper).reshape(-1)
        self.y_lateral = f(geometry.foot_lateral)  # as control/controller.py
        self.session = onnxruntime.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
        self.input_name = self.session.get_inputs()[0].name
        recorded = self.session.get_modelmeta().custom_metadata_map
        self.cpg = cpg if cpg is not None else CpgConfig.from_metadata(recorded, source=str(onnx_path))
        """The CPG filters and frequency floor this controller applies."""
        self.pd_gain_scale = pd_gain_scale_from_metadata(recorded, source=str(onnx_path))
        """Robot name -> the factor on its file's PD gains the policy was trained with (:data:`PD_GAIN_SCALE_METADATA`;
        empty: the file's gains). This controller gives joint targets only: the joint PD that tracks them must use
        Kp x factor and Kd x sqrt(factor) for a robot listed here."""
        recorded_max = per_robot_from_metadata(FREQUENCY_MAX_METADATA, recorded, source=str(onnx_path))
        if frequency_max_hz is None:
            frequency_max_hz = recorded_max.get(params.name, nc.F_MAX_HZ)
        check_frequency_ceilings({params.name: frequency_max_hz}, self.cpg.frequency_min_hz, f"{onnx_path}: f_max_hz")
        self.f_max_hz = float(frequency_max_hz)
        """The top of the frequency command's range [Hz] for this robot."""
        self.frequency_gain = nc.low_pass_gain(self.dt * self.decimation, self.frequency_tau_s)
        """The frequency filter's gain per policy step (1: no filter)."""
        self.amplitude_gain = nc.low_pass_gain(self.dt * self.decimation, self.amplitude_tau_s)
        """The amplitude filter's gain per policy step (1: no filter)."""
        self.gait_offsets = self._array(nc.gait_phase_offsets(self.cpg.coupling_gait))
        """The legs' phases the coupling pulls towards [rad] (``cpg.coupling_gait``; read where it is on)."""
        if initial_phase is None:
            in_gait = start_in_gait_from_metadata(recorded, source=str(onnx_path))
            initial_phase = self.gait_offsets if in_gait else np.zeros(nc.LEG_COUNT)
        self.initial_phase = self._array(initial_phase)
        """The legs' phases [rad] an episode starts from (``initial_phase``)."""
        layout = policy_layout(self.session, onnx_path)
        self.obs_dim, self.action_dim = layout.obs_dim, layout.action_dim
        self.steering = self.action_dim == nc.STEERING_ACTION_DIM
        """The policy sets each leg's stride direction too (``kernels/pattern.py``, steering)."""
        self.observes_heading, self.observes_command = layout.observes_heading, layout.observes_command
        self.observes_lin_vel = layout.observes_lin_vel
        """The policy observes the base's linear velocity (False: estimator-free, ``SensorReadings.base_lin_vel_b``
        unused; :data:`ACTOR_OBSERVES_LIN_VEL_METADATA`)."""
        if self.cpg.swing_lift_full_hz > 0.0 and not self.steering:
            raise ValueError(f"{onnx_path}: cpg.swing_lift_full_hz scales steering's pattern formation (16 actions)")
        if self.cpg.stand_on_zero_command and not self.observes_command:
            raise ValueError(f"{onnx_path}: cpg.stand_on_zero_command needs a policy that observes a velocity command")
        self.command = self._array(np.zeros(COMMAND_OBS_DIM))
        """The velocity command the policy observes (v_x [m/s], v_y [m/s], yaw rate [rad/s]), heading frame."""
        self.reset()

    def _array(self, values) -> np.ndarray:
        return np.array(values, dtype=self.dtype)

    def reset(
        self,
        theta: np.ndarray | None = None,
        r: np.ndarray | None = None,
        dr: np.ndarray | None = None,
        omega: np.ndarray | None = None,
        mu: np.ndarray | None = None,
    ) -> None:
        """Start an episode: oscillators at ``r = MU_MIN``, ``r' = 0``, phase ``theta`` [rad] (default: the
        controller's ``initial_phase``), the
        previous action -1 (mu = MU_MIN, f = 0: the command at rest, as the env's reset), and the next
        :meth:`step` a policy step. ``r``, ``dr``, ``omega`` [rad/s], ``mu`` override the oscillator state (to mirror
        another controller exactly)."""
        legs = nc.LEG_COUNT
        self.r = self._array(np.full(legs, nc.MU_MIN) if r is None else r)
        self.dr = self._array(np.zeros(legs) if dr is None else dr)
        self.theta = self._array(self.initial_phase if theta is None else theta)
        self.omega = self._array(np.zeros(legs) if omega is None else omega)
        self.mu = self._array(np.full(legs, nc.MU_MIN) if mu is None else mu)
        self.action = self._array(nc.ACTION_REST[self.action_dim])  # the command at rest, as the env's reset
        self.stride_direction = self._array(np.zeros((legs, 2)))
        self.observation = self._array(np.zeros(self.obs_dim))
        self.yaw_at_reset: np.floating | None = None
        """The base's yaw [rad] at the first observation of the episode (the heading's zero), in ``dtype``."""
        self.step_count = 0
        self._targets()  # the targets of the initial state, with no rate (as CpgController.restart_targets)
        self.q_des_prev = self.q_des

    def set_command(self, command) -> None:
        """The velocity command (v_x [m/s], v_y [m/s], yaw rate [rad/s]) in the heading frame, observed from the
        next policy step on (it stays until set again; a reset keeps it). ValueError if the policy takes none."""
        if not self.observes_command:
            raise ValueError("set_command: this policy observes no velocity command (trained without commands)")
        value = np.asarray(command, dtype=np.float64)
        if value.shape != (COMMAND_OBS_DIM,) or not np.isfinite(value).all():
            raise ValueError(f"set_command: a command is 3 finite numbers (v_x, v_y, yaw rate), got {command!r}")
        self.command = self._array(value)

    def observe(self, sensors: SensorReadings) -> np.ndarray:
        """The policy's observation for these sensors and the current CPG state (layout ``OBS_LAYOUT``, 53 entries
        with the paper's 8 actions, 61 with steering's 16; without ``root_lin_vel_b`` for an estimator-free policy),
        then the heading since the episode's first observation as (cos, sin) and the velocity command, if the policy
        takes them. ValueError if the policy observes the base's linear velocity and ``sensors`` hold none."""
        f = self._array
        lin_vel = []
        if self.observes_lin_vel:
            if sensors.base_lin_vel_b is None:
                raise ValueError("observe: this policy observes the base's linear velocity: base_lin_vel_b is None")
            lin_vel.append(f(sensors.base_lin_vel_b))
        q = f(sensors.base_quat)
        q = q / np.sqrt(np.dot(q, q))
        gravity = nc.quat_rotate_inv(q, f([0.0, 0.0, -1.0]))
        foot_pos_b = nc.leg_fk(self.geometry, f(sensors.joint_q))
        cos_theta, sin_theta = nc.phase_features(self.theta)
        optional = []
        if self.observes_heading:
            yaw = nc.quat_yaw(q)
            if self.yaw_at_reset is None:
                self.yaw_at_reset = yaw
            turned = yaw - self.yaw_at_reset
            optional.append(f([np.cos(turned), np.sin(turned)]))
        if self.observes_command:
            optional.append(self.command)
        return np.concatenate(
            [
                gravity,
                *lin_vel,
                f(sensors.base_ang_vel_b),
                f(sensors.foot_contact),
                foot_pos_b.reshape(-1),
                self.action,
                self.r,
                self.dtype.type(OBS_SCALE_DR) * self.dr,
                cos_theta,
                sin_theta,
                self.dtype.type(OBS_SCALE_OMEGA) * self.omega,
                *optional,
            ]
        ).astype(self.dtype)

    def policy(self, observation: np.ndarray) -> np.ndarray:
        """The raw action (8,) or (16,) of the ONNX policy for one observation (float32 inside the network)."""
        x = observation.astype(np.float32).reshape(1, -1)
        return self._array(self.session.run(None, {self.input_name: x})[0][0])

    @property
    def frequency_tau_s(self) -> float:
        """The frequency filter's time constant [s] (0: none; ``cpg.frequency_tau_s``)."""
        return self.cpg.frequency_tau_s

    @property
    def amplitude_tau_s(self) -> float:
        """The amplitude filter's time constant [s] (0: none; ``cpg.amplitude_tau_s``)."""
        return self.cpg.amplitude_tau_s

    @staticmethod
    def _filtered(state: np.ndarray, command: np.ndarray, gain: float) -> np.ndarray:
        """The command itself without a filter (gain 1), else one step of the env's ``cpg.low_pass_command``."""
        return command if gain == 1.0 else nc.first_order_low_pass(state, command, gain)

    def step(self, sensors: SensorReadings) -> np.ndarray:
        """One physics step: (every ``decimation`` calls) the policy, then the oscillators, foot targets and IK.

        Returns the joint targets q* (J,) [rad], leg-major; :attr:`qd_des` holds their rate over this step
        [rad/s] (the env's PD feeds it forward, ``kernels/joint_pd.py``).
        """
        if self.step_count % self.decimation == 0:
            self.observation = self.observe(sensors)
            self.action = np.clip(self.policy(self.observation), -1.0, 1.0)  # as the env: the CPG's range
            applied = self.applied_action()
            mu_cmd, omega_cmd = nc.action_to_cpg_command(
                applied, self.cpg.frequency_min_hz, self.command, self.cpg.stand_on_zero_command, self.f_max_hz
            )
            self.omega = self._filtered(self.omega, omega_cmd, self.frequency_gain)
            self.mu = self._filtered(self.mu, mu_cmd, self.amplitude_gain)
            if self.steering:
                self.stride_direction = nc.stride_direction(applied)
        if self.cpg.phase_coupling > 0.0:
            oscillators = (self.mu, self.omega, self.r, self.dr, self.theta, self.dt)
            self.r, self.dr, self.theta = nc.coupled_oscillator_step(
                *oscillators, self.gait_offsets, self.cpg.phase_coupling
            )
        else:
            self.r, self.dr, self.theta = nc.oscillator_step(self.mu, self.omega, self.r, self.dr, self.theta, self.dt)
        self.q_des_prev = self.q_des
        self._targets()
        self.step_count += 1
        return self.q_des

    def applied_action(self) -> np.ndarray:
        """The action the CPG applies at this policy step: the policy's own (:attr:`action`). A simulated actuation
        delay overrides it (``manyquad.evaluation.native_perturbations``); the observation's previous action stays
        the policy's own, as in the env."""
        return self.action

    def _targets(self) -> None:
        """Foot targets and joint targets of the current oscillator state (with steering: along each leg's stride
        direction of the last policy step)."""
        pattern = (self.r, self.theta, self.h, self.step_length, self.clearance, self.penetration, self.x_offset)
        direction, lift = None, None  # the paper's pattern: every stride along +x, the full lift
        if self.steering:
            direction = self.stride_direction
            lift = nc.swing_lift(self.omega, 2.0 * math.pi * self.cpg.swing_lift_full_hz)
        self.foot_pos_h = nc.foot_target_hip(*pattern, self.y_lateral, direction, lift)
        self.q_des = nc.leg_ik(self.geometry, self.foot_pos_h, self.joint_lower, self.joint_upper)

    @property
    def qd_des(self) -> np.ndarray:
        """Rate of the joint targets over the last step, ``(q*_k - q*_{k-1}) / dt`` [rad/s]."""
        return (self.q_des - self.q_des_prev) / self.dtype.type(self.dt)
