"""``manyquad bench``: env steps/s of the bare physics and of the full env step, measured in one run.

The bare physics is the env's own models and solvers stepped ``substeps`` times per control step
(one graph per group, the groups concurrent on their own streams, like the env; and once more with
the groups one after the other on one stream, to show what the concurrency gains), with the joint
torques the env last wrote held fixed. With
fixed torques the robots would slowly collapse and touch the ground with more links, so the state
is restored to the env's every :data:`WINDOW` control steps (outside the timing): both figures see
the same contacts. The ratio env / bare is what our layer (CPG, IK, PD, observation, reward,
resets, torch hand-off) costs.

With ``--train`` the same env also runs full PPO iterations (rsl-rl, the paper's networks and settings;
:mod:`manyquad.training.bench_iteration`), and the iteration's time is split into bare physics, our layer
(env step minus physics), the policy's act and storage during the rollout, and the PPO update. The goal figure
is end-to-end samples/s against the floor of bare physics plus PPO on the same models. The PPO update alone is
timed for rsl-rl's ``PPO.update`` and for ``DevicePPO.update``, eager and replaying its CUDA graph, in the same run
(the ratios to rsl-rl's: before and after).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, replace

import torch
import warp as wp

from manyquad.envs.config import EnvConfig
from manyquad.envs.env import ManyQuadrupedEnv
from manyquad.errors import UsageError
from manyquad.robots.usd_reader import library_robot_names
from manyquad.sim.groups import RobotGroup
from manyquad.sim.streams import GroupStreams


@dataclass
class BenchResult:
    device: str
    num_envs: int
    robots: int
    control_steps: int
    physics_env_steps_per_s: float
    physics_sequential_env_steps_per_s: float
    """Bare physics with the groups stepped one after the other (the env before the groups ran concurrently)."""
    env_env_steps_per_s: float
    training: TrainingBreakdown | None = None

    @property
    def ratio(self) -> float:
        return self.env_env_steps_per_s / self.physics_env_steps_per_s


@dataclass
class TrainingBreakdown:
    """PPO iterations: samples/s as training runs them, and one iteration's time split by what spends it."""

    samples_per_iteration: int
    samples_per_s: float
    iteration_s: float
    """Wall time of one iteration as training runs it [s]."""
    physics_s: float
    """The env steps' time times the bare-physics share of an env step (env rate / physics rate)."""
    our_layer_s: float
    """The rest of the env steps: CPG, IK, PD, observation, reward, resets (negative within noise)."""
    policy_act_s: float
    ppo_update_s: float
    update_stock_s: float
    """One PPO update alone on the last rollout, by rsl-rl's ``PPO.update`` [s]."""
    update_device_s: float
    """... by ``DevicePPO.update`` (``manyquad.training.ppo``) eager, from the same models and rollout [s]."""
    update_graph_s: float
    """... by ``DevicePPO.update`` replaying its minibatch step as a CUDA graph (eager on the CPU) [s]."""

    @property
    def update_speedup(self) -> float:
        """rsl-rl's update time over ours (above 1: ours is faster)."""
        return self.update_stock_s / self.update_device_s

    @property
    def update_graph_speedup(self) -> float:
        """rsl-rl's update time over the graphed one's."""
        return self.update_stock_s / self.update_graph_s

    @property
    def split_s(self) -> float:
        return self.physics_s + self.our_layer_s + self.policy_act_s + self.ppo_update_s

    @property
    def floor_ratio(self) -> float:
        """Of the split iteration, bare physics + PPO (act, update) over the whole: the goal is >= 0.85."""
        return (self.physics_s + self.policy_act_s + self.ppo_update_s) / self.split_s

    def shares(self) -> dict[str, float]:
        parts = ("physics_s", "our_layer_s", "policy_act_s", "ppo_update_s")
        return {p.removesuffix("_s"): getattr(self, p) / self.split_s for p in parts}


