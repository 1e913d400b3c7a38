"""The CPG-RL control layer's driver for a batch of worlds (a topology group), on Newton's state arrays.

Per control step (100 Hz): raw actions -> (mu, omega), omega optionally low-passed (``EnvConfig.cpg``). Per
physics substep (1 kHz): oscillators -> foot targets in each leg's hip frame -> analytic IK -> joint PD torques into
``control.joint_f``. All buffers are allocated here once; :meth:`begin_control_step` and
:meth:`substep` only launch kernels (no allocation, no host sync), so a whole control step is
captured in one graph (``manyquad.sim.stepping.GroupStepper`` steps it).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol

import newton
import numpy as np
import warp as wp

from manyquad.control.config import CpgConfig
from manyquad.control.constants import F_MAX_HZ, LEG_COUNT, MU_MIN, gait_phase_offsets, low_pass_gain
from manyquad.kernels.action_layout import action_dim, action_layout
from manyquad.kernels.cpg import (
    CpgState,
    action_to_cpg_command,
    coupled_oscillator_step,
    low_pass_command,
    oscillator_step,
)
from manyquad.kernels.joint_pd import JointPdModel, joint_pd
from manyquad.kernels.leg_kinematics import LegModel, foot_position_base, leg_ik
from manyquad.kernels.pattern import PatternModel, action_to_stride_direction, foot_target, foot_target_steered
from manyquad.kernels.structs import filled


class ControlledGroup(Protocol):
    """What the controller reads of a batch of worlds: a topology group (``manyquad.sim.groups.RobotGroup``)."""

    device: Any
    """The Warp device of its arrays."""
    robots: list[str]
    """The robots' names; ``world_robot_np[w]`` indexes them."""
    world_robot_np: np.ndarray
    """(worlds,) the robot of each world."""
    q_index: wp.array
    """(worlds, joints) each leg joint's index into a world's ``joint_q`` row."""
    qd_index: wp.array
    """(worlds, joints) each leg joint's index into a world's ``joint_qd`` row."""

    @property
    def world_count(self) -> int: ...
    @property
    def joint_count(self) -> int: ...
    @property
    def coord_stride(self) -> int: ...
    @property
    def dof_stride(self) -> int: ...

    def world_param(self, read: Callable[[Any], Any]) -> np.ndarray:
        """``read(asset)`` of each world's robot asset (``params``, ``geometry``), stacked world-major."""
        ...


