"""How well the feet follow the CPG: robots welded in the air, a constant command, RMS foot error."""

from __future__ import annotations

from dataclasses import dataclass

import newton
import numpy as np

from manyquad.control.constants import F_MAX_HZ, F_MIN_HZ
from manyquad.control.controller import CpgController
from manyquad.sim.groups import RobotGroup
from manyquad.sim.stepping import GroupStepper


@dataclass(frozen=True)
class TrackingResult:
    robot: str
    rms_error: float
    """RMS distance between the measured foot centre and the CPG's foot target, over all legs [m]."""
    step_length: float

    @property
    def relative(self) -> float:
        return self.rms_error / self.step_length


def _quat_rotate(q: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    u = -q[..., :3] if inverse else q[..., :3]
    t = 2.0 * np.cross(u, v)
    return v + q[..., 3:4] * t + np.cross(u, t)


def measured_feet_base(group: RobotGroup, state: newton.State | None = None) -> np.ndarray:
    """(worlds, 4, 3) foot-sphere centres in each base frame, from Newton's body poses [m] (default: state_0)."""
    state, model = state or group.state_0, group.model
    assert state.body_q is not None and model.shape_body is not None and model.shape_transform is not None
    body_q = state.body_q.numpy().astype(np.float64)
    shape_body = model.shape_body.numpy()
    shape_offset = model.shape_transform.numpy()[:, :3].astype(np.float64)
    feet = group.foot_shape.numpy()
    bodies = body_q[shape_body[feet]]  # (worlds, 4, 7)
    world = bodies[..., :3] + _quat_rotate(bodies[..., 3:], shape_offset[feet])
    base = body_q[group.base_body.numpy()][:, None, :]
    return _quat_rotate(base[..., 3:], world - base[..., :3], inverse=True)


def track_cpg(
    group: RobotGroup,
    frequency_hz: float = 1.0,
    seconds: float = 2.5,
    settle_seconds: float = 0.5,
    velocity_feedforward: bool = True,
    dt: float = 0.001,
) -> list[TrackingResult]:
    """Drive every leg at ``frequency_hz`` with the full stride (mu = MU_MAX) and measure the foot error.

    The group must hold welded bases (``SimConfig(fixed_base_lift=...)``) so that the feet swing freely.
    """
    controller = CpgController(group, dt, velocity_feedforward=velocity_feedforward)
    action = np.zeros((group.world_count, 8), dtype=np.float32)
    action[:, :4] = 1.0  # mu = MU_MAX: the whole step length
    action[:, 4:] = 2.0 * (frequency_hz - F_MIN_HZ) / (F_MAX_HZ - F_MIN_HZ) - 1.0
    controller.action.assign(action)
    substeps = 10
    stepper = GroupStepper(
        group, substeps, dt, before_substep=controller.substep, before_step=controller.begin_control_step
    )
    targets_fixed = controller.hip_pos.numpy().astype(np.float64) + controller.abd_offset.numpy()
    samples = []
    for k in range(round(seconds / (substeps * dt))):
        stepper.step()
        if k * substeps * dt < settle_seconds:
            continue
        target = targets_fixed + controller.foot_pos_h.numpy()
        samples.append(np.linalg.norm(measured_feet_base(group) - target, axis=-1))
    errors = np.stack(samples)  # (samples, worlds, 4)
    results = []
    for w in range(group.world_count):
        params = group.assets[group.world_robot_np[w]].params
        rms = float(np.sqrt(np.mean(errors[:, w] ** 2)))
        results.append(TrackingResult(params.name, rms, params.paper.step_length))
    return results
