"""Training configs: the shipped TOML files, errors that name file/section/key, and the rsl-rl dict."""

import copy
import dataclasses
import inspect
import json
import math

import pytest
import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from rsl_rl.modules.distribution import GaussianDistribution
from rsl_rl.utils import resolve_callable
from tensordict import TensorDict
from training_helpers import CONFIG_DIR

from manyquad.policy.config import ConfigError, config_from_dict, load_config
from manyquad.training.ppo import DevicePPO
from manyquad.training.rsl_rl_cfg import DEVICE_PPO, rsl_rl_train_cfg

ALL_ROBOTS = {
    "a1", "aliengo", "anymal_b", "anymal_c", "b1", "dog1", "dog2", "dog3",
    "go1", "hyq", "laikago", "little_dog", "mini_cheetah", "solo", "spot", "spot_micro",
}  # fmt: skip
TABLE_II = {
    "num_learning_epochs": 5,
    "num_mini_batches": 4,
    "clip_param": 0.2,
    "entropy_coef": 0.01,
    "gamma": 0.99,
    "lam": 0.95,
    "learning_rate": 1e-3,
    "schedule": "adaptive",
    "desired_kl": 0.01,
}


def _assert_paper_ppo(cfg):
    for key, value in TABLE_II.items():
        assert getattr(cfg.ppo, key) == value, key
    assert cfg.policy.actor_hidden_dims == cfg.policy.critic_hidden_dims == [512, 256, 128]
    assert cfg.policy.activation == "elu"
    assert cfg.samples_per_update == 98304
    assert cfg.samples_per_update // cfg.ppo.num_mini_batches == 24576
    assert cfg.max_iterations == math.ceil(1.4e8 / 98304) == 1425


def test_paper_config():
    cfg = load_config(CONFIG_DIR / "paper.toml")
    assert cfg.name == "paper" and set(cfg.env.robots) == ALL_ROBOTS
    assert set(cfg.env.robots.values()) == {256} and cfg.env.v_max == 1.5 and cfg.env.device == "cuda:0"
    assert cfg.runner.num_steps_per_env == 24
    _assert_paper_ppo(cfg)


def test_heldout_config_leaves_out_hyq_dog3_b1():
    cfg = load_config(CONFIG_DIR / "heldout.toml")
    assert set(cfg.env.robots) == ALL_ROBOTS - {"hyq", "dog3", "b1"}
    assert set(cfg.env.robots.values()) == {1260} and cfg.env.v_max == 1.5 and cfg.env.observe_heading
    assert cfg.samples_per_update == 16380 * 12 and cfg.max_iterations == math.ceil(1.4e8 / (16380 * 12)) == 713


def test_hardware_config_is_all_16_robots_at_one_metre_per_second():
    cfg = load_config(CONFIG_DIR / "hardware.toml")
    assert set(cfg.env.robots) == ALL_ROBOTS and set(cfg.env.robots.values()) == {1024} and cfg.env.v_max == 1.0
    assert cfg.max_iterations == 713


def test_quick_config_is_a_small_cpu_smoke_run():
    cfg = load_config(CONFIG_DIR / "experiments" / "quick.toml")
    assert set(cfg.env.robots) == ALL_ROBOTS and set(cfg.env.robots.values()) == {1}
    assert cfg.env.device == "cpu" and cfg.runner.num_steps_per_env == 24 and cfg.max_iterations <= 50
    assert "smoke" in (CONFIG_DIR / "experiments" / "quick.toml").read_text().lower()


def test_smooth_config_is_the_paper_reward_plus_the_action_terms():
    cfg = load_config(CONFIG_DIR / "smooth.toml")
    paper = load_config(CONFIG_DIR / "paper.toml")
    assert cfg.env.reward.action_bound_weight > 0.0 and cfg.env.reward.action_rate_weight > 0.0
    assert paper.env.reward.action_bound_weight == paper.env.reward.action_rate_weight == 0.0
    for key in ("forward_weight", "orientation_weight", "energy_weight", "only_positive_total"):
        assert getattr(cfg.env.reward, key) == getattr(paper.env.reward, key), key
    _assert_paper_ppo(cfg)


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.rglob("*.toml")), ids=lambda p: str(p.relative_to(CONFIG_DIR)))
def test_every_shipped_config_loads_and_round_trips(path):
    cfg = load_config(path)
    assert cfg.name == path.stem
    assert config_from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


@pytest.mark.parametrize("name", ["paper", "heldout", "hardware", "experiments/quick"])
def test_resolved_config_round_trips_through_json(name):
    cfg = load_config(CONFIG_DIR / f"{name}.toml")
    assert config_from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


BASE = {
    "env": {"robots": ["a1", "go1"], "envs_per_robot": 2, "device": "cpu", "v_max": 1.5},
    "ppo": {"learning_rate": 1e-3, "num_mini_batches": 4, "gamma": 0.99},
    "policy": {"actor_hidden_dims": [64, 64]},
    "runner": {"num_steps_per_env": 24, "total_samples": 1e4, "save_interval": 10},
}


