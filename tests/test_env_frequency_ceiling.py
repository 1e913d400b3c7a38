"""A per-robot top of the frequency command's range (``[env] frequency_max_hz``; the paper's is 5 Hz for
every robot): the env maps each robot's action onto its own range in both topology groups, and a config names a bad
ceiling (the deployment side: tests/evaluation/test_frequency_ceiling_deploy.py)."""

import math

import numpy as np
import pytest
import torch

from manyquad.envs import CpgConfig, EnvConfig, ManyQuadrupedEnv
from manyquad.policy.config import ConfigError, config_from_dict

F_MAX_HZ = 5.0


def test_each_robot_maps_its_action_onto_its_own_range_in_both_groups():
    """A1 (12 joints) at 7.5 Hz, Dog1 (16 joints) at 3 Hz, Go1 at the paper's 5 Hz; the first step and a replay."""
    ceilings = {"a1": 7.5, "dog1": 3.0}
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 2, "go1": 1, "dog1": 1}, seed=3, frequency_max_hz=ceilings))
    action = torch.zeros(env.num_envs, env.num_actions)
    action[:, 4:8] = torch.tensor([-1.0, 1.0, 0.0, 4.0])
    f_max = np.array([ceilings.get(env.robot_names[r], F_MAX_HZ) for r in env.env_robot.tolist()])
    want = np.stack([np.zeros_like(f_max), f_max, f_max / 2.0, f_max], axis=1)
    for _ in range(2):
        env.step(action)
        np.testing.assert_allclose(env.metrics()["cpg_frequency"].numpy(), want, rtol=0.0, atol=1e-5)


@pytest.mark.parametrize("bad", [0.0, -1.0, 20.5, math.nan, math.inf, True, "7"])
def test_a_bad_ceiling_is_an_error_naming_the_field_and_robot(bad):
    with pytest.raises(ValueError, match=r"EnvConfig\.frequency_max_hz\['a1'\] must be a number in \(0\.0, 20\.0\]"):
        EnvConfig(robots={"a1": 1}, frequency_max_hz={"a1": bad})


def test_a_ceiling_must_lie_above_the_frequency_floor():
    with pytest.raises(ValueError, match=r"frequency_max_hz\['a1'\] must be a number in \(2\.0, 20\.0\]"):
        EnvConfig(robots={"a1": 1}, cpg=CpgConfig(frequency_min_hz=2.0), frequency_max_hz={"a1": 2.0})
    assert EnvConfig(robots={"a1": 1}, cpg=CpgConfig(frequency_min_hz=2.0), frequency_max_hz={"a1": 2.5})


def test_a_misspelt_robot_is_refused_and_a_config_file_names_its_key():
    with pytest.raises(ValueError, match=r"EnvConfig\.frequency_max_hz: .*spotmicro"):
        EnvConfig(robots={"a1": 1}, frequency_max_hz={"spotmicro": 7.0})
    data = {"env": {"robots": {"a1": 1}, "frequency_max_hz": {"a1": -3.0}}, "runner": {"max_iterations": 1}}
    with pytest.raises(ConfigError, match=r"my\.toml: .*frequency_max_hz"):
        config_from_dict(data, source="my.toml")
    data["env"]["frequency_max_hz"] = {"spot_micro": 7.0}  # need not be in the mix: a config of 16 played on one
    assert config_from_dict(data, source="my.toml").env.frequency_max_hz == {"spot_micro": 7.0}
