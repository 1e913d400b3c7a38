"""A robot can be named by its USD file as well as by its library name: in the env config and in play."""

import shutil

import pytest
import torch

from manyquad.assets import ASSET_DIR
from manyquad.envs import EnvConfig, ManyQuadrupedEnv
from manyquad.robots.usd_reader import check_robot_ref, robot_usd_path


def test_a_usd_path_is_a_robot_reference(tmp_path):
    path = tmp_path / "my_robot.usda"
    shutil.copy(ASSET_DIR / "go1.usda", path)
    assert robot_usd_path(str(path)) == path and robot_usd_path("go1") == ASSET_DIR / "go1.usda"
    check_robot_ref(str(path))
    check_robot_ref("go1")
    with pytest.raises(ValueError, match="does not exist"):
        check_robot_ref(str(tmp_path / "missing.usda"))
    with pytest.raises(ValueError, match="unknown robot 'go7'"):
        check_robot_ref("go7")


def test_env_runs_a_robot_from_its_file_beside_a_library_robot(tmp_path):
    path = tmp_path / "my_go1.usda"
    shutil.copy(ASSET_DIR / "go1.usda", path)
    env = ManyQuadrupedEnv(EnvConfig(robots={str(path): 1, "go1": 1}, seed=2))
    assert sorted(env.robot_names) == sorted([str(path), "go1"])
    hold = torch.full((env.num_envs, env.num_actions), -1.0)  # the command at rest: both stand
    for _ in range(50):
        obs, _, dones, _ = env.step(hold)
        assert not dones.any()
    assert torch.isfinite(obs["policy"]).all()
    with pytest.raises(ValueError, match=r"EnvConfig.robots: robot file .* does not exist"):
        EnvConfig(robots={str(tmp_path / "none.usda"): 1})


def test_play_takes_a_robot_file(tmp_path, capsys):
    """``manyquad play --robots path.usda``: a robot outside the library, played with a shipped policy."""
    import json
    from pathlib import Path

    from manyquad.cli import main

    path = tmp_path / "a1.usda"  # keyed by its stem: the library A1's initial conditions, wherever the file lies
    shutil.copy(ASSET_DIR / "a1.usda", path)
    policy = Path(__file__).resolve().parents[1] / "policies" / "paper.pt"
    out = tmp_path / "play.json"
    argv = ["play", "--checkpoint", str(policy), "--robots", f"{path},a1", "--seconds", "1", "--envs", "1"]
    assert main([*argv, "--json", str(out)]) == 0
    rows = {row["robot"]: row for row in json.loads(out.read_text())["robots"]}
    assert set(rows) == {str(path), "a1"}
    assert str(path) in capsys.readouterr().out
    mine, library = rows[str(path)], rows["a1"]
    assert mine["forward_velocity"] > 0.3, mine  # A1 from its own file walks with the shipped policy
    assert mine["forward_velocity"] == pytest.approx(library["forward_velocity"], abs=0.05), (mine, library)


def test_a_config_can_name_robots_from_its_robot_folders(tmp_path):
    folder = tmp_path / "my_robots"
    folder.mkdir()
    shutil.copy(ASSET_DIR / "go1.usda", folder / "my_go1.usda")
    env = ManyQuadrupedEnv(EnvConfig(robots={"my_go1": 1, "a1": 1}, robot_dirs=[str(folder)], seed=1))
    assert sorted(env.robot_names) == ["a1", "my_go1"]
    hold = torch.full((env.num_envs, env.num_actions), -1.0)
    for _ in range(20):
        _, _, dones, _ = env.step(hold)
        assert not dones.any()
    with pytest.raises(ValueError, match=r"unknown robot 'my_go2' .*nor my_go2.usda in"):
        EnvConfig(robots={"my_go2": 1}, robot_dirs=[str(folder)])
    with pytest.raises(ValueError, match=r"robot_dirs: .* is not a folder"):
        EnvConfig(robots={"a1": 1}, robot_dirs=[str(tmp_path / "none")])


def test_robot_folders_in_a_training_config(tmp_path):
    from manyquad.policy.config import config_from_dict

    folder = tmp_path / "robots"
    folder.mkdir()
    shutil.copy(ASSET_DIR / "a1.usda", folder / "my_a1.usda")
    data = {
        "env": {"robots": ["my_a1", "go1"], "envs_per_robot": 1, "device": "cpu", "robot_dirs": [str(folder)]},
        "runner": {"num_steps_per_env": 4, "total_samples": 100},
    }
    cfg = config_from_dict(data, name="mine", source="mine.toml")
    assert cfg.env.robot_dirs == [str(folder)] and set(cfg.env.robots) == {"my_a1", "go1"}
