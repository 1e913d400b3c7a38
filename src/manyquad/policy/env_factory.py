"""Which env class a run builds: ``manyquad.envs.ManyQuadrupedEnv``, or any ``module:callable`` taking an EnvConfig."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from rsl_rl.env import VecEnv

from manyquad.envs.config import EnvConfig

DEFAULT_ENV_FACTORY = "manyquad.envs:ManyQuadrupedEnv"
"""The project's vectorized env (an ``rsl_rl.env.VecEnv``)."""


def resolve_env_factory(spec: str | Callable[[EnvConfig], Any] | None = None) -> Callable[[EnvConfig], VecEnv]:
    """The callable named ``module.path:attr`` (default: :data:`DEFAULT_ENV_FACTORY`); a callable is returned as
    it is (a test's env, say)."""
    if callable(spec):
        return spec
    spec = spec or DEFAULT_ENV_FACTORY
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"env factory must be 'module.path:callable', got {spec!r}")
    factory = getattr(importlib.import_module(module_name), attr, None)
    if not callable(factory):
        raise ValueError(f"env factory {spec!r}: {module_name} has no callable {attr!r}")
    return factory
