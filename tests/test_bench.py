"""``manyquad bench --train --json``: one JSON document whose figures are consistent and complete."""

import json
import re

import pytest

from manyquad.cli import main


def test_bench_train_json_splits_a_ppo_iteration(capsys):
    assert main(["bench", "--envs", "16", "--steps", "10", "--train", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)  # stdout holds the JSON only (rsl-rl's prints go to stderr)
    assert result["num_envs"] == 16 and result["robots"] == 16
    assert result["ratio"] == pytest.approx(result["env_env_steps_per_s"] / result["physics_env_steps_per_s"])
    t = result["training"]
    assert t["samples_per_iteration"] == 16 * 24  # the paper's 24 steps per env
    assert t["samples_per_s"] == pytest.approx(t["samples_per_iteration"] / t["iteration_s"])
    assert min(t["physics_s"], t["policy_act_s"], t["ppo_update_s"]) > 0.0
    assert sum(t["shares"].values()) == pytest.approx(1.0)
    split = t["physics_s"] + t["our_layer_s"] + t["policy_act_s"] + t["ppo_update_s"]
    assert t["shares"]["ppo_update"] == pytest.approx(t["ppo_update_s"] / split)
    assert t["floor_ratio"] == pytest.approx(1.0 - t["shares"]["our_layer"])
    # The update alone, rsl-rl's and ours (eager, graphed) in the same run: timed (speeds are not asserted).
    assert min(t["update_stock_s"], t["update_device_s"], t["update_graph_s"]) > 0.0
    assert t["update_speedup"] == pytest.approx(t["update_stock_s"] / t["update_device_s"])
    assert t["update_graph_speedup"] == pytest.approx(t["update_stock_s"] / t["update_graph_s"])


def test_bench_train_prints_the_three_update_times(capsys):
    assert main(["bench", "--envs", "16", "--steps", "5", "--train"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "PPO update alone" in line]
    assert len(lines) == 1 and re.search(r"rsl-rl [\d.]+ ms, device [\d.]+ ms \(rsl-rl / device [\d.]+\)", lines[0])
    assert re.search(r"graph [\d.]+ ms \(rsl-rl / graph [\d.]+\)", lines[0])
