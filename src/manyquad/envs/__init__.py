"""The vectorized multi-robot environment and its rsl-rl adapter (torch lives here)."""

from manyquad.envs.config import EnvConfig, ResetConfig, RewardConfig, TerminationConfig
from manyquad.envs.env import ManyQuadrupedEnv

__all__ = ["EnvConfig", "ManyQuadrupedEnv", "ResetConfig", "RewardConfig", "TerminationConfig"]