class CpgController:
    """Owns the group's per-world robot parameters and CPG state; launches the control kernels in order."""

    def __init__(
        self,
        group: ControlledGroup,
        dt: float,
        action: wp.array | None = None,
        velocity_feedforward: bool = True,
        steering: bool = False,
        cpg: CpgConfig | None = None,
        control_dt: float = 0.01,
        velocity_command: wp.array | None = None,
        frequency_max_hz: Mapping[str, float] | None = None,
    ):
        """``action``: a (worlds, actions) array the policy writes into (e.g. rows of the env's buffer); else owned.

        ``velocity_feedforward``: the PD tracks the IK targets' rate too (see ``kernels/joint_pd.py``);
        False gives the paper's law ``Kp (q* - q) - Kd q'``, which lags a moving target by Kd / Kp.
        ``steering``: the steering action layout (16 actions, ``kernels/action_layout.py``) and pattern formation
        (each leg's stride along its own direction, ``kernels/pattern.py``); False: the paper's 8 actions.
        ``cpg``: the CPG commands' low-pass filters, stepped once per control step of ``control_dt`` [s], the
        frequency floor and the phase coupling (``EnvConfig.cpg``); None: the paper's CPG (no filter: ``omega`` and
        ``mu`` are the commands themselves, the same launches).
        ``velocity_command``: each world's velocity command, (worlds, 3) (e.g. rows of the env's buffer); needed by
        ``cpg.stand_on_zero_command`` (a zero command lifts the frequency floor), else unread.
        ``frequency_max_hz``: robot name -> the top of its frequency command's range [Hz]
        (``EnvConfig.frequency_max_hz``); a robot not named keeps the paper's ``F_MAX_HZ``.
        """
        cpg = cpg if cpg is not None else CpgConfig()
        if cpg.swing_lift_full_hz > 0.0 and not steering:
            raise ValueError("CpgController: cpg.swing_lift_full_hz scales steering's pattern formation: set steering")
        if cpg.stand_on_zero_command and velocity_command is None:
            raise ValueError("CpgController: cpg.stand_on_zero_command needs the velocity_command array")
        self.group = group
        self.steering = steering
        self.action_dim = action_dim(action_layout(steering))
        self.dt = float(dt)
        self.feedforward = 1.0 if velocity_feedforward else 0.0
        self.world_count, self.joint_count = group.world_count, group.joint_count
        self._set_options(cpg, control_dt)
        self._make_model(frequency_max_hz or {})
        self._make_data(action, velocity_command)

    def _set_options(self, cpg: CpgConfig, control_dt: float) -> None:
        """The CPG options of ``cpg`` as the kernels take them."""
        self.frequency_min_hz = float(cpg.frequency_min_hz)
        """The lowest frequency command [Hz] (``CpgConfig.frequency_min_hz``)."""
        self.stand_on_zero_command = int(cpg.stand_on_zero_command)
        """1: a world whose velocity command is zero may command 0 Hz (``CpgConfig.stand_on_zero_command``)."""
        self.swing_lift_full_rate = 2.0 * np.pi * float(cpg.swing_lift_full_hz)
        """The phase rate at and above which a leg's swing lift is full [rad/s] (``CpgConfig.swing_lift_full_hz``;
        0: off). Steering's pattern formation only."""
        self.phase_coupling = float(cpg.phase_coupling)
        """Weight of the phase coupling [rad/s] (``CpgConfig.phase_coupling``; 0: the paper's uncoupled launch)."""
        self.gait_offset = wp.vec4(*gait_phase_offsets(cpg.coupling_gait).astype(np.float32))
        """The legs' phases of ``cpg.coupling_gait`` [rad], the coupling's target."""
        self.amplitude_tau_s, self.frequency_tau_s = cpg.amplitude_tau_s, cpg.frequency_tau_s
        self.amplitude_gain = low_pass_gain(control_dt, cpg.amplitude_tau_s)
        """The amplitude filter's gain per control step (1: no filter)."""
        self.frequency_gain = low_pass_gain(control_dt, cpg.frequency_tau_s)
        """The frequency filter's gain per control step, ``1 - exp(-control_dt / tau)`` (1: no filter)."""

    def _make_model(self, ceilings: Mapping[str, float]) -> None:
        """Model: the robots' parameters per world (pattern formation, IK geometry and limits, PD gains)."""
        group, device = self.group, self.group.device

        def scalar(read) -> wp.array:
            return wp.array(group.world_param(read).astype(np.float32), dtype=float, device=device)

        def vec3(key: str) -> wp.array:
            values = group.world_param(lambda a: getattr(a.geometry, key)).astype(np.float32)
            return wp.array(values, dtype=wp.vec3, device=device)

        self.f_max_hz: wp.array = wp.array(
            np.array([ceilings.get(group.robots[r], F_MAX_HZ) for r in group.world_robot_np], dtype=np.float32),
            dtype=float,
            device=device,
        )
        """(worlds,) the top of each world's frequency command range [Hz] (the paper's ``F_MAX_HZ`` by default)."""
        self.height = scalar(lambda a: a.params.paper.h)
        self.step_length = scalar(lambda a: a.params.paper.step_length)
        self.clearance = scalar(lambda a: a.params.paper.clearance)
        self.penetration = scalar(lambda a: a.params.paper.penetration)
        self.x_offset = scalar(lambda a: a.params.paper.x_offset)
        self.kp = scalar(lambda a: a.params.paper.kp)
        self.kd = scalar(lambda a: a.params.paper.kd)
        self.tau_max = scalar(lambda a: a.params.max_torque.reshape(-1))
        self.joint_lower = scalar(lambda a: a.geometry.joint_lower.reshape(-1))
        self.joint_upper = scalar(lambda a: a.geometry.joint_upper.reshape(-1))
        self.knee_sign = scalar(lambda a: a.geometry.knee_sign)
        self.y_lateral = scalar(lambda a: a.geometry.foot_lateral)
        self.segments: wp.array = wp.array(group.world_param(lambda a: a.geometry.segments), dtype=int, device=device)
        self.hip_pos = vec3("hip_pos")
        self.abd_offset = vec3("abd_offset")
        self.thigh = vec3("thigh")
        self.calf = vec3("calf")
        self.foot = vec3("foot")
        self.pattern = filled(
            PatternModel,
            height=self.height,
            step_length=self.step_length,
            clearance=self.clearance,
            penetration=self.penetration,
            x_offset=self.x_offset,
            y_lateral=self.y_lateral,
        )
        """Pattern formation's parameters above, as the kernels take them."""
        self.legs = filled(
            LegModel,
            hip_pos=self.hip_pos,
            abd_offset=self.abd_offset,
            thigh=self.thigh,
            calf=self.calf,
            foot=self.foot,
            segments=self.segments,
            knee_sign=self.knee_sign,
            joint_lower=self.joint_lower,
            joint_upper=self.joint_upper,
        )
        """The legs' geometry and limits above, as the IK and FK kernels take them."""
        worlds = group.world_count
        self.kp_scale = wp.ones(worlds, dtype=float, device=device)
        """(worlds,) factor on Kp (1; the env's perturbations draw it at reset)."""
        self.kd_scale = wp.ones(worlds, dtype=float, device=device)
        """(worlds,) factor on Kd (1; the env's perturbations draw it at reset)."""
        self.torque_scale = wp.ones(worlds, dtype=float, device=device)
        """(worlds,) factor on the clipped PD torque, a motor's strength (1; the env's perturbations draw it)."""
        self.pd = filled(
            JointPdModel,
            q_index=group.q_index,
            qd_index=group.qd_index,
            kp=self.kp,
            kd=self.kd,
            tau_max=self.tau_max,
            kp_scale=self.kp_scale,
            kd_scale=self.kd_scale,
            torque_scale=self.torque_scale,
        )
        """The joints' columns, gains, torque limits and their factors, as the PD kernel takes them."""

    def _make_data(self, action: wp.array | None, velocity_command: wp.array | None) -> None:
        """Data: the policy's raw actions (written by the env), CPG commands and states, targets."""
        worlds, joints, legs, device = self.world_count, self.joint_count, LEG_COUNT, self.group.device
        actions = self.action_dim
        self.action = action if action is not None else wp.zeros((worlds, actions), dtype=float, device=device)
        if self.action.shape != (worlds, actions):
            raise ValueError(f"action buffer must have shape {(worlds, actions)}, got {self.action.shape}")
        if velocity_command is not None and velocity_command.shape != (worlds, 3):
            raise ValueError(f"velocity_command must have shape {(worlds, 3)}, got {velocity_command.shape}")
        self.velocity_command = (
            velocity_command if velocity_command is not None else wp.zeros((worlds, 3), dtype=float, device=device)
        )
        """The velocity command per world (read by ``action_to_cpg_command`` only with the stand)."""
        self.mu = wp.full((worlds, legs), MU_MIN, dtype=float, device=device)
        """The amplitude the oscillators converge to: the command, or with its filter the filter's state (a reset sets
        MU_MIN)."""
        self.mu_cmd = wp.zeros((worlds, legs), dtype=float, device=device) if self.amplitude_tau_s > 0.0 else None
        """With the amplitude filter: the unfiltered amplitude command of this control step."""
        self.omega = wp.zeros((worlds, legs), dtype=float, device=device)
        """The phase rate the oscillators run at [rad/s]: the command, or with the filter its state (a reset sets 0)."""
        self.omega_cmd = wp.zeros((worlds, legs), dtype=float, device=device) if self.frequency_tau_s > 0.0 else None
        """With the filter: the unfiltered phase rate command of this control step [rad/s]."""
        self.r = wp.full((worlds, legs), MU_MIN, dtype=float, device=device)
        self.dr = wp.zeros((worlds, legs), dtype=float, device=device)
        self.theta = wp.zeros((worlds, legs), dtype=float, device=device)
        self.state = filled(CpgState, r=self.r, dr=self.dr, theta=self.theta, mu=self.mu, omega=self.omega)
        """The oscillator arrays above as one struct, for the env's reset and observation kernels."""
        self.stride_direction = wp.zeros((worlds, legs), dtype=wp.vec2, device=device)
        """Each leg's stride direction (unit disk, base axes) with steering; unused without."""
        self.foot_pos_h = wp.zeros((worlds, legs), dtype=wp.vec3, device=device)
        self.q_des = wp.zeros((worlds, joints), dtype=float, device=device)
        self.q_des_prev = wp.zeros((worlds, joints), dtype=float, device=device)
        self.foot_pos_b = wp.zeros((worlds, legs), dtype=wp.vec3, device=device)

    def begin_control_step(self) -> None:
        """Map the raw actions (``self.action``) to oscillator commands, once per control step; with the filters,
        step ``omega`` and ``mu`` towards their commands."""
        device = self.group.device
        omega_cmd = self.omega if self.omega_cmd is None else self.omega_cmd
        mu_cmd = self.mu if self.mu_cmd is None else self.mu_cmd
        commands = [self.action, self.velocity_command, self.f_max_hz]
        wp.launch(
            action_to_cpg_command,
            dim=self.world_count,
            inputs=[*commands, self.frequency_min_hz, self.stand_on_zero_command],
            outputs=[mu_cmd, omega_cmd],
            device=device,
        )
        for command, filtered, gain in (
            (self.omega_cmd, self.omega, self.frequency_gain),
            (self.mu_cmd, self.mu, self.amplitude_gain),
        ):
            if command is not None:
                wp.launch(
                    low_pass_command,
                    dim=(self.world_count, LEG_COUNT),
                    inputs=[command, filtered, gain],
                    outputs=[filtered],
                    device=device,
                )
        if self.steering:
            wp.launch(
                action_to_stride_direction,
                dim=(self.world_count, LEG_COUNT),
                inputs=[self.action],
                outputs=[self.stride_direction],
                device=device,
            )

    def substep(self, state: newton.State, control: newton.Control) -> None:
        """Oscillators, foot targets, IK and PD for one physics step on ``state``; torques into ``control``."""
        g, device = self.group, self.group.device
        worlds, legs = self.world_count, LEG_COUNT
        joint_q, joint_qd, joint_f = state.joint_q, state.joint_qd, control.joint_f
        assert joint_q is not None and joint_qd is not None and joint_f is not None  # the robots have joints
        oscillators = [self.mu, self.omega, self.r, self.dr, self.theta]
        if self.phase_coupling > 0.0:
            wp.launch(
                coupled_oscillator_step,
                dim=worlds,
                inputs=[*oscillators, self.gait_offset, self.phase_coupling, self.dt],
                outputs=[self.r, self.dr, self.theta],
                device=device,
            )
        else:
            wp.launch(
                oscillator_step,
                dim=(worlds, legs),
                inputs=[*oscillators, self.dt],
                outputs=[self.r, self.dr, self.theta],
                device=device,
            )
        self.compute_targets()
        wp.launch(
            joint_pd,
            dim=(worlds, self.joint_count),
            inputs=[
                *(self.pd, self.feedforward, self.dt, self.q_des),
                *(joint_q.reshape((worlds, g.coord_stride)), joint_qd.reshape((worlds, g.dof_stride)), self.q_des_prev),
            ],
            outputs=[joint_f.reshape((worlds, g.dof_stride))],
            device=device,
        )

    def compute_targets(self) -> None:
        """Foot targets from the current oscillator states, and their joint targets by IK."""
        device = self.group.device
        dims = (self.world_count, LEG_COUNT)
        if self.steering:
            # The stride direction is the last control step's (r = MU_MIN after a reset: no stride, any direction).
            wp.launch(
                foot_target_steered,
                dim=dims,
                inputs=[self.pattern, self.r, self.theta, self.stride_direction, self.omega, self.swing_lift_full_rate],
                outputs=[self.foot_pos_h],
                device=device,
            )
        else:
            wp.launch(
                foot_target,
                dim=dims,
                inputs=[self.pattern, self.r, self.theta],
                outputs=[self.foot_pos_h],
                device=device,
            )
        wp.launch(leg_ik, dim=dims, inputs=[self.legs, self.foot_pos_h], outputs=[self.q_des], device=device)

    def restart_targets(self) -> None:
        """Targets from the current oscillator states, with no rate: call after (re)setting r or theta."""
        self.compute_targets()
        wp.copy(self.q_des_prev, self.q_des)

    def measure_feet(self, state: newton.State) -> wp.array:
        """Foot positions in the base frame by forward kinematics of the measured joints, (worlds, 4) vec3."""
        g = self.group
        assert state.joint_q is not None  # the robots have joints
        wp.launch(
            foot_position_base,
            dim=(self.world_count, LEG_COUNT),
            inputs=[g.q_index, self.legs, state.joint_q.reshape((self.world_count, g.coord_stride))],
            outputs=[self.foot_pos_b],
            device=g.device,
        )
        return self.foot_pos_b
