"""One progress line per PPO iteration, on top of rsl-rl's logger (which still writes all of TensorBoard).

The statistics are gathered off the critical path: rsl-rl's logger reads every env step's finished episodes back
to the host (``nonzero()``, ``.cpu()``: one host synchronization per step, which stalls the GPU while the host
prepares the next step) and averages each of the env's ~100 logged scalars with a ``torch.cat`` per step at the end
of the iteration. Here each step only adds into device tensors, and the iteration reads them back once.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import math
import statistics
import time
from collections.abc import Callable

import torch
from rsl_rl.utils.logger import Logger

from manyquad.envs.grid_terrain import LEVEL_LOG_PREFIX

ROBOT_LOG_PREFIX = "/robot/"
"""The env's per-robot statistics in ``extras["log"]``: ``/robot/<name>/<stat>``."""


class ProgressLogger(Logger):
    """rsl-rl's ``Logger`` with its 30-line console block per iteration replaced by one line, and its per-step
    statistics kept on the device.

    TensorBoard gets the same tags as from rsl-rl's logger: each ``extras["log"]`` key as the mean over the
    iteration's steps, and ``Train/mean_reward`` and ``Train/mean_episode_length`` as the means over the episodes
    that ended during the iteration (rsl-rl: over the last 100 episodes).

    The line: iteration/total, samples/s, ETA, mean reward per step over the rollout (and mean episode return once
    episodes have ended), the learning rate, and each robot's mean forward velocity [m/s] over the rollout (with
    commands: its mean linear tracking error [m/s] instead), and on a terrain grid the mean curriculum level over the
    robots.
    ``verbose=True`` prints rsl-rl's block as well.
    """

    def __init__(self, *args, robot_names: list[str], verbose: bool = False, **kwargs):
        super().__init__(*args, **kwargs)
        self.robot_names = list(robot_names)
        self.verbose = verbose
        self._reward_sum = torch.zeros((), device=self.device)
        self._reward_steps = 0
        self._log_keys: list[str] = []
        self._log_sums: torch.Tensor | None = None
        """(keys,) the env's ``extras["log"]`` scalars summed over the iteration's steps."""
        self._episode_sums = torch.zeros(3, device=self.device)
        """Of the episodes ended during the iteration: return sum, length sum [steps], count."""
        self.last_line = ""
        self.last_means: dict[str, float] = {}
        """The last iteration's mean of each ``extras["log"]`` key over its steps (rank 0)."""
        self.after_iteration: Callable[[int], None] | None = None
        """Called on every rank after each iteration's log (the runner's time limit and sync check)."""
        self.iteration_seconds: list[float] = []
        """Each iteration's rollout plus update time [s] in this process (the first holds its kernel builds)."""
        self.deadline: float | None = None
        """``time.monotonic()`` at which the run stops for its time limit (set by the runner's ``learn``); the ETA
        is never later."""

    def process_env_step(
        self, rewards: torch.Tensor, dones: torch.Tensor, extras: dict, intrinsic_rewards: torch.Tensor | None = None
    ) -> None:
        """Add one step's rewards, ended episodes and logged scalars into device tensors (no host sync)."""
        self._reward_sum += rewards.mean()
        self._reward_steps += 1
        if self.writer is None:  # ranks other than 0 keep no statistics (as rsl-rl's logger)
            return
        self._add_log(extras.get("log", {}))
        self.cur_reward_sum += rewards
        self.cur_episode_length += 1
        ended = (dones > 0).float()
        self._episode_sums += torch.stack(
            [(self.cur_reward_sum * ended).sum(), (self.cur_episode_length * ended).sum(), ended.sum()]
        )
        self.cur_reward_sum *= 1.0 - ended
        self.cur_episode_length *= 1.0 - ended

    def _add_log(self, log: dict) -> None:
        if not log:
            return
        if self._log_sums is None:
            self._log_keys = list(log)
            with torch.inference_mode(False):  # the rollout runs in inference mode; the sums outlive it
                self._log_sums = torch.zeros(len(self._log_keys), device=self.device)
        elif len(log) != len(self._log_keys):
            raise ValueError(f"the env's extras['log'] changed its keys: {sorted(log)} after {self._log_keys}")
        values = [torch.as_tensor(log[key], dtype=torch.float, device=self.device) for key in self._log_keys]
        self._log_sums += torch.stack([v.reshape(()) for v in values])

    def _read_statistics(self, it: int) -> tuple[float, dict[str, float]]:
        """The iteration's mean reward per step and mean logged scalars (one host read); episodes into rsl-rl's
        buffers; the device sums reset."""
        steps = max(self._reward_steps, 1)
        sums = [self._reward_sum.reshape(1), self._episode_sums]
        if self._log_sums is not None:
            sums.append(self._log_sums)
        values = torch.cat(sums).tolist()
        reward, (returns, lengths, count), logged = values[0] / steps, values[1:4], values[4:]
        if not math.isfinite(reward):
            raise FloatingPointError(f"iteration {it + 1}: the mean reward per step is {reward} (non-finite)")
        if count > 0:
            self.rewbuffer.clear()
            self.lenbuffer.clear()
            self.rewbuffer.append(returns / count)
            self.lenbuffer.append(lengths / count)
        self._reward_sum.zero_()
        self._reward_steps = 0
        self._episode_sums.zero_()
        means = {key: value / steps for key, value in zip(self._log_keys, logged, strict=True)}
        if self._log_sums is not None:
            self._log_sums.zero_()
        return reward, means

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float, **kwargs) -> None:
        reward, logged = self._read_statistics(it)
        self.last_means = logged
        if self.writer is not None:
            for key, value in logged.items():
                self.writer.add_scalar(key, value, it)
        # A commanded env's velocities average commands of every direction to about 0: its line shows how far
        # each robot is from its command instead.
        tracking = self.robot_means("lin_vel_error")
        per_robot, label = (tracking, "err_v[m/s]") if tracking else (self.robot_means("forward_velocity"), "v_x[m/s]")
        quiet = contextlib.nullcontext() if self.verbose else contextlib.redirect_stdout(io.StringIO())
        with quiet:
            super().log(
                it=it, start_it=start_it, total_it=total_it, collect_time=collect_time, learn_time=learn_time, **kwargs
            )
        samples = self.cfg["num_steps_per_env"] * self.num_envs * self.gpu_world_size
        self.iteration_seconds.append(collect_time + learn_time)
        done = it + 1 - start_it
        eta = self.tot_time / done * (total_it - it - 1)
        limit = ""
        if self.deadline is not None and (left := self.deadline - time.monotonic()) < eta:
            eta, limit = max(0.0, left), " (time limit)"
        episode = f"{statistics.mean(self.rewbuffer):.2f}" if self.rewbuffer else "-"
        robots = " ".join(f"{name} {per_robot.get(name, float('nan')):.2f}" for name in self.robot_names)
        levels = [value for key, value in logged.items() if key.startswith(LEVEL_LOG_PREFIX)]
        level = f" | level {statistics.mean(levels):.2f}" if levels else ""
        self.last_line = (
            f"it {it + 1}/{total_it} | {samples / (collect_time + learn_time):,.0f} samples/s | "
            f"trained {self.tot_time:.1f} s | "
            f"ETA {datetime.timedelta(seconds=round(eta))}{limit} | reward/step {reward:+.4f} episode {episode} | "
            f"lr {kwargs['learning_rate']:.1e}{level} | {label} {robots}"
        )
        if not self.disable_logs:  # rank 0 prints
            print(self.last_line, flush=True)
        if self.after_iteration is not None:
            self.after_iteration(it)

    def robot_means(self, stat: str) -> dict[str, float]:
        """Mean over the last logged iteration's steps of ``extras["log"]["/robot/<name>/<stat>"]``, per robot."""
        suffix = f"/{stat}"
        return {
            key[len(ROBOT_LOG_PREFIX) : -len(suffix)]: value
            for key, value in self.last_means.items()
            if key.startswith(ROBOT_LOG_PREFIX) and key.endswith(suffix)
        }
