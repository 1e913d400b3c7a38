"""The optional phase coupling in the env (``[env.cpg] phase_coupling``, ``coupling_gait``): the legs of random
initial phases settle into the gait in both topology groups through the captured graph, the paper's default keeps
its uncoupled launch, and bad values name their field."""

import math

import numpy as np
import pytest
import torch

from manyquad.control import numpy_control as nc
from manyquad.envs import CpgConfig, EnvConfig, ManyQuadrupedEnv
from manyquad.policy.config import ConfigError, config_from_dict

ROBOTS = {"a1": 2, "dog1": 1}
"""Both topology groups (12 and 16 joints)."""


@pytest.mark.parametrize("bad", [-0.5, math.nan, math.inf, True])
def test_a_bad_coupling_weight_is_an_error_naming_the_field(bad):
    with pytest.raises(ValueError, match=r"CpgConfig\.phase_coupling must be finite and >= 0 rad/s"):
        CpgConfig(phase_coupling=bad)


def test_an_unknown_gait_is_an_error_naming_the_known_ones():
    with pytest.raises(ValueError, match=r"CpgConfig\.coupling_gait must be one of trot, pace, bound, pronk, walk"):
        CpgConfig(phase_coupling=1.0, coupling_gait="gallop")
    data = {"env": {"robots": {"a1": 1}, "cpg": {"coupling_gait": 3}}, "runner": {"max_iterations": 1}}
    with pytest.raises(ConfigError, match=r"my\.toml: \[env\.cpg\]\.coupling_gait: must be of type str"):
        config_from_dict(data, source="my.toml")


def test_the_coupling_round_trips_through_the_metadata_and_a_bad_gait_names_its_source():
    cpg = CpgConfig(phase_coupling=2.5, coupling_gait="pace")
    assert cpg.to_metadata() == {"manyquad.cpg.phase_coupling": "2.5", "manyquad.cpg.coupling_gait": "pace"}
    assert CpgConfig.from_metadata(cpg.to_metadata()) == cpg
    with pytest.raises(ValueError, match=r"p\.onnx: CpgConfig\.coupling_gait must be one of"):
        CpgConfig.from_metadata({"manyquad.cpg.coupling_gait": "amble"}, source="p.onnx")


def _gait_error(theta: np.ndarray, gait: str) -> np.ndarray:
    """Largest distance of the legs' phases from ``gait`` (relative to leg FL) per env [rad]."""
    psi = nc.gait_phase_offsets(gait)
    rel = (theta - theta[:, :1]) - (psi - psi[0])
    return np.abs(np.angle(np.exp(1j * rel))).max(axis=1)


def _phases(env: ManyQuadrupedEnv) -> np.ndarray:
    obs = env.get_observations()["policy"]
    cos, sin = (obs[:, env.obs_layout_slice(b)] for b in ("cpg_cos_theta", "cpg_sin_theta"))
    return torch.atan2(sin, cos).numpy().astype(np.float64)


@pytest.mark.parametrize("gait", ["trot", "pace"])
def test_random_initial_phases_settle_into_the_gait_in_both_groups(gait):
    """One frequency command for every leg (2.5 Hz), the env's random initial phases: with ``w = 4 rad/s`` a small
    error decays as exp(-16 t), so after 1 s every env is within 0.02 rad of the gait; without coupling the
    random phase differences stay as they started."""
    action = torch.zeros(sum(ROBOTS.values()), 8)  # f in the middle of its range (2.5 Hz) ...
    action[:, :4] = -1.0  # ... and the shortest stride (mu = MU_MIN): stepping almost in place, no falls
    settled = {}
    for weight in (4.0, 0.0):
        cpg = CpgConfig(phase_coupling=weight, coupling_gait=gait)
        env = ManyQuadrupedEnv(EnvConfig(robots=dict(ROBOTS), seed=3, episode_length_s=5.0, cpg=cpg))
        start = _gait_error(_phases(env), gait)
        assert start.max() > 0.3  # random phases: far from the gait at the start
        for _ in range(100):
            _, _, dones, _ = env.step(action)
            assert not dones.any()  # no reset re-draws the phases within the 1 s
        settled[weight] = (start, _gait_error(_phases(env), gait))
    start, coupled = settled[4.0]
    assert coupled.max() < 0.02, f"{gait}: still {coupled.max():.3g} rad from the gait after 1 s (start {start})"
    start, uncoupled = settled[0.0]
    np.testing.assert_allclose(uncoupled, start, atol=1e-3)


def test_the_paper_s_default_launches_the_uncoupled_oscillators():
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 1}, seed=5))
    assert env._runtimes[0].controller.phase_coupling == 0.0
    data = {"env": {"robots": {"a1": 1}, "cpg": {"phase_coupling": 3}}, "runner": {"max_iterations": 1}}
    assert config_from_dict(data, source="my.toml").env.cpg == CpgConfig(phase_coupling=3.0)
