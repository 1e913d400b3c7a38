"""Training on the terrain grid: a real CPU run of two iterations on a small grid under velocity commands, whose
progress line shows the mean curriculum level and whose TensorBoard log holds each robot's level."""

from __future__ import annotations

import re

from training_helpers import run_cli

from manyquad.envs.grid_terrain import LEVEL_LOG_PREFIX


def test_a_run_on_the_grid_shows_the_mean_level_and_logs_each_robot_s(tmp_path):
    config = tmp_path / "grid.toml"
    config.write_text(
        """
[env]
robots = ["a1", "dog1"]
envs_per_robot = 2
device = "cpu"
episode_length_s = 0.2

[env.commands]
enabled = true

[env.terrain]
kind = "grid"

[env.terrain.grid]
levels = 3
columns = 2
tile_size = 2.0
max_start_level = 2

[policy]
actor_hidden_dims = [32]
critic_hidden_dims = [32]

[runner]
num_steps_per_env = 24
max_iterations = 2
save_interval = 1
"""
    )
    out = run_cli(["train", "--config", config, "--run-dir", tmp_path / "run"])
    levels = [float(x) for x in re.findall(r"\| level (\d+\.\d\d) \|", out)]
    assert len(levels) == 2 and all(0.0 <= x <= 2.0 for x in levels), out

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tmp_path / "run"))
    events.Reload()
    tags = {tag for tag in events.Tags()["scalars"] if tag.startswith(LEVEL_LOG_PREFIX)}
    assert tags == {f"{LEVEL_LOG_PREFIX}a1", f"{LEVEL_LOG_PREFIX}dog1"}, events.Tags()["scalars"]
