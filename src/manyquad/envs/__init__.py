"""The vectorized multi-robot environment and its rsl-rl adapter (torch lives here).

The env is imported on first use, so that the command line's parser (``manyquad.cli``) loads no physics.
"""

from manyquad.envs.config import (
    CommandConfig,
    CpgConfig,
    EnvConfig,
    PerturbationConfig,
    ResetConfig,
    RewardConfig,
    TerminationConfig,
    TerrainConfig,
)

__all__ = [
    "CommandConfig",
    "CpgConfig",
    "EnvConfig",
    "ManyQuadrupedEnv",
    "PerturbationConfig",
    "ResetConfig",
    "RewardConfig",
    "TerminationConfig",
    "TerrainConfig",
]


def __getattr__(name: str):
    if name == "ManyQuadrupedEnv":
        from manyquad.envs.env import ManyQuadrupedEnv

        return ManyQuadrupedEnv
    raise AttributeError(f"module 'manyquad.envs' has no attribute {name!r}")
