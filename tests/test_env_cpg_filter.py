"""The CPG filters in the env (``[env.cpg] frequency_tau_s``, ``amplitude_tau_s``) and the frequency floor
(``frequency_min_hz``): what the oscillators run at and the observation shows, the change per control step,
the reset, and the config errors."""

import math

import numpy as np
import pytest
import torch

from manyquad.envs import CommandConfig, CpgConfig, EnvConfig, ManyQuadrupedEnv, ResetConfig
from manyquad.policy.config import ConfigError, config_from_dict

ROBOTS = {"a1": 2, "dog1": 1}
"""Both topology groups (12 and 16 joints)."""
TAU = 0.2
F_MAX_HZ = 5.0


@pytest.mark.parametrize("field", ["frequency_tau_s", "amplitude_tau_s"])
@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf, True])
def test_a_bad_time_constant_is_an_error_naming_the_field(field, bad):
    with pytest.raises(ValueError, match=rf"CpgConfig\.{field} must be finite and >= 0"):
        CpgConfig(**{field: bad})


@pytest.mark.parametrize("bad", [-0.5, 5.0, 7.0, math.nan, math.inf, True])
def test_a_frequency_floor_outside_the_command_range_is_an_error_naming_the_field(bad):
    with pytest.raises(ValueError, match=r"CpgConfig\.frequency_min_hz must lie in \[0\.0, 5\.0\) Hz"):
        CpgConfig(frequency_min_hz=bad)


def test_the_cpg_metadata_round_trips_and_a_bad_value_names_its_key():
    cpg = CpgConfig(frequency_tau_s=0.2, frequency_min_hz=1.25)
    assert CpgConfig().to_metadata() == {}  # the paper's CPG records nothing
    assert set(cpg.to_metadata()) == {"manyquad.cpg.frequency_tau_s", "manyquad.cpg.frequency_min_hz"}
    assert CpgConfig.from_metadata({**cpg.to_metadata(), "other": "x"}) == cpg
    with pytest.raises(ValueError, match=r"policy\.onnx: manyquad\.cpg\.frequency_min_hz must be a number, got 'fast'"):
        CpgConfig.from_metadata({"manyquad.cpg.frequency_min_hz": "fast"}, source="policy.onnx")
    with pytest.raises(ValueError, match=r"frequency_min_hz must lie in"):
        CpgConfig.from_metadata({"manyquad.cpg.frequency_min_hz": "9"})


@pytest.mark.parametrize("f_min", [1.0, 2.5])
def test_the_frequency_floor_maps_the_action_onto_its_range_in_both_groups(f_min):
    """-1 (and below) gives the floor, +1 (and above) 5 Hz, 0 the middle; both topology groups."""
    env = ManyQuadrupedEnv(EnvConfig(robots=dict(ROBOTS), seed=5, cpg=CpgConfig(frequency_min_hz=f_min)))
    action = torch.zeros(env.num_envs, env.num_actions)
    action[:, 4:8] = torch.tensor([-1.0, 1.0, 0.0, -3.0])
    for _ in range(2):  # the first step and a replay of the captured graph
        env.step(action)
        want = [[f_min, F_MAX_HZ, (f_min + F_MAX_HZ) / 2.0, f_min]] * env.num_envs
        np.testing.assert_allclose(env.metrics()["cpg_frequency"].numpy(), want, rtol=0.0, atol=1e-5)


@pytest.mark.parametrize(("value", "message"), [(-1.0, "must be finite and >= 0"), ("0.2", "must be of type float")])
def test_a_bad_time_constant_in_a_config_file_names_the_section_and_key(value, message):
    data = {"env": {"robots": {"a1": 1}, "cpg": {"frequency_tau_s": value}}, "runner": {"max_iterations": 1}}
    with pytest.raises(ConfigError, match=rf"my\.toml: \[env\.cpg\].*frequency_tau_s.*{message}"):
        config_from_dict(data, source="my.toml")
    data["env"]["cpg"] = {"frequency_tau_s": 0.25}
    assert config_from_dict(data, source="my.toml").env.cpg.frequency_tau_s == 0.25