def _set(data: dict, path: str, value) -> dict:
    data = copy.deepcopy(data)
    *parents, key = path.split(".")
    node = data
    for part in parents:
        node = node.setdefault(part, {})
    node[key] = value
    return data


BAD_VALUES = [
    ("ppo.lr", 1e-3, "bad.toml: [ppo].lr: unknown key"),
    ("ppo.learning_rate", -1e-3, "bad.toml: [ppo].learning_rate: must be in (0, 1], got -0.001"),
    ("ppo.num_mini_batches", 0, "bad.toml: [ppo].num_mini_batches: must be a positive integer, got 0"),
    ("ppo.num_mini_batches", 2.5, "bad.toml: [ppo].num_mini_batches: must be of type int, got 2.5"),
    ("ppo.gamma", 0.0, "bad.toml: [ppo].gamma: must be in (0, 1], got 0.0"),
    ("ppo.gamma", 1.5, "bad.toml: [ppo].gamma: must be in (0, 1], got 1.5"),
    ("ppo.schedule", "cosine", "bad.toml: [ppo].schedule: must be one of adaptive, fixed"),
    ("env.robots", ["a1", "robot_x"], "bad.toml: [env]: EnvConfig.robots: unknown robot 'robot_x'"),
    ("env", {"robots": {"a1": 1.5}}, "bad.toml: [env].robots.a1: must be a positive integer, got 1.5"),
    ("env", {"robots": {"a1": 0}}, "bad.toml: [env]: EnvConfig.robots['a1'] must be a positive integer, got 0"),
    ("env.envs_per_robot", 2.5, "bad.toml: [env].envs_per_robot: must be a positive integer, got 2.5"),
    ("env.device", "gpu0", "bad.toml: [env].device: must be 'cpu' or 'cuda[:N]', got 'gpu0'"),
    ("env.device", "cuda:x", "bad.toml: [env].device: must be 'cpu' or 'cuda[:N]', got 'cuda:x'"),
    ("env.v_max", 20.0, "bad.toml: [env]: EnvConfig.v_max must be in (0, 10] m/s, got 20.0"),
    ("env.reward.speed_weight", 1.0, "bad.toml: [env.reward].speed_weight: unknown key"),
    (
        "env.reward.action_rate_weight",
        -0.1,
        "bad.toml: [env.reward]: RewardConfig.action_rate_weight must be finite and >= 0, got -0.1",
    ),
    ("runner.total_samples", -5, "bad.toml: [runner].total_samples: must be in (0, inf), got -5"),
    ("runner.total_samples", "many", "bad.toml: [runner].total_samples: must be of type float, got 'many'"),
    ("runner.max_iterations", 10, "bad.toml: [runner].max_iterations: give exactly one of max_iterations"),
    ("runner.save_interval", 0, "bad.toml: [runner].save_interval: must be a positive integer, got 0"),
    ("policy.actor_hidden_dims", [64, "x"], "bad.toml: [policy].actor_hidden_dims: must be a non-empty list"),
    ("policy.activation", "relu6", "bad.toml: [policy].activation: must be one of elu"),
    ("optimizer.name", "adam", "bad.toml: [optimizer]: unknown section (known: env, ppo, policy, runner)"),
    ("seed", 3, "bad.toml: [seed]: unknown top-level key"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD_VALUES, ids=[f"{p}={v!r}" for p, v, _ in BAD_VALUES])
def test_bad_value_is_a_named_error(path, value, message):
    with pytest.raises(ConfigError) as err:
        config_from_dict(_set(BASE, path, value), name="bad", source="bad.toml")
    assert str(err.value).startswith(message), str(err.value)


def test_base_of_the_bad_values_is_valid():
    cfg = config_from_dict(BASE, name="base", source="base.toml")
    assert cfg.env.robots == {"a1": 2, "go1": 2} and cfg.max_iterations == math.ceil(1e4 / 96)


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("[env\nrobots = 1\n")
    with pytest.raises(ConfigError, match=r"^broken.toml: not valid TOML"):
        load_config(bad)
    bad.write_text('[env]\nrobots = ["a1"]\nenvs_per_robot = 1\n')
    with pytest.raises(ConfigError, match=r"^broken.toml: \[runner\]: missing section"):
        load_config(bad)
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "missing.toml")


def test_a_config_extends_another_and_gives_only_what_it_changes(tmp_path):
    """Tables merge key by key over the base (recursively, through two levels of ``extends``); a list replaces the
    base's; the file that extends names the config."""
    (tmp_path / "base.toml").write_text(
        '[env]\nrobots = ["a1", "go1"]\nenvs_per_robot = 2\nv_max = 1.2\n[env.reward]\naction_rate_weight = 0.5\n'
        "[runner]\ntotal_samples = 10000\nnum_steps_per_env = 24\n"
    )
    (tmp_path / "middle.toml").write_text('extends = "base"\n[env.reward]\naction_bound_weight = 0.25\n')
    (tmp_path / "top.toml").write_text(
        'extends = "middle.toml"\n[env]\nrobots = ["solo"]\n[runner]\nnum_steps_per_env = 12\n'
    )
    cfg = load_config(tmp_path / "top.toml")
    assert cfg.name == "top" and cfg.env.robots == {"solo": 2} and cfg.env.v_max == 1.2
    assert (cfg.env.reward.action_rate_weight, cfg.env.reward.action_bound_weight) == (0.5, 0.25)
    assert cfg.runner.num_steps_per_env == 12 and cfg.max_iterations == math.ceil(1e4 / 24)


