"""Fixtures of the evaluation tests: a checkpoint of a tiny one-iteration run (a 12- and a 16-joint robot) and its
ONNX export, the same for an estimator-free actor and for the velocity task (commands and steering). The policies do
not walk; the tests check the machinery, not the gait."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from evaluation_helpers import run_cli

TINY_CONFIG = """
[env]
robots = ["a1", "dog1"]
envs_per_robot = 1
device = "cpu"

[policy]
actor_hidden_dims = [64, 64]
critic_hidden_dims = [64, 64]

[runner]
num_steps_per_env = 8
max_iterations = 1
save_interval = 1
"""


def _tiny_run(tmp_path_factory, config_text: str) -> Path:
    folder = tmp_path_factory.mktemp("tiny_run")
    config = folder / "tiny.toml"
    config.write_text(config_text)
    run_cli(["train", "--config", config, "--run-dir", folder / "run"])
    path = folder / "run" / "model_1.pt"
    assert path.is_file()
    return path


def _export(checkpoint: Path, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("onnx") / "policy.onnx"
    run_cli(["export", "--checkpoint", checkpoint, "-o", path])
    return path


@pytest.fixture(scope="session")
def checkpoint(tmp_path_factory) -> Path:
    """``model_1.pt`` of a one-iteration training run."""
    return _tiny_run(tmp_path_factory, TINY_CONFIG)


@pytest.fixture(scope="session")
def onnx_policy(checkpoint, tmp_path_factory) -> Path:
    """The checkpoint's actor exported by ``manyquad export``."""
    return _export(checkpoint, tmp_path_factory)


@pytest.fixture(scope="session")
def heading_checkpoint(tmp_path_factory) -> Path:
    """The same tiny run with the heading in the observation (``observe_heading``)."""
    return _tiny_run(tmp_path_factory, TINY_CONFIG.replace('device = "cpu"', 'device = "cpu"\nobserve_heading = true'))


@pytest.fixture(scope="session")
def heading_onnx_policy(heading_checkpoint, tmp_path_factory) -> Path:
    return _export(heading_checkpoint, tmp_path_factory)


@pytest.fixture(scope="session")
def estimator_free_checkpoint(tmp_path_factory) -> Path:
    """The same tiny run with an estimator-free actor (``actor_observes_lin_vel = false``): 50 observations."""
    text = TINY_CONFIG.replace('device = "cpu"', 'device = "cpu"\nactor_observes_lin_vel = false')
    return _tiny_run(tmp_path_factory, text)


@pytest.fixture(scope="session")
def estimator_free_onnx_policy(estimator_free_checkpoint, tmp_path_factory) -> Path:
    return _export(estimator_free_checkpoint, tmp_path_factory)


CONFIG_DIR = Path(__file__).resolve().parents[2] / "train" / "configs"


def _tiny_omni_config() -> str:
    """velocity.toml (commands, steering, its rewards and phases), shrunk: a1 and dog1, 1 env each, 16 steps, one
    iteration."""
    text = (CONFIG_DIR / "velocity.toml").read_text()
    text = re.sub(r"robots = \[.*?\]\n", 'robots = ["a1", "dog1"]\n', text, flags=re.S)
    text = text.replace("envs_per_robot = 1024", "envs_per_robot = 1").replace('device = "cuda:0"', 'device = "cpu"')
    text = text.replace("[512, 256, 128]", "[64, 64]")
    text = text.replace("num_steps_per_env = 12", "num_steps_per_env = 16").replace("save_interval = 100", "")
    return re.sub(r"total_samples = .*\n", "max_iterations = 1\nsave_interval = 1\n", text)


@pytest.fixture(scope="session")
def omni_checkpoint(tmp_path_factory) -> Path:
    """``model_1.pt`` of a one-iteration velocity run: 64 observations (the command last), 16 actions."""
    return _tiny_run(tmp_path_factory, _tiny_omni_config())


@pytest.fixture(scope="session")
def omni_onnx_policy(omni_checkpoint, tmp_path_factory) -> Path:
    return _export(omni_checkpoint, tmp_path_factory)
