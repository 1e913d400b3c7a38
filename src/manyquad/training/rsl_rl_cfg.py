"""The typed training config as the ``train_cfg`` dict that rsl-rl 5.5's ``OnPolicyRunner`` reads."""

from __future__ import annotations

import dataclasses
from typing import Any

from manyquad.policy.config import TrainConfig

OBS_GROUPS = {"actor": ["policy"], "critic": ["critic"]}
"""The env's observation groups (``get_observations()`` keys) that feed rsl-rl's actor and critic."""
DEVICE_PPO = "manyquad.training.ppo:DevicePPO"
"""rsl-rl's ``class_name`` of our PPO (``[ppo] device_schedule = true``); ``PPO`` is rsl-rl's own."""


def rsl_rl_train_cfg(cfg: TrainConfig) -> dict[str, Any]:
    """rsl-rl's runner config: ``algorithm`` (:data:`DEVICE_PPO`, or rsl-rl's ``PPO`` with
    ``[ppo] device_schedule = false``), ``actor``/``critic`` (MLPModel), observation groups, rollout. ``[ppo]
    cuda_graph`` is an argument of ours only (:class:`~manyquad.training.ppo.DevicePPO`'s), not rsl-rl's.

    ``save_interval`` is 1: rsl-rl then calls the runner's ``save`` after every iteration, and our runner
    (``manyquad.training.runner``) writes a checkpoint only every ``[runner].save_interval`` iterations.
    """
    ppo = dataclasses.asdict(cfg.ppo)
    ours = {"cuda_graph": ppo.pop("cuda_graph")}
    algorithm, ours = (DEVICE_PPO, ours) if ppo.pop("device_schedule") else ("PPO", {})
    mlp = {
        "class_name": "MLPModel",
        "activation": cfg.policy.activation,
        "obs_normalization": cfg.policy.obs_normalization,
    }
    return {
        "algorithm": {"class_name": algorithm, **ppo, **ours, "rnd_cfg": None, "symmetry_cfg": None},
        "actor": {
            **mlp,
            "hidden_dims": list(cfg.policy.actor_hidden_dims),
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": cfg.policy.init_noise_std,
                "std_type": cfg.policy.noise_std_type,
            },
        },
        "critic": {**mlp, "hidden_dims": list(cfg.policy.critic_hidden_dims)},
        "obs_groups": {key: list(groups) for key, groups in OBS_GROUPS.items()},
        "num_steps_per_env": cfg.runner.num_steps_per_env,
        "save_interval": 1,
        "check_for_nan": cfg.runner.check_for_nan,
        "multi_gpu": None,
        "torch_compile_mode": None,
        "logger": "tensorboard",
        "experiment_name": cfg.runner.experiment_name,
        "run_name": cfg.name,
    }
