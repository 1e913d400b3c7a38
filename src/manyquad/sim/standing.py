"""Hold every world of a group in its robot's nominal standing pose by joint PD, and judge the result."""

from __future__ import annotations

from dataclasses import dataclass

import newton
import numpy as np
import warp as wp

from manyquad.control.controller import CpgController
from manyquad.kernels.joint_pd import joint_pd
from manyquad.sim.groups import RobotGroup
from manyquad.sim.stepping import GroupStepper

HEIGHT_TOLERANCE = 0.15
"""A robot stands when its base stays within this fraction of the expected standing height ..."""
TILT_LIMIT_DEG = 10.0
"""... and tilts less than this."""


@dataclass(frozen=True)
class StandResult:
    robot: str
    world: int
    base_z: float
    expected_z: float
    tilt_deg: float
    finite: bool

    @property
    def stood(self) -> bool:
        return (
            self.finite
            and abs(self.base_z - self.expected_z) <= HEIGHT_TOLERANCE * self.expected_z
            and self.tilt_deg < TILT_LIMIT_DEG
        )


def tilt_from_quat_xyzw(quat: np.ndarray) -> np.ndarray:
    """Angle between the base's z axis and the world's z axis [deg], for (..., 4) xyzw quaternions."""
    qx, qy = quat[..., 0], quat[..., 1]
    up_z = 1.0 - 2.0 * (qx * qx + qy * qy)
    return np.degrees(np.arccos(np.clip(up_z, -1.0, 1.0)))


def hold_standing_pose(group: RobotGroup, seconds: float, dt: float = 0.001) -> list[StandResult]:
    """Simulate ``seconds`` holding the nominal pose; with ``torque`` control through our PD kernel.

    Starts from the group's initial state (every robot standing in its nominal pose, at rest), whatever
    the group did before.
    """
    worlds, joints = group.world_count, group.joint_count
    model, state = group.model, group.state_0
    assert state.joint_q is not None and state.joint_qd is not None and group.control.joint_f is not None
    state.joint_q.assign(model.joint_q)
    state.joint_qd.assign(model.joint_qd)
    group.control.joint_f.zero_()
    group.solver.reset(state, flags=0)  # MuJoCo's warm start and applied forces
    newton.eval_fk(model, state.joint_q, state.joint_qd, state)
    before_substep = None
    if group.config.control_mode == "torque":
        gains = CpgController(group, dt)  # the robots' Kp, Kd and torque limits per world (gains.pd)
        q_des: wp.array = wp.array(
            group.world_param(lambda a: a.params.nominal_q.reshape(-1)), dtype=float, device=group.device
        )
        q_des_prev = wp.clone(q_des)  # a constant target: no rate to feed forward

        def before_substep(state, control):
            wp.launch(
                joint_pd,
                dim=(worlds, joints),
                inputs=[
                    gains.pd,
                    0.0,
                    dt,
                    q_des,
                    state.joint_q.reshape((worlds, group.coord_stride)),
                    state.joint_qd.reshape((worlds, group.dof_stride)),
                    q_des_prev,
                ],
                outputs=[control.joint_f.reshape((worlds, group.dof_stride))],
                device=group.device,
            )

    steps_per_call = 100
    stepper = GroupStepper(group, substeps=steps_per_call, dt=dt, before_substep=before_substep)
    for _ in range(max(1, round(seconds / (dt * steps_per_call)))):
        stepper.step()
    joint_q = group.state_0.joint_q  # the stepper's current state (it swaps state_0 and state_1)
    assert joint_q is not None
    q = joint_q.numpy().reshape(worlds, group.coord_stride)
    tilt = tilt_from_quat_xyzw(q[:, 3:7])
    results = []
    for w in range(worlds):
        params = group.assets[group.world_robot_np[w]].params
        results.append(
            StandResult(
                robot=params.name,
                world=w,
                base_z=float(q[w, 2]),
                expected_z=params.nominal_base_z,
                tilt_deg=float(tilt[w]),
                finite=bool(np.all(np.isfinite(q[w]))),
            )
        )
    return results