def test_the_oscillators_run_at_the_filtered_frequency_and_a_reset_starts_it_at_rest():
    """Bang-bang actions beyond the clip (what trained policies give) against a float64 reference of the filter:
    the frequency the env reports and observes, its change per step (at most ``gain * 5 Hz``), the phase advance it
    drives, and the reset to 0 Hz of the worlds that fall or time out."""
    reset = ResetConfig(spread_time_outs=True)  # time-outs at different steps, so that resets cut into the series
    cfg = EnvConfig(robots=dict(ROBOTS), seed=5, episode_length_s=0.4, reset=reset, cpg=CpgConfig(frequency_tau_s=TAU))
    env = ManyQuadrupedEnv(cfg)
    assert env.captured is False
    gain = 1.0 - math.exp(-cfg.control_dt / TAU)
    omega_block, cos_block, sin_block = (
        env.obs_layout_slice(b) for b in ("cpg_omega", "cpg_cos_theta", "cpg_sin_theta")
    )
    obs = env.get_observations()["policy"]
    assert (obs[:, omega_block] == 0.0).all()  # the start is a reset: the oscillators at rest
    f_ref = np.zeros((env.num_envs, 4))
    gen = torch.Generator().manual_seed(1)
    resets = 0
    for _ in range(100):
        theta = torch.atan2(obs[:, sin_block], obs[:, cos_block]).numpy().astype(np.float64)
        action = 3.0 * torch.sign(torch.rand(env.num_envs, env.num_actions, generator=gen) - 0.5)
        obs_dict, _, dones, _ = env.step(action)
        obs = obs_dict["policy"]
        f_cmd = F_MAX_HZ * (np.clip(action[:, 4:8].numpy(), -1.0, 1.0) + 1.0) / 2.0
        f_prev, f_ref = f_ref, f_ref + gain * (f_cmd - f_ref)
        done = dones.numpy().astype(bool)
        f_env = env.metrics()["cpg_frequency"].numpy().astype(np.float64)
        f_obs = F_MAX_HZ * obs[:, omega_block].numpy().astype(np.float64)
        # The worlds that go on: the filter's step, bounded by what it allows; the oscillators advanced by it.
        np.testing.assert_allclose(f_env[~done], f_ref[~done], rtol=0.0, atol=1e-4)
        assert (np.abs(f_env - f_prev)[~done] <= gain * F_MAX_HZ + 1e-5).all()
        theta_new = torch.atan2(obs[:, sin_block], obs[:, cos_block]).numpy().astype(np.float64)
        advance = np.mod(theta_new - theta, 2.0 * math.pi)
        np.testing.assert_allclose(advance[~done], 2.0 * math.pi * f_ref[~done] * cfg.control_dt, atol=2e-4)
        # The reset worlds: at rest, 0 Hz, as the previous action (-1) they observe says.
        assert (f_env[done] == 0.0).all() and (f_obs[done] == 0.0).all()
        np.testing.assert_allclose(f_obs, f_env, rtol=0.0, atol=2e-6)
        f_ref[done] = 0.0
        resets += int(done.sum())
    assert env.captured and resets >= env.num_envs  # replayed as a graph; every env was reset at least once
    # Bang-bang commands in, a frequency that changed by at most gain * 5 Hz = 0.24 Hz per step out.
    assert gain * F_MAX_HZ < 0.25


def test_without_the_filter_the_controller_launches_what_it_did():
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 1}, seed=5))
    controller = env._runtimes[0].controller
    assert controller.omega_cmd is None and controller.frequency_gain == 1.0
    assert controller.mu_cmd is None and controller.amplitude_gain == 1.0
    env.step(torch.tensor([[0.0] * 4 + [1.0, -1.0, 0.5, 3.0]]))
    np.testing.assert_allclose(env.metrics()["cpg_frequency"].numpy(), [[5.0, 0.0, 3.75, 5.0]], rtol=0.0, atol=1e-6)


