"""A full PPO training iteration on an env, timed: what ``manyquad bench --train`` adds to the env figures.

One iteration is what rsl-rl's learn loop does: a rollout of ``num_steps_per_env`` x (policy act, env step,
storage), the returns, and the PPO update (epochs x minibatches). rsl-rl's own ``PPO`` does the work, with the
paper's networks and PPO settings (the config defaults, Table II) unless a config is given. Samples/s come
from iterations synchronized only at their two phase boundaries (as training runs them); the split of an
iteration's time comes from further iterations synchronized around every env step as well.
"""

from __future__ import annotations

import contextlib
import sys
import time
from dataclasses import dataclass

import torch
import warp as wp
from rsl_rl.runners import OnPolicyRunner

from manyquad.envs.env import ManyQuadrupedEnv
from manyquad.policy.config import RunnerSection, TrainConfig, load_config, resolve_config_path
from manyquad.training.rsl_rl_cfg import rsl_rl_train_cfg


@dataclass
class IterationTiming:
    num_envs: int
    steps_per_env: int
    iterations: int
    iteration_s: float
    """Mean wall time of one iteration, synchronized only at its phase boundaries [s]."""
    env_step_s: float
    """Of an iteration timed again with the device synchronized around every env step: the env steps [s]."""
    act_s: float
    """... the policy's act and the storage during the rollout, and the returns [s]."""
    update_s: float
    """... the PPO update [s]."""

    @property
    def samples_per_iteration(self) -> int:
        return self.num_envs * self.steps_per_env

    @property
    def samples_per_s(self) -> float:
        return self.samples_per_iteration / self.iteration_s


def paper_ppo_config(env: ManyQuadrupedEnv, steps_per_env: int = 24) -> TrainConfig:
    """The paper's PPO and networks (the config defaults) on ``env``'s mix, one iteration long."""
    runner = RunnerSection(num_steps_per_env=steps_per_env, max_iterations=1)
    return TrainConfig(name="bench", env=env.cfg, runner=runner)


def config_ppo(env: ManyQuadrupedEnv, config: str) -> TrainConfig:
    """A training config's PPO, networks, steps per env and TF32 setting on ``env``'s mix, one iteration long."""
    cfg = load_config(resolve_config_path(config))
    runner = RunnerSection(
        num_steps_per_env=cfg.runner.num_steps_per_env, max_iterations=1, tf32=cfg.runner.tf32, check_for_nan=False
    )
    return TrainConfig(name=cfg.name, env=env.cfg, ppo=cfg.ppo, policy=cfg.policy, runner=runner)


def time_training_iterations(
    env: ManyQuadrupedEnv, cfg: TrainConfig, iterations: int = 3, warmup: int = 1
) -> IterationTiming:
    """``warmup`` PPO iterations on ``env``, then ``iterations`` timed as training runs them, then ``iterations``
    more with the device synchronized around each env step to split the time (mean times per iteration)."""
    if iterations < 1 or warmup < 0:
        raise ValueError(f"time_training_iterations: need iterations >= 1 and warmup >= 0, got {iterations}, {warmup}")
    if env.device.startswith("cuda"):
        torch.set_float32_matmul_precision("high" if cfg.runner.tf32 else "highest")
    with contextlib.redirect_stdout(sys.stderr):  # rsl-rl prints its models; stdout may be JSON
        runner = OnPolicyRunner(env, rsl_rl_train_cfg(cfg), log_dir=None, device=env.device)
    alg, steps = runner.alg, cfg.runner.num_steps_per_env
    alg.train_mode()
    obs = env.get_observations().to(env.device)

    def sync() -> None:
        wp.synchronize_device(env.wp_device)
        if env.device.startswith("cuda"):
            torch.cuda.synchronize(env.device)

    def iteration(split: bool) -> tuple[float, float]:
        """One iteration; returns (env step time if ``split``, time of the rollout and returns)."""
        nonlocal obs
        env_time = 0.0
        sync()
        start = time.perf_counter()
        with torch.inference_mode():
            for _ in range(steps):
                actions = alg.act(obs)
                if split:
                    sync()
                    t0 = time.perf_counter()
                obs, rewards, dones, extras = env.step(actions)
                if split:
                    sync()
                    env_time += time.perf_counter() - t0
                alg.process_env_step(obs, rewards, dones, extras)
            alg.compute_returns(obs)
        sync()
        return env_time, time.perf_counter() - start

    def update() -> float:
        start = time.perf_counter()
        alg.update()
        sync()
        return time.perf_counter() - start

    for _ in range(warmup):
        iteration(split=False)
        update()
    whole = sum(iteration(split=False)[1] + update() for _ in range(iterations)) / iterations
    env_s = act_s = update_s = 0.0
    for _ in range(iterations):
        env_time, rollout_time = iteration(split=True)
        env_s, act_s, update_s = env_s + env_time, act_s + rollout_time - env_time, update_s + update()
    return IterationTiming(
        num_envs=env.num_envs,
        steps_per_env=steps,
        iterations=iterations,
        iteration_s=whole,
        env_step_s=env_s / iterations,
        act_s=act_s / iterations,
        update_s=update_s / iterations,
    )