def _training_breakdown(
    env: ManyQuadrupedEnv, physics_rate: float, env_rate: float, config: str | None = None
) -> TrainingBreakdown:
    from manyquad.training.bench_iteration import config_ppo, paper_ppo_config, time_training_iterations

    timing = time_training_iterations(env, config_ppo(env, config) if config else paper_ppo_config(env))
    physics_s = timing.env_step_s * env_rate / physics_rate
    return TrainingBreakdown(
        samples_per_iteration=timing.samples_per_iteration,
        samples_per_s=timing.samples_per_s,
        iteration_s=timing.iteration_s,
        physics_s=physics_s,
        our_layer_s=timing.env_step_s - physics_s,
        policy_act_s=timing.act_s,
        ppo_update_s=timing.update_s,
        update_stock_s=timing.update_stock_s,
        update_device_s=timing.update_device_s,
        update_graph_s=timing.update_graph_s,
    )


def _mix(envs: int) -> dict[str, int]:
    names = library_robot_names()
    base, extra = divmod(envs, len(names))
    if base == 0:
        raise UsageError(f"--envs must be at least {len(names)} (one env per robot)")
    return {n: base + (1 if i < extra else 0) for i, n in enumerate(names)}


WINDOW = 5
"""Control steps per timed window of bare physics; the state is restored between windows (see module doc)."""


