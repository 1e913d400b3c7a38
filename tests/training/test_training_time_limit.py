"""``manyquad train --time-limit S``: the run stops, checkpointed, at the first iteration boundary after S seconds
(a GPU call of bounded length), says so, and ``--resume`` continues from there."""

import re

import torch
from training_helpers import FAKE_ENV_FACTORY, run_cli, write_tiny_config

from manyquad.training.checkpoint import checkpoint_iteration, latest_checkpoint


def test_time_limit_stops_checkpointed_and_resume_continues(tmp_path, monkeypatch):
    monkeypatch.setenv("MANYQUAD_FAKE_ENV_STEP_S", "0.01")  # 8 steps: about 0.1 s per iteration
    config = write_tiny_config(tmp_path, max_iterations=100_000, save_interval=100_000)
    run = tmp_path / "run"
    factory = ["--env-factory", FAKE_ENV_FACTORY]
    out = run_cli(["train", "--config", config, "--run-dir", run, "--time-limit", 1.0, *factory])
    stopped = int(re.search(r"time limit reached: stopped after iteration (\d+) \(checkpointed\)", out).group(1))
    assert 1 <= stopped < 100 and checkpoint_iteration(latest_checkpoint(run)) == stopped
    assert re.search(r"^it \d+/100000 \| .* ETA [0-9:]+ \(time limit\) \|", out, flags=re.M)  # the ETA is the limit's
    assert torch.load(latest_checkpoint(run), weights_only=False)["iter"] == stopped

    out = run_cli(["train", "--resume", run, "--max-iterations", 2, *factory])
    assert f"it {stopped + 2}/{stopped + 2} " in out
    assert checkpoint_iteration(latest_checkpoint(run)) == stopped + 2
