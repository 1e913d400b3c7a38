"""Helpers of the training tests: run the CLI in-process, write small configs, name the env factory."""

from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path

from manyquad.cli import main

ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = ROOT / "train" / "configs"
HERE = Path(__file__).resolve().parent
FAKE_ENV_FACTORY = "fake_env:FakeQuadrupedEnv"
"""``--env-factory`` of the fake env (importable from this folder)."""


def factory_args(env_factory: str | None) -> list[str]:
    """CLI arguments selecting the env: none for the real env."""
    return ["--env-factory", env_factory] if env_factory else []


def run_cli(argv: list[str]) -> str:
    """``manyquad ARGV`` in this process; its stdout (also echoed, for pytest's report on failure)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main([str(a) for a in argv])
    sys.stdout.write(out.getvalue())
    assert rc == 0, out.getvalue()
    return out.getvalue()


def write_tiny_config(folder: Path, name: str = "tiny", *, max_iterations: int = 3, save_interval: int = 1) -> Path:
    """A small CPU config: a 12-joint and a 16-joint robot, 1 env each, 8 steps per env, a small MLP."""
    path = Path(folder) / f"{name}.toml"
    path.write_text(
        f"""
[env]
robots = ["a1", "dog1"]
envs_per_robot = 1
device = "cpu"

[policy]
actor_hidden_dims = [64, 64]
critic_hidden_dims = [64, 64]

[runner]
num_steps_per_env = 8
max_iterations = {max_iterations}
save_interval = {save_interval}
random_initial_episode_length = true
"""
    )
    return path
