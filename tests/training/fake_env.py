"""A stand-in for ``ManyQuadrupedEnv`` with the same API and no physics: fast tests of the training machinery.

Each env's forward velocity follows its mean frequency action, so a policy can learn something; episodes end on a
time-out or, rarely, a random "fall". ``MANYQUAD_FAKE_ENV_STEP_S`` (seconds) makes every step sleep, so that a
subprocess test can kill a run mid-way.
"""

from __future__ import annotations

import os
import time

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from manyquad.envs.config import EnvConfig

OBS_DIM = 24
CRITIC_DIM = 28


class FakeQuadrupedEnv(VecEnv):
    """``VecEnv`` with ManyQuadrupedEnv's attributes: robot_names, env_robot, metrics(), per-robot log keys."""

    def __init__(self, cfg: EnvConfig):
        self.cfg = cfg
        self.device = cfg.device
        self.robot_names = list(cfg.robots)
        counts = torch.tensor([cfg.robots[name] for name in self.robot_names])
        self.env_robot = torch.repeat_interleave(torch.arange(len(self.robot_names)), counts).to(self.device)
        self.num_envs = int(counts.sum())
        self.num_actions = 8
        self.max_episode_length = cfg.max_episode_length
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self._gen = torch.Generator(device=self.device).manual_seed(cfg.seed)
        self._sleep = float(os.environ.get("MANYQUAD_FAKE_ENV_STEP_S", "0"))
        self._size = 0.2 + 0.05 * self.env_robot.float()  # robots differ
        n = self.num_envs
        self._velocity = torch.zeros(n, device=self.device)
        self._tilt = torch.zeros(n, device=self.device)
        self._freq = torch.zeros(n, 4, device=self.device)
        self._amp = torch.ones(n, 4, device=self.device)
        self._fell = torch.zeros(n, dtype=torch.bool, device=self.device)
        self._obs = torch.zeros(n, OBS_DIM, device=self.device)

    def get_observations(self) -> TensorDict:
        critic = torch.cat([self._obs, self._velocity[:, None], self._tilt[:, None], self._freq[:, :2]], dim=1)
        return TensorDict({"policy": self._obs.clone(), "critic": critic}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if self._sleep:
            time.sleep(self._sleep)
        a = actions.clamp(-1.0, 1.0)
        self._amp = 0.5 + 1.75 * (a[:, :4] + 1.0)
        self._freq = 2.5 * (a[:, 4:] + 1.0)
        self._velocity = self._size * self._freq.mean(dim=1) * self._amp.mean(dim=1) / 4.0
        noise = torch.rand(self.num_envs, generator=self._gen, device=self.device)
        self._tilt = 0.05 * (a[:, :4] - a[:, 4:]).abs().mean(dim=1) + 0.01 * noise
        dt = self.cfg.control_dt
        reward = 8.0 * torch.clamp(self._velocity * dt, max=self.cfg.v_max * dt) - 0.25 * self._tilt
        self.episode_length_buf += 1
        self._fell = noise < 0.002
        time_outs = self.episode_length_buf >= self.max_episode_length
        dones = self._fell | time_outs
        self.episode_length_buf[dones] = 0
        phase = self.episode_length_buf.float()[:, None] * dt * self._freq
        self._obs = torch.cat([a, torch.sin(phase), torch.cos(phase), self._amp, self._tilt[:, None].expand(-1, 4)], 1)
        log = {}
        for index, name in enumerate(self.robot_names):
            mask = self.env_robot == index
            log[f"/robot/{name}/forward_velocity"] = self._velocity[mask].mean()
            log[f"/robot/{name}/fall_rate"] = self._fell[mask].float().mean()
        return self.get_observations(), reward, dones.long(), {"time_outs": time_outs, "log": log}

    def metrics(self) -> dict[str, torch.Tensor]:
        return {
            "forward_velocity": self._velocity.clone(),
            "tilt": self._tilt.clone(),
            "cpg_frequency": self._freq.clone(),
            "cpg_amplitude": self._amp.clone(),
            "fell": self._fell.clone(),
            "yaw_since_reset": 2.0 * self._tilt - 0.1,
        }
