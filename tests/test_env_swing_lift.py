"""The swing lift that follows the frequency (``[env.cpg] swing_lift_full_hz``): a leg stopped under a
zero command stands on its foot instead of holding it in the air; walking above the full frequency is unchanged;
the config errors and the ONNX metadata."""

import math

import numpy as np
import pytest
import torch

from manyquad.envs import CommandConfig, CpgConfig, EnvConfig, ManyQuadrupedEnv

F_MIN_HZ = 1.0


@pytest.mark.parametrize("bad", [-0.5, 5.5, math.nan, math.inf, True])
def test_a_bad_full_frequency_is_an_error_naming_the_field(bad):
    with pytest.raises(ValueError, match=r"CpgConfig\.swing_lift_full_hz must lie in \[0, 5\.0\] Hz"):
        CpgConfig(swing_lift_full_hz=bad)


def test_the_lift_needs_steering_and_round_trips_through_the_metadata():
    cpg = CpgConfig(frequency_min_hz=F_MIN_HZ, stand_on_zero_command=True, swing_lift_full_hz=1.0)
    with pytest.raises(ValueError, match=r"EnvConfig\.cpg\.swing_lift_full_hz scales steering's pattern formation"):
        EnvConfig(robots={"a1": 1}, commands=CommandConfig(enabled=True), cpg=cpg)
    assert cpg.to_metadata()["manyquad.cpg.swing_lift_full_hz"] == "1.0"
    assert CpgConfig.from_metadata(cpg.to_metadata()) == cpg


def test_a_stopped_leg_under_a_zero_command_stands_on_its_foot_in_both_groups():
    """Zero-command envs commanding 0 Hz hold every foot target at -h through the first step and a graph replay;
    envs walking at the floor (= the full frequency) keep the paper's lift, as with the lift off."""
    robots = {"a1": 2, "dog1": 2}

    def feet(lift_hz: float) -> tuple[ManyQuadrupedEnv, list[np.ndarray], list[np.ndarray]]:
        cpg = CpgConfig(frequency_min_hz=F_MIN_HZ, stand_on_zero_command=True, swing_lift_full_hz=lift_hz)
        cfg = EnvConfig(robots=robots, seed=3, steering=True, commands=CommandConfig(enabled=True), cpg=cpg)
        env = ManyQuadrupedEnv(cfg)
        env.set_command(torch.tensor([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]]).repeat(env.num_envs // 2, 1))
        action = torch.zeros(env.num_envs, env.num_actions)
        action[:, 4:8] = -1.0  # the bottom of the range: 0 Hz under the zero command, the floor under the other
        targets, heights = [], []
        for _ in range(2):  # the first step and a replay of the captured graph
            env.step(action)
            targets.append(np.concatenate([rt.controller.foot_pos_h.numpy()[..., 2] for rt in env._runtimes]))
            heights.append(np.concatenate([rt.controller.height.numpy() for rt in env._runtimes]))
        return env, targets, heights

    env, lifted, heights = feet(F_MIN_HZ)
    _, paper, _ = feet(0.0)
    standing = np.tile([True, False], env.num_envs // 2)
    for z, z_off, h in zip(lifted, paper, heights, strict=True):
        np.testing.assert_allclose(z[standing], np.repeat(-h[standing, None], 4, axis=1), atol=1e-6, rtol=0.0)
        assert (z_off[standing] > -h[standing, None] + 1e-3).any(), "without the lift some stopped foot is in the air"
        np.testing.assert_array_equal(z[~standing], z_off[~standing])  # at the full frequency: the same targets
    assert env.captured
