"""A checkpoint's policy and an env of chosen robots, built the way ``manyquad play`` builds them.

The checkpoint reading and the actor are :mod:`manyquad.policy.policy_file`'s, the env factory
:mod:`manyquad.policy.env_factory`'s; this module only picks the robots (one env each) and any
override of the env config, and runs the deterministic loop.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from manyquad.envs.config import EnvConfig
from manyquad.policy.config import TrainConfig
from manyquad.policy.env_factory import resolve_env_factory
from manyquad.policy.policy_file import build_actor, evaluation_env_config, load_policy_checkpoint


@dataclass
class PolicyEnv:
    """An env (rsl-rl ``VecEnv``) and the checkpoint's actor (eval mode: its mean action)."""

    env: Any
    actor: torch.nn.Module
    train_config: TrainConfig
    env_config: EnvConfig


def resolve_robots(spec: str | None, trained: Sequence[str]) -> list[str]:
    """``None``: the trained robots; ``all``: the whole library; else names separated by commas."""
    if spec is None:
        return list(trained)
    if spec == "all":
        from manyquad.robots.usd_reader import library_robot_names

        return library_robot_names()
    names = [name.strip() for name in spec.split(",") if name.strip()]
    if not names:
        raise ValueError(f"no robot named in {spec!r}")
    return names


def make_policy_env(
    checkpoint: str | Path,
    robots: Sequence[str] | None = None,
    *,
    device: str = "cpu",
    envs_per_robot: int = 1,
    env_factory: str | Callable[[EnvConfig], Any] | None = None,
    **env_overrides: Any,
) -> PolicyEnv:
    """``envs_per_robot`` envs of each robot (default robots: those the policy was trained on) and the policy.

    ``env_overrides``: EnvConfig fields to replace (``use_graph=False``, ``seed=1``, ...).
    ``env_factory``: a ``module:callable`` name or a callable taking the EnvConfig (default: the project's env).
    """
    state, cfg = load_policy_checkpoint(checkpoint, device)
    names = list(robots) if robots else list(cfg.env.robots)
    env_cfg = evaluation_env_config(cfg.env, names, envs_per_robot, device, **env_overrides)
    env = resolve_env_factory(env_factory)(env_cfg)
    actor = build_actor(state, env.get_observations(), env.num_actions, device, source=str(checkpoint))
    return PolicyEnv(env=env, actor=actor, train_config=cfg, env_config=env_cfg)


def run_policy(
    policy_env: PolicyEnv, steps: int, after_step: Callable[[int, torch.Tensor], None] | None = None
) -> None:
    """``steps`` control steps of the actor's mean action; ``after_step(i, action)`` after each (e.g. a recorder),
    with the action the actor gave for that step."""
    env, actor = policy_env.env, policy_env.actor
    obs = env.get_observations()
    with torch.inference_mode():
        for i in range(steps):
            action = actor(obs)
            obs, _, _, _ = env.step(action)
            if after_step is not None:
                after_step(i, action)
