"""Training under torchrun: 2 ranks (gloo on the CPU) share the envs and stay in sync; rank 0 checkpoints."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from manyquad.training.distributed import DistributedContext, split_robots

ROOT = Path(__file__).resolve().parents[2]


def test_split_robots_gives_every_rank_every_robot():
    mix = {"a1": 5, "dog1": 2}
    shares = [split_robots(mix, DistributedContext(2, rank, rank)) for rank in (0, 1)]
    assert shares == [{"a1": 3, "dog1": 1}, {"a1": 2, "dog1": 1}]
    with pytest.raises(ValueError, match="'dog1' has 2 envs, fewer than the 3 ranks"):
        split_robots(mix, DistributedContext(3, 0, 0))


def _config(tmp_path: Path) -> Path:
    path = tmp_path / "ddp.toml"
    path.write_text(
        """
[env]
robots = ["a1", "dog1"]
envs_per_robot = 2
device = "cpu"

[policy]
actor_hidden_dims = [32, 32]
critic_hidden_dims = [32, 32]

[runner]
num_steps_per_env = 8
total_samples = 64  # 2 updates of the whole run's 2 x 2 envs x 8 steps (not of one rank's half)
save_interval = 1
"""
    )
    return path


def _torchrun(*args: str) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "GIT_OPTIONAL_LOCKS": "0"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "-m", "manyquad.cli", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    return proc.stdout


def test_two_ranks_train_in_sync_and_resume(tmp_path):
    run = tmp_path / "run"
    out = _torchrun("train", "--config", str(_config(tmp_path)), "--run-dir", str(run), "--check-sync")
    assert re.findall(r"parameters in sync on 2 ranks after iteration (\d+)", out) == ["1", "2"]
    assert len(re.findall(r"^it \d+/2 ", out, flags=re.M)) == 2  # one progress line per iteration: rank 0's
    assert sorted(p.name for p in run.glob("model_*.pt")) == ["model_1.pt", "model_2.pt"]
    assert len(list(run.glob("events.out.tfevents.*"))) == 1  # only rank 0 writes TensorBoard
    state = torch.load(run / "model_2.pt", weights_only=False)
    assert state["iter"] == 2 and state["infos"]["train_config"]["env"]["robots"] == {"a1": 2, "dog1": 2}

    out = _torchrun("train", "--resume", str(run), "--max-iterations", "1", "--check-sync")
    assert "parameters in sync on 2 ranks after iteration 3" in out
    assert (run / "model_3.pt").exists()
