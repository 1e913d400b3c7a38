"""A full PPO training iteration on an env, timed: what ``manyquad bench --train`` adds to the env figures.

One iteration is what rsl-rl's learn loop does: a rollout of ``num_steps_per_env`` x (policy act, env step,
storage), the returns, and the PPO update (epochs x minibatches). rsl-rl's own ``PPO`` does the work, with the
paper's networks and PPO settings (the config defaults, Table II) unless a config is given. Samples/s come
from iterations synchronized only at their two phase boundaries (as training runs them); the split of an
iteration's time comes from further iterations synchronized around every env step as well.

The PPO update alone is then timed three times on the last rollout: rsl-rl's own ``PPO.update``, our
``DevicePPO.update`` (``manyquad.training.ppo``) eager, and with its minibatch step replayed as a CUDA graph
(``[ppo] cuda_graph``; on the CPU the eager update again), each from the same models, alternating, in the same run.
Two untimed iterations and updates come first: the graphed update captures at its second.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
import warp as wp
from rsl_rl.algorithms import PPO
from rsl_rl.runners import OnPolicyRunner

from manyquad.envs.env import ManyQuadrupedEnv
from manyquad.policy.config import RunnerSection, TrainConfig, load_config, resolve_config_path
from manyquad.training.rsl_rl_cfg import rsl_rl_train_cfg
from manyquad.training.runner import set_learning_rate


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
    """... the PPO update [s] (the config's: ``[ppo] device_schedule``, ``cuda_graph``)."""
    update_stock_s: float
    """The PPO update alone on the last rollout, rsl-rl's ``PPO.update`` [s]."""
    update_device_s: float
    """... and ``DevicePPO.update`` eager, from the same models, in the same run [s]."""
    update_graph_s: float
    """... and ``DevicePPO.update`` replaying its CUDA graph (eager on the CPU), likewise [s]."""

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
    env: ManyQuadrupedEnv, cfg: TrainConfig, iterations: int = 3, warmup: int = 2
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
    iteration(split=False)  # a rollout to update from
    stock_s, device_s, graph_s = time_ppo_updates(runner, cfg, sync, iterations, warmup)
    return IterationTiming(
        num_envs=env.num_envs,
        steps_per_env=steps,
        iterations=iterations,
        iteration_s=whole,
        env_step_s=env_s / iterations,
        act_s=act_s / iterations,
        update_s=update_s / iterations,
        update_stock_s=stock_s,
        update_device_s=device_s,
        update_graph_s=graph_s,
    )


def time_ppo_updates(
    runner: OnPolicyRunner, cfg: TrainConfig, sync: Callable[[], None], repeats: int = 3, warmup: int = 2
) -> tuple[float, float, float]:
    """Mean time of one PPO update [s] by rsl-rl's ``PPO``, by ``DevicePPO`` eager and by ``DevicePPO`` with its
    CUDA graph: all built from ``runner``'s models and updating from its filled storage, ``warmup`` untimed updates
    each (at least 2: the graphed one captures at its second), then ``repeats`` alternating."""
    obs = runner.env.get_observations().to(runner.device)
    algs = []
    for device_schedule, cuda_graph in ((False, False), (True, False), (True, True)):
        ppo = dataclasses.replace(cfg.ppo, device_schedule=device_schedule, cuda_graph=cuda_graph)
        variant = dataclasses.replace(cfg, ppo=ppo)
        train_cfg = rsl_rl_train_cfg(variant)
        train_cfg["multi_gpu"] = runner.cfg["multi_gpu"]
        with contextlib.redirect_stdout(sys.stderr):
            alg = PPO.construct_algorithm(obs, runner.env, train_cfg, runner.device)
        alg.actor.load_state_dict(runner.alg.actor.state_dict())
        alg.critic.load_state_dict(runner.alg.critic.state_dict())
        alg.storage = runner.alg.storage  # the update reads it and only resets its step counter
        set_learning_rate(alg, runner.alg.learning_rate)
        alg.train_mode()
        algs.append(alg)

    def update(alg: PPO) -> float:
        sync()
        start = time.perf_counter()
        alg.update()
        sync()
        return time.perf_counter() - start

    for _ in range(max(warmup, 2)):
        for alg in algs:
            update(alg)
    totals = [0.0, 0.0, 0.0]
    for _ in range(repeats):
        for i, alg in enumerate(algs):
            totals[i] += update(alg)
    stock_s, device_s, graph_s = (total / repeats for total in totals)
    return stock_s, device_s, graph_s