def test_the_amplitude_filter_steps_mu_towards_its_command_and_a_reset_starts_it_at_mu_min():
    """Bang-bang amplitude actions against a float64 reference of the filter on mu (what r converges to), with the
    frequency filter off: mu per step, its bound (``gain * (MU_MAX - MU_MIN)``), and ``MU_MIN`` after a reset."""
    tau, mu_min, mu_max = 0.1, 0.5, 4.0
    reset = ResetConfig(spread_time_outs=True)
    cfg = EnvConfig(robots=dict(ROBOTS), seed=6, episode_length_s=0.4, reset=reset, cpg=CpgConfig(amplitude_tau_s=tau))
    env = ManyQuadrupedEnv(cfg)
    gain = 1.0 - math.exp(-cfg.control_dt / tau)
    mu_ref = np.full((env.num_envs, 4), mu_min)
    np.testing.assert_array_equal(env.metrics()["cpg_amplitude_command"].numpy(), mu_ref)
    gen = torch.Generator().manual_seed(2)
    resets = 0
    for _ in range(80):
        action = 3.0 * torch.sign(torch.rand(env.num_envs, env.num_actions, generator=gen) - 0.5)
        _, _, dones, _ = env.step(action)
        mu_cmd = mu_min + (mu_max - mu_min) * (np.clip(action[:, 0:4].numpy(), -1.0, 1.0) + 1.0) / 2.0
        mu_prev, mu_ref = mu_ref, mu_ref + gain * (mu_cmd - mu_ref)
        done = dones.numpy().astype(bool)
        metrics = env.metrics()
        mu_env = metrics["cpg_amplitude_command"].numpy().astype(np.float64)
        np.testing.assert_allclose(mu_env[~done], mu_ref[~done], rtol=0.0, atol=1e-4)
        assert (np.abs(mu_env - mu_prev)[~done] <= gain * (mu_max - mu_min) + 1e-5).all()
        assert (mu_env[done] == mu_min).all()
        mu_ref[done] = mu_min
        resets += int(done.sum())
        # The frequency filter is off: the oscillators run at the command itself.
        f_cmd = F_MAX_HZ * (np.clip(action[:, 4:8].numpy(), -1.0, 1.0) + 1.0) / 2.0
        np.testing.assert_allclose(metrics["cpg_frequency"].numpy()[~done], f_cmd[~done], atol=1e-5)
    assert env.captured and resets >= env.num_envs


@pytest.mark.parametrize("bad", [1, "yes", None])
def test_stand_on_zero_command_is_a_flag(bad):
    with pytest.raises(ValueError, match=r"CpgConfig\.stand_on_zero_command must be true or false"):
        CpgConfig(frequency_min_hz=1.0, stand_on_zero_command=bad)


def test_stand_on_zero_command_needs_a_floor_and_commands():
    with pytest.raises(ValueError, match=r"stand_on_zero_command lifts the frequency floor.*frequency_min_hz > 0"):
        CpgConfig(stand_on_zero_command=True)
    with pytest.raises(ValueError, match=r"EnvConfig\.cpg\.stand_on_zero_command .*set commands\.enabled"):
        EnvConfig(robots={"a1": 1}, cpg=CpgConfig(frequency_min_hz=1.0, stand_on_zero_command=True))


def test_the_stand_flag_round_trips_through_the_metadata_and_a_bad_flag_names_its_key():
    cpg = CpgConfig(frequency_min_hz=1.0, stand_on_zero_command=True)
    assert cpg.to_metadata()["manyquad.cpg.stand_on_zero_command"] == "1.0"
    assert CpgConfig.from_metadata(cpg.to_metadata()) == cpg
    with pytest.raises(ValueError, match=r"p\.onnx: manyquad\.cpg\.stand_on_zero_command must be 1\.0 or 0\.0"):
        CpgConfig.from_metadata({**cpg.to_metadata(), "manyquad.cpg.stand_on_zero_command": "0.5"}, source="p.onnx")


def test_a_zero_command_lifts_the_floor_only_for_its_own_envs_in_both_groups():
    """Under ``stand_on_zero_command`` the bottom of the action's range is 0 Hz for an env commanded (0, 0, 0) and
    the floor for every other; through the first step and a replay of the captured graph, both topology groups."""
    f_min = 1.5
    robots = {"a1": 2, "dog1": 2}
    cfg = EnvConfig(
        robots=robots,
        seed=5,
        commands=CommandConfig(enabled=True),
        cpg=CpgConfig(frequency_min_hz=f_min, stand_on_zero_command=True),
    )
    env = ManyQuadrupedEnv(cfg)
    command = torch.tensor([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]]).repeat(env.num_envs // 2, 1)  # each group: both
    env.set_command(command)
    action = torch.zeros(env.num_envs, env.num_actions)
    action[:, 4:8] = torch.tensor([-1.0, 1.0, 0.0, -3.0])
    standing = (command == 0.0).all(dim=1).numpy()
    f_lo = np.where(standing, 0.0, f_min)[:, None]
    want = np.concatenate([f_lo, np.full_like(f_lo, F_MAX_HZ), (f_lo + F_MAX_HZ) / 2.0, f_lo], axis=1)
    for _ in range(2):
        env.step(action)
        np.testing.assert_allclose(env.metrics()["cpg_frequency"].numpy(), want, rtol=0.0, atol=1e-5)
