"""One progress line per PPO iteration, on top of rsl-rl's logger (which still writes all of TensorBoard)."""

from __future__ import annotations

import contextlib
import datetime
import io
import statistics
import time
from collections.abc import Callable

import torch
from rsl_rl.utils.logger import Logger

ROBOT_LOG_PREFIX = "/robot/"
"""The env's per-robot statistics in ``extras["log"]``: ``/robot/<name>/<stat>``."""


class ProgressLogger(Logger):
    """rsl-rl's ``Logger`` with its 30-line console block per iteration replaced by one line.

    The line: iteration/total, samples/s, ETA, mean reward per step over the rollout (and mean episode return once
    episodes have ended), the learning rate, and each robot's mean forward velocity [m/s] over the rollout.
    ``verbose=True`` prints rsl-rl's block as well.
    """

    def __init__(self, *args, robot_names: list[str], verbose: bool = False, **kwargs):
        super().__init__(*args, **kwargs)
        self.robot_names = list(robot_names)
        self.verbose = verbose
        self._reward_sum = torch.zeros((), device=self.device)
        self._reward_steps = 0
        self.last_line = ""
        self.after_iteration: Callable[[int], None] | None = None
        """Called on every rank after each iteration's log (the runner's time limit and sync check)."""
        self.deadline: float | None = None
        """``time.monotonic()`` at which the run stops for its time limit (set by the runner's ``learn``); the ETA
        is never later."""

    def process_env_step(
        self, rewards: torch.Tensor, dones: torch.Tensor, extras: dict, intrinsic_rewards: torch.Tensor | None = None
    ) -> None:
        super().process_env_step(rewards, dones, extras, intrinsic_rewards)
        self._reward_sum += rewards.mean()  # stays on the device: no host sync per step
        self._reward_steps += 1

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float, **kwargs) -> None:
        velocities = self.robot_means("forward_velocity")  # before rsl-rl's log clears the step extras
        reward = (self._reward_sum / max(self._reward_steps, 1)).item()
        self._reward_sum.zero_()
        self._reward_steps = 0
        quiet = contextlib.nullcontext() if self.verbose else contextlib.redirect_stdout(io.StringIO())
        with quiet:
            super().log(
                it=it, start_it=start_it, total_it=total_it, collect_time=collect_time, learn_time=learn_time, **kwargs
            )
        samples = self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size
        done = it + 1 - start_it
        eta = self.tot_time / done * (total_it - it - 1)
        limit = ""
        if self.deadline is not None and (left := self.deadline - time.monotonic()) < eta:
            eta, limit = max(0.0, left), " (time limit)"
        episode = f"{statistics.mean(self.rewbuffer):.2f}" if self.rewbuffer else "-"
        robots = " ".join(f"{name} {velocities.get(name, float('nan')):.2f}" for name in self.robot_names)
        self.last_line = (
            f"it {it + 1}/{total_it} | {samples / (collect_time + learn_time):,.0f} samples/s | "
            f"ETA {datetime.timedelta(seconds=round(eta))}{limit} | reward/step {reward:+.4f} episode {episode} | "
            f"lr {kwargs['learning_rate']:.1e} | v_x[m/s] {robots}"
        )
        if not self.disable_logs:  # rank 0 prints
            print(self.last_line, flush=True)
        if self.after_iteration is not None:
            self.after_iteration(it)

    def robot_means(self, stat: str) -> dict[str, float]:
        """Mean over this rollout's steps of ``extras["log"]["/robot/<name>/<stat>"]``, per robot."""
        values: dict[str, list[torch.Tensor]] = {}
        for step in self.ep_extras:
            for key, value in step.items():
                if key.startswith(ROBOT_LOG_PREFIX) and key.endswith(f"/{stat}"):
                    name = key[len(ROBOT_LOG_PREFIX) : -len(stat) - 1]
                    values.setdefault(name, []).append(
                        torch.as_tensor(value, dtype=torch.float, device=self.device).mean()
                    )
        means = [torch.stack(v).mean() for v in values.values()]
        return dict(zip(values, torch.stack(means).tolist(), strict=True)) if means else {}