def _time_physics(env: ManyQuadrupedEnv, steps: int, concurrent: bool = True) -> float:
    """Env steps/s of the env's solvers alone: each group on its own stream (``concurrent``) or all on one."""
    groups = env.groups
    saved = []
    for g in groups:
        q, qd = g.state_0.joint_q, g.state_0.joint_qd
        assert q is not None and qd is not None  # the robots have joints
        saved.append((wp.clone(q), wp.clone(qd)))
    dt = env.cfg.physics_dt
    streams = GroupStreams(env.wp_device, len(groups) if concurrent else 1)
    branches = list(range(len(groups))) if concurrent else [0] * len(groups)

    def advance(g: RobotGroup) -> None:
        for _ in range(env.cfg.substeps // 2):  # two steps per iteration: end on the same buffers
            g.physics_step(g.state_0, g.state_1, dt)
            g.physics_step(g.state_1, g.state_0, dt)

    def restore():
        for g, (q, qd) in zip(groups, saved, strict=True):
            g.state_0.joint_q.assign(q)
            g.state_0.joint_qd.assign(qd)

    graphs: list[wp.Graph | None] = [None] * len(groups)

    def control_step() -> None:
        with streams.on(0):
            streams.fork()
            for i, (g, branch) in enumerate(zip(groups, branches, strict=True)):
                with streams.on(branch):
                    graph = graphs[i]
                    if graph is not None:
                        wp.capture_launch(graph)
                    else:
                        advance(g)
            streams.join()

    control_step()  # warm-up
    if env._use_graph:
        for i, (g, branch) in enumerate(zip(groups, branches, strict=True)):
            with streams.on(branch), wp.ScopedCapture(device=env.wp_device) as capture:
                advance(g)
            graphs[i] = capture.graph
    elapsed = 0.0
    for _ in range(max(1, steps // WINDOW)):
        restore()
        wp.synchronize_device(env.wp_device)
        start = time.perf_counter()
        for _ in range(WINDOW):
            control_step()
        wp.synchronize_device(env.wp_device)
        elapsed += time.perf_counter() - start
    restore()  # hand the env back its state
    return max(1, steps // WINDOW) * WINDOW * env.num_envs / elapsed


def _time_env(env: ManyQuadrupedEnv, steps: int) -> float:
    gen = torch.Generator(device=env.device).manual_seed(0)
    actions = torch.rand(steps, env.num_envs, env.num_actions, generator=gen, device=env.device) * 2 - 1
    env.step(actions[0])  # warm-up and capture
    wp.synchronize_device(env.wp_device)
    start = time.perf_counter()
    for i in range(steps):
        env.step(actions[i])
    wp.synchronize_device(env.wp_device)
    return steps * env.num_envs / (time.perf_counter() - start)


def run_bench(device: str, envs: int, steps: int, train: bool = False, config: str | None = None) -> BenchResult:
    """The bench on ``envs`` envs spread over the 16 robots: the default env, or with ``config`` that config's env
    (its observation, CPG, contacts) and PPO."""
    env = ManyQuadrupedEnv(_bench_env_config(device, envs, config))
    env_rate = _time_env(env, steps)
    physics_rate = _time_physics(env, steps)
    sequential_rate = _time_physics(env, steps, concurrent=False)
    training = _training_breakdown(env, physics_rate, env_rate, config) if train else None
    return BenchResult(
        device=f"{env.wp_device.alias} ({env.wp_device.name})",
        num_envs=env.num_envs,
        robots=len(env.robot_names),
        control_steps=steps,
        physics_env_steps_per_s=physics_rate,
        physics_sequential_env_steps_per_s=sequential_rate,
        env_env_steps_per_s=env_rate,
        training=training,
    )


def _bench_env_config(device: str, envs: int, config: str | None) -> EnvConfig:
    if config is None:
        return EnvConfig(robots=_mix(envs), device=device)
    from manyquad.policy.config import load_config, resolve_config_path

    return replace(load_config(resolve_config_path(config)).env, robots=_mix(envs), device=device)


def bench_command(args: argparse.Namespace) -> int:
    result = run_bench(args.device, args.envs, args.steps, train=args.train, config=args.config)
    kernels = _kernel_timings(args.device, args.envs) if args.kernels else []
    if args.json:
        out = {**asdict(result), "ratio": result.ratio}
        if result.training is not None:
            tb = result.training
            out["training"].update(
                floor_ratio=tb.floor_ratio,
                shares=tb.shares(),
                update_speedup=tb.update_speedup,
                update_graph_speedup=tb.update_graph_speedup,
            )
        if kernels:
            out["kernels"] = [{**asdict(t), "ratio": t.ratio} for t in kernels]
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0
    print(f"device            {result.device}")
    print(f"envs              {result.num_envs} ({result.robots} robots), {result.control_steps} control steps")
    print(f"bare physics      {result.physics_env_steps_per_s:12.0f} env steps/s (groups concurrent)")
    print(
        f"  groups in turn  {result.physics_sequential_env_steps_per_s:12.0f} env steps/s "
        f"(concurrent / in turn {result.physics_env_steps_per_s / result.physics_sequential_env_steps_per_s:.2f})"
    )
    print(f"full env step     {result.env_env_steps_per_s:12.0f} env steps/s")
    print(f"ratio env/physics {result.ratio:12.3f}")
    if (t := result.training) is not None:
        print(f"training          {t.samples_per_s:12.0f} samples/s ({t.samples_per_iteration} per PPO iteration)")
        print("  time per iteration: " + ", ".join(f"{k} {v:.1%}" for k, v in t.shares().items()))
        print(f"  end-to-end / (bare physics + PPO) {t.floor_ratio:.3f}")
        print(
            f"  PPO update alone: rsl-rl {t.update_stock_s * 1e3:.1f} ms, device {t.update_device_s * 1e3:.1f} ms "
            f"(rsl-rl / device {t.update_speedup:.2f}), graph {t.update_graph_s * 1e3:.1f} ms "
            f"(rsl-rl / graph {t.update_graph_speedup:.2f})"
        )
    for t in kernels:
        print(
            f"group {len(t.robots):2d} robots x {t.worlds:5d} worlds: our kernels {t.kernels_us:8.1f} us/substep, "
            f"solver step {t.solver_us:8.1f} us, ratio {t.ratio:.3f}"
        )
    return 0


def _kernel_timings(device: str, envs: int) -> list:
    from manyquad.sim.bench_kernels import time_group
    from manyquad.sim.groups import build_groups

    return [time_group(g) for g in build_groups(_mix(envs), device)]
