"""The env's perturbations (``[env.perturbations]``, ``PerturbationConfig``) on one robot in native MuJoCo, applied
to the ``mujoco`` model and data and in the deployment loop (``native_mujoco.NativeLoop``), with the env's draws.

- **The model's terms**, once when the loop is built, from the env's numpy streams (``envs.perturbation_draws``, the
  key of the robot's first env): friction as every geom's sliding coefficient (``geom_friction[:, 0]``; the
  ground's gets ``lo``, as in the env, since MuJoCo takes a contact's larger one); the base's ``body_mass`` and
  ``body_inertia`` times ``1 + f`` and its ``body_ipos`` shifted by the offset; the leg joints' ``dof_damping``,
  ``dof_frictionloss`` and ``dof_armature``; then ``mj_setConst``, as SolverMuJoCo does when notified.
- **At each reset**, from the kernels' streams (``kernels/perturbation_streams.py``) at the loop's control-step
  counter, as the env: the reset at the end of step c draws with counter c, the first one with 0. The motor strength
  and the Kp and Kd factors act in the loop's PD, ``tau = s clip(Kp kp_s e + Kd kd_s e', -tau_max, tau_max)``; the
  latency k and the first push time.
- **Latency** (:class:`PerturbedController`): a ring of the policy's clipped actions, so that the CPG applies the
  action of k policy steps ago (the rest action before the episode's first); the observation's previous action stays
  the policy's own.
- **Pushes**: the env's countdown of control steps; a push adds its drawn change to the free joint's horizontal
  velocity (``qvel[0:2]``, the body origin's: a uniform change moves every point alike) after the step's observation
  and before its physics, as the env adds it after writing the observation.
- **Observation noise**: the env's draws, one per entry of the full observation (``root_lin_vel_b`` included), at
  the counter of the step that wrote the observation; the actor's entries are added to the controller's.

A range ``[v, v]`` gives v on both sides. A wider one draws the env's numbers too (the same streams and counter), so
the two sides agree as long as the native loop resets on the env's steps: a fall on one side only parts the draws.
"""

from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from manyquad.envs.perturbation_config import PerturbationConfig
from manyquad.envs.perturbation_draws import TERM_SALT, draw_model_term
from manyquad.kernels import perturbation_streams as ps
from manyquad.kernels.observation_layout import layout_slice, observation_layout
from manyquad.policy.deploy import DeploymentController, SensorReadings


@dataclass(frozen=True)
class ResetDraws:
    """What a reset draws for the next episode."""

    torque_scale: float
    kp_scale: float
    kd_scale: float
    latency_steps: int
    push_steps_left: int
    """Control steps to the first push."""


