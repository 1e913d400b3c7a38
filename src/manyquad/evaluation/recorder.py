"""Per-step recording of a ``ManyQuadrupedEnv`` rollout, for reports and figures.

After each control step :meth:`RolloutRecorder.record` copies to the host (evaluation only; training never does
this): ``env.metrics()``, the base position, each foot's target and measured position in its hip frame and its
position in the world, and the joints' mechanical energy. The energy is summed at the physics rate by a kernel
(``kernels/evaluation.py``) hooked after the controller's substep, inside the env's captured step: so the
recorder must be attached before the env's first step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import warp as wp

from manyquad.kernels.evaluation import accumulate_joint_energy

SERIES = (
    "forward_velocity",
    "lin_vel_h",
    "yaw_rate",
    "command",
    "tilt",
    "yaw_since_reset",
    "fell",
    "reset",
    "cpg_frequency",
    "cpg_amplitude",
    "cpg_phase",
    "foot_contact",
    "base_pos_w",
    "foot_target_h",
    "foot_measured_h",
    "foot_pos_w",
    "energy",
    "action_raw",
    "action",
)
"""Recorded series; each becomes an array (steps, envs, ...) in :attr:`Recording.data`."""


@dataclass
class Recording:
    """A finished rollout: per-step arrays with the env row second, and what the rows are."""

    robot_names: list[str]
    env_robot: np.ndarray
    """(envs,) robot index of each env row."""
    control_dt: float
    """Time between records [s]."""
    data: dict[str, np.ndarray] = field(default_factory=dict)
    """``forward_velocity`` [m/s]; ``lin_vel_h`` (steps, envs, 2) [m/s], ``yaw_rate`` [rad/s] and ``command``
    (steps, envs, 3), as ``env.metrics()`` gives them (the heading frame's velocities over the step; the command of
    a commanded policy, else 0); ``tilt`` [rad], ``fell`` (0/1), ``reset`` (0/1: the episode ended at this step, by a
    fall or a time-out, and the env was reset), ``cpg_frequency`` [Hz] and ``cpg_amplitude`` (r) (steps, envs, 4),
    ``cpg_phase`` (steps, envs, 4) [rad] each oscillator's phase in [0, 2 pi), ``foot_contact`` (0/1, 4 legs),
    ``base_pos_w`` [m], ``foot_target_h`` and
    ``foot_measured_h`` (steps, envs, 4, 3) [m] in each leg's hip (HFE) frame, ``foot_pos_w`` (steps, envs, 4, 3) [m],
    ``energy`` (steps, envs) [J], cumulative joint work ``sum |tau qd| dt`` since the recorder was attached;
    ``action_raw`` (steps, envs, 8): the policy's output as it was passed to the env (NaN where not given),
    ``action`` (steps, envs, 8): the action the CPG applied, in [-1, 1]."""

    @property
    def steps(self) -> int:
        return len(self.data["forward_velocity"])

    @property
    def time(self) -> np.ndarray:
        """Time at the end of each recorded step [s]."""
        return (np.arange(self.steps) + 1) * self.control_dt

    def rows_of(self, robot: str) -> np.ndarray:
        return np.flatnonzero(self.env_robot == self.robot_names.index(robot))


def quat_rotate(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4), (x, y, z, w)."""
    u, w = q_xyzw[..., :3], q_xyzw[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class RolloutRecorder:
    """Attach to an env before its first step; call :meth:`record` after every step; :meth:`finish` at the end."""

    def __init__(self, env) -> None:
        if env.captured:
            raise RuntimeError("attach the recorder before the env's first step (its step graph is captured then)")
        self.env = env
        self._series: dict[str, list[np.ndarray]] = {key: [] for key in SERIES}
        self._groups = [self._attach(rt) for rt in env._runtimes]

    def _attach(self, rt) -> dict:
        g, c = rt.group, rt.controller
        worlds = g.world_count
        energy = wp.zeros(worlds, dtype=wp.float64, device=g.device)
        substep = rt.stepper.before_substep
        dt = float(c.dt)

        def substep_and_measure(state, control):
            substep(state, control)
            wp.launch(
                accumulate_joint_energy,
                dim=worlds,
                inputs=[
                    g.qd_index,
                    dt,
                    control.joint_f.reshape((worlds, g.dof_stride)),
                    state.joint_qd.reshape((worlds, g.dof_stride)),
                    energy,
                ],
                device=g.device,
            )

        rt.stepper.before_substep = substep_and_measure
        foot_shape = g.foot_shape.numpy()
        shape_body = g.model.shape_body.numpy()[foot_shape]
        shape_offset = g.model.shape_transform.numpy()[foot_shape][..., :3]
        hip_origin = c.hip_pos.numpy() + c.abd_offset.numpy()  # the HFE joint at zero abduction, base frame
        return {"rt": rt, "energy": energy, "foot_body": shape_body, "foot_offset": shape_offset, "hfe": hip_origin}

    def record(self, action_raw: torch.Tensor | None = None) -> None:
        """Copy this step's quantities to the host; ``action_raw``: what the policy output for this step."""
        m = {key: value.detach().cpu().numpy() for key, value in self.env.metrics().items()}
        applied = self.env.applied_actions.detach().cpu().numpy().astype(np.float64)
        self._series["action"].append(applied)
        raw = np.full_like(applied, np.nan) if action_raw is None else action_raw.detach().cpu().numpy()
        self._series["action_raw"].append(raw.astype(np.float64))
        metric_keys = ("forward_velocity", "lin_vel_h", "yaw_rate", "command", "tilt", "yaw_since_reset")
        for key in (*metric_keys, "cpg_frequency", "cpg_amplitude", "cpg_phase", "foot_contact"):
            self._series[key].append(m[key].astype(np.float64))
        for key in ("fell", "reset"):
            self._series[key].append(m[key].astype(np.float64))
        parts: dict[str, list[np.ndarray]] = {k: [] for k in ("base_pos_w", "foot_target_h", "foot_measured_h")}
        parts |= {"foot_pos_w": [], "energy": []}
        for group in self._groups:
            rt = group["rt"]
            g, c = rt.group, rt.controller
            joint_q = g.state_0.joint_q.numpy().reshape(g.world_count, g.coord_stride)
            body_q = g.state_0.body_q.numpy()[group["foot_body"]]
            parts["base_pos_w"].append(joint_q[:, :3])
            parts["foot_target_h"].append(c.foot_pos_h.numpy())
            parts["foot_measured_h"].append(c.foot_pos_b.numpy() - group["hfe"])
            parts["foot_pos_w"].append(body_q[..., :3] + quat_rotate(body_q[..., 3:7], group["foot_offset"]))
            parts["energy"].append(group["energy"].numpy())
        for key, values in parts.items():
            self._series[key].append(np.concatenate(values).astype(np.float64))

    def finish(self) -> Recording:
        """The recording so far, as arrays."""
        env = self.env
        return Recording(
            robot_names=list(env.robot_names),
            env_robot=env.env_robot.cpu().numpy(),
            control_dt=float(env.cfg.control_dt),
            data={key: np.stack(values) for key, values in self._series.items()},
        )