def test_a_bad_extends_is_an_error_naming_the_file(tmp_path):
    (tmp_path / "a.toml").write_text('extends = "b"\n')
    (tmp_path / "b.toml").write_text('extends = "a"\n')
    with pytest.raises(ConfigError, match=r"^b.toml: extends: a cycle \(a.toml -> b.toml -> a.toml\)"):
        load_config(tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text('extends = "no_such_config"\n')
    with pytest.raises(ConfigError, match=r"no config 'no_such_config'"):
        load_config(tmp_path / "c.toml")
    (tmp_path / "d.toml").write_text("extends = 3\n")
    with pytest.raises(ConfigError, match=r"^d.toml: extends: must be a config name or a path, got 3"):
        load_config(tmp_path / "d.toml")


def test_the_shipped_configs_that_extend_another_differ_from_it_only_where_they_say():
    fast, base = (
        load_config(CONFIG_DIR / "experiments" / "fast_heading.toml"),
        load_config(CONFIG_DIR / "forward_fast.toml"),
    )
    assert (fast.env.cpg.phase_coupling, base.env.cpg.phase_coupling) == (0.0, 4.0)
    assert fast.env.observe_heading and base.env.observe_heading
    fast_dict, base_dict = fast.to_dict(), base.to_dict()
    for d in (fast_dict, base_dict):
        d.pop("name"), d["env"]["cpg"].pop("phase_coupling"), d["runner"].pop("experiment_name")
    assert fast_dict == base_dict


def _parameters(callable_) -> set[str]:
    return set(inspect.signature(callable_).parameters)


def test_rsl_rl_cfg_uses_only_arguments_rsl_rl_takes():
    cfg = load_config(CONFIG_DIR / "paper.toml")
    rsl = rsl_rl_train_cfg(cfg)
    assert rsl["algorithm"]["class_name"] == DEVICE_PPO and rsl["actor"]["class_name"] == "MLPModel"
    assert resolve_callable(DEVICE_PPO) is DevicePPO and issubclass(DevicePPO, PPO)
    stock = rsl_rl_train_cfg(dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, device_schedule=False)))
    ours = {"cuda_graph"}  # DevicePPO's own argument: rsl-rl's PPO gets none of it
    assert rsl["algorithm"]["cuda_graph"] is True
    assert stock["algorithm"] == {k: v for k, v in {**rsl["algorithm"], "class_name": "PPO"}.items() if k not in ours}
    assert set(rsl["algorithm"]) - {"class_name"} - ours <= _parameters(PPO.__init__)
    assert ours <= _parameters(DevicePPO.__init__)
    assert set(rsl["actor"]) - {"class_name"} <= _parameters(MLPModel.__init__)
    assert set(rsl["critic"]) - {"class_name"} <= _parameters(MLPModel.__init__)
    distribution = rsl["actor"]["distribution_cfg"]
    assert distribution["class_name"] == "GaussianDistribution"
    assert set(distribution) - {"class_name"} <= _parameters(GaussianDistribution.__init__)
    assert rsl["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}
    assert rsl["num_steps_per_env"] == 24 and rsl["multi_gpu"] is None


class _ObsOnlyEnv:
    num_envs, num_actions = 4096, 8


def test_rsl_rl_builds_the_paper_networks_and_ppo():
    cfg = load_config(CONFIG_DIR / "paper.toml")
    obs = TensorDict({"policy": torch.zeros(4096, 53), "critic": torch.zeros(4096, 53)}, batch_size=[4096])
    alg = PPO.construct_algorithm(obs, _ObsOnlyEnv(), rsl_rl_train_cfg(cfg), "cpu")
    linear = [m.out_features for m in alg.actor.mlp if isinstance(m, torch.nn.Linear)]
    assert linear == [512, 256, 128, 8] and isinstance(alg.actor.mlp[1], torch.nn.ELU)
    assert [m.out_features for m in alg.critic.mlp if isinstance(m, torch.nn.Linear)] == [512, 256, 128, 1]
    assert alg.storage.num_transitions_per_env * alg.storage.num_envs == 98304
    assert (alg.num_mini_batches, alg.num_learning_epochs, alg.clip_param, alg.entropy_coef) == (4, 5, 0.2, 0.01)
    assert (alg.gamma, alg.lam, alg.desired_kl, alg.schedule) == (0.99, 0.95, 0.01, "adaptive")
    assert alg.optimizer.param_groups[0]["lr"] == 1e-3 and alg.actor.obs_normalization