class NativePerturbations:
    """The draws of one robot's env (seed and key) under ``cfg`` (module docstring)."""

    def __init__(self, cfg: PerturbationConfig, seed: int, key: int, control_dt: float):
        self.cfg, self.seed, self.key = cfg, int(seed), int(key)
        self.push_interval_steps = cfg.push_interval_steps(control_dt)

    def perturbed_model(self, model: Any, base_body: int, joint_dof: np.ndarray) -> Any:
        """A copy of a robot's ``mujoco.MjModel`` with the model's terms drawn in (``model`` stays the file's);
        ``base_body``: the base's body, ``joint_dof`` (J,): the leg joints' DOFs in the controller's order."""
        import mujoco

        cfg, model = self.cfg, copy.copy(model)
        if all(getattr(cfg, term) == getattr(PerturbationConfig(), term) for term in TERM_SALT):  # the model's terms
            return model
        if cfg.friction:
            mu = draw_model_term(self.seed, self.key, "friction", cfg.friction)
            robot_geom = model.geom_bodyid > 0
            model.geom_friction[robot_geom, 0] = np.float32(mu)
            model.geom_friction[~robot_geom, 0] = np.float32(cfg.friction[0])
        if cfg.base_mass_fraction != [0.0, 0.0] or cfg.base_com_offset != [0.0, 0.0]:
            base = base_body
            factor = 1.0 + draw_model_term(self.seed, self.key, "base_mass_fraction", cfg.base_mass_fraction)
            model.body_mass[base] *= factor
            model.body_inertia[base] *= factor
            model.body_ipos[base] += draw_model_term(self.seed, self.key, "base_com_offset", cfg.base_com_offset, 3)
        for term, field in (
            ("joint_damping", "dof_damping"),
            ("joint_friction", "dof_frictionloss"),
            ("joint_armature", "dof_armature"),
        ):
            lo_hi = getattr(cfg, term)
            if lo_hi:
                values = draw_model_term(self.seed, self.key, term, lo_hi, len(joint_dof))
                getattr(model, field)[joint_dof] = values.astype(np.float32)
        mujoco.mj_setConst(model, mujoco.MjData(model))  # the constants derived from masses and armature
        return model

    def reset_draws(self, counter: int) -> ResetDraws:
        """The draws of a reset at control step ``counter`` (``draw_reset_perturbations``)."""
        cfg, seed, key = self.cfg, self.seed, self.key
        rng = ps.WorldStream(seed, ps.SALT_ACTUATOR, key, counter)
        return ResetDraws(
            torque_scale=rng.uniform_in(*cfg.motor_strength),
            kp_scale=rng.uniform_in(*cfg.kp_scale),
            kd_scale=rng.uniform_in(*cfg.kd_scale),
            latency_steps=ps.WorldStream(seed, ps.SALT_LATENCY, key, counter).int_in(*cfg.action_latency_steps),
            push_steps_left=ps.WorldStream(seed, ps.SALT_PUSH, key, counter).int_in(*self.push_interval_steps),
        )

    def push(self, counter: int, heading: float) -> tuple[np.ndarray, int]:
        """A push at control step ``counter`` (``push_bases``) on a base of yaw ``heading`` [rad]: the change of the
        base's velocity (3,) in the world frame [m/s] and the control steps to the next push."""
        rng = ps.WorldStream(self.seed, ps.SALT_PUSH + 1, self.key, counter)
        magnitude = rng.uniform_in(*self.cfg.push_velocity)
        angle = heading + rng.uniform_in(*self.cfg.push_direction_rad)
        change = np.array([magnitude * np.cos(angle), magnitude * np.sin(angle), 0.0])
        return change, rng.int_in(*self.push_interval_steps)

    def actor_noise(self, counter: int, controller: DeploymentController) -> np.ndarray:
        """The noise of the observation written at control step ``counter`` (``add_observation_noise``), float32:
        one draw per entry of the full observation (``root_lin_vel_b`` included), the entries ``controller``'s
        policy observes kept."""
        c = controller
        layout = observation_layout(c.action_dim, c.observes_heading, c.observes_command)
        scale = self.cfg.noise_scale(layout)
        rng = ps.WorldStream(self.seed, ps.SALT_NOISE, self.key, counter)
        if self.cfg.observation_noise_kind == "gaussian":
            n = [rng.randn() for _ in scale]
        else:
            n = [np.float32(2.0) * rng.randf() - np.float32(1.0) for _ in scale]
        noise = scale * np.array(n, dtype=np.float32)
        if not c.observes_lin_vel:
            noise = np.delete(noise, np.arange(len(noise))[layout_slice(layout, "root_lin_vel_b")])
        return noise


class PerturbedController(DeploymentController):
    """The deployment controller with a simulated actuation delay and observation noise (module docstring):
    :meth:`set_latency` after each reset; :attr:`noise` is added to the next observation."""

    def __init__(self, *args: Any, **kwargs: Any):
        self.latency_steps = 0
        self.noise: np.ndarray | None = None
        """Added to the actor's observation at the next policy step (entries of the policy's layout); None: none."""
        super().__init__(*args, **kwargs)

    def reset(self, *args: Any, **kwargs: Any) -> None:
        super().reset(*args, **kwargs)
        self.set_latency(self.latency_steps)

    def set_latency(self, steps: int) -> None:
        """The episode's latency [policy steps]; the ring holds the rest action (the reset's ``action``)."""
        self.latency_steps = int(steps)
        self._ring = deque([self.action.copy()] * (steps + 1), maxlen=steps + 1)
        self.applied = self.action.copy()

    def applied_action(self) -> np.ndarray:
        self._ring.append(self.action.copy())
        self.applied = self._ring[0]
        """The action the CPG applied at the last policy step."""
        return self.applied

    def observe(self, sensors: SensorReadings) -> np.ndarray:
        observation = super().observe(sensors)
        return observation if self.noise is None else (observation + self.noise).astype(self.dtype)
