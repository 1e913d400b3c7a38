"""A NaN in one world's physics state during training: only that world resets, it is counted and logged, and
training goes on (on the CPU; ``tests/test_env_cuda.py`` checks the same guard inside the CUDA graph)."""

import nan_env
import numpy as np
import torch
from training_helpers import run_cli, write_tiny_config

from manyquad.kernels import env_step as k


def test_a_nan_resets_only_its_world_and_training_goes_on(tmp_path):
    config = write_tiny_config(tmp_path, max_iterations=2, save_interval=2)
    config.write_text(config.read_text().replace("envs_per_robot = 1", "envs_per_robot = 3"))
    run = tmp_path / "run"
    out = run_cli(["train", "--config", config, "--run-dir", run, "--env-factory", "nan_env:NanOnceEnv"])
    record = nan_env.RECORD
    env = record["env"]
    assert env.nan_resets == 1 and record["finite"]
    world = nan_env.POISON_WORLD  # rows of the first group are its worlds
    assert record["dones"][world] == 1 and record["reason"][world] == k.DONE_NAN
    others = [i for i in range(env.num_envs) if i != world and not record["dones"][i]]
    torch.testing.assert_close(record["lengths_after"][others], record["lengths_before"][others] + 1)
    assert (run / "model_2.pt").exists() and "done: 2 iterations" in out  # training went on to its end

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run))
    events.Reload()
    logged = [e.value for e in events.Scalars("/env/nan_resets")]
    assert np.isclose(max(logged), 1.0), logged  # the count, averaged over an iteration's steps once it happened
