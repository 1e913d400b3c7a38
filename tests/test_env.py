"""The multi-robot env: shapes, standing observation, rewards against numpy, resets, NaN guard, determinism."""

import math

import numpy as np
import pytest
import torch
import warp as wp

from manyquad.control.config import CpgConfig
from manyquad.control.numpy_control import gait_phase_offsets
from manyquad.envs import EnvConfig, ManyQuadrupedEnv, ResetConfig, RewardConfig
from manyquad.envs.rewards import TERM_NAMES
from manyquad.kernels import env_step as k

MIX = {"a1": 2, "little_dog": 1, "hyq": 1, "dog1": 1}


@pytest.fixture(scope="module")
def env():
    return ManyQuadrupedEnv(EnvConfig(robots=dict(MIX), seed=3))


def _random_actions(env, gen):
    return torch.rand(env.num_envs, env.num_actions, generator=gen) * 2.0 - 1.0


def test_observation_layout_is_documented_once():
    assert sum(size for _, size in k.OBS_LAYOUT) == k.OBS_DIM


def test_step_returns_the_vecenv_contract(env):
    gen = torch.Generator().manual_seed(0)
    obs, rew, dones, extras = env.step(_random_actions(env, gen))
    n = env.num_envs
    assert n == sum(MIX.values()) and env.num_actions == 8
    assert set(obs.keys()) == {"policy", "critic"}
    assert obs["policy"].shape == (n, k.OBS_DIM) and obs["policy"].dtype == torch.float32
    assert rew.shape == (n,) and rew.dtype == torch.float32
    assert dones.shape == (n,) and extras["time_outs"].shape == (n,) and extras["time_outs"].dtype == torch.bool
    assert env.episode_length_buf.shape == (n,)
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    log = extras["log"]
    for robot in MIX:
        for stat in ("forward_velocity", "episode_length", "fall_rate", "reward_forward", "reward_energy"):
            assert torch.isfinite(log[f"/robot/{robot}/{stat}"])
    # The groups: 12-joint robots first, interleaved; the 16-joint robot in its own group.
    assert [g.joint_count for g in env.groups] == [12, 16]
    assert env.robot_names[env.env_robot[-1]] == "dog1"


def test_standing_still_observation():
    reset = ResetConfig(yaw_range=0.0, joint_noise=0.0, random_phase=False)
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 1, "anymal_c": 1, "dog2": 1}, reset=reset))
    hold = torch.full((env.num_envs, 8), -1.0)  # mu = 0.5 -> no stride; f = 0 -> phase 0: all feet on the ground
    for _ in range(100):
        obs, _, dones, _ = env.step(hold)
        assert not dones.any()
    layout = dict(zip([n for n, _ in k.OBS_LAYOUT], np.cumsum([0] + [s for _, s in k.OBS_LAYOUT]), strict=False))
    o = obs["policy"]
    g0 = layout["projected_gravity_b"]
    torch.testing.assert_close(o[:, g0 : g0 + 3], torch.tensor([[0.0, 0.0, -1.0]]).expand(3, 3), atol=0.03, rtol=0)
    v0 = layout["root_lin_vel_b"]
    assert o[:, v0 : v0 + 3].abs().max() < 0.05
    c0 = layout["foot_contact"]
    assert (o[:, c0 : c0 + 4] == 1.0).all()


def _rpy(q):
    x, y, z, w = q
    return np.array(
        [
            math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
        ]
    )


def test_reward_terms_match_numpy(env):
    assert env.cfg.reward.only_positive_total  # the default: the total is clipped at 0
    _check_rewards_against_numpy(env)


def test_unclipped_reward_total_matches_numpy():
    env = ManyQuadrupedEnv(
        EnvConfig(robots={"a1": 2, "hyq": 1}, seed=4, reward=RewardConfig(only_positive_total=False))
    )
    _check_rewards_against_numpy(env)


def test_action_terms_match_numpy():
    """The action terms (not the paper's): outputs beyond [-1, 1], the change of the applied action and the spread of
    the legs' frequency actions; and the penalty on progress beyond v_max (at a v_max that random actions pass)."""
    reward = RewardConfig(
        action_bound_weight=0.02, action_rate_weight=0.005, frequency_spread_weight=0.03, overspeed_weight=8.0
    )
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 2, "hyq": 1}, seed=5, reward=reward, v_max=0.02))
    _check_rewards_against_numpy(env, action_scale=3.0)


def _check_rewards_against_numpy(env, action_scale: float = 1.0):
    gen = torch.Generator().manual_seed(1)
    for _ in range(5):
        env.step(_random_actions(env, gen) * action_scale)
    before = []
    for rt in env._runtimes:
        g = rt.group
        q = g.state_0.joint_q.numpy().reshape(g.world_count, -1).astype(np.float64)
        qd = g.state_0.joint_qd.numpy().reshape(g.world_count, -1).astype(np.float64)
        before.append((q, qd, rt.rpy_at_reset.numpy().astype(np.float64)))
    observed = env.get_observations()["policy"].numpy().astype(np.float64)
    a0 = sum(size for _, size in k.OBS_LAYOUT[: [name for name, _ in k.OBS_LAYOUT].index("previous_action")])
    previous = observed[:, a0 : a0 + 8]  # the rate term's a_prev: the action the policy observed
    raw = _random_actions(env, gen) * action_scale
    _, rew, dones, _ = env.step(raw)
    raw = raw.numpy().astype(np.float64)
    excess = np.clip(np.abs(raw) - 1.0, 0.0, 100.0)
    bound = -env.cfg.reward.action_bound_weight * np.sum(excess**2, axis=1)
    rate = -env.cfg.reward.action_rate_weight * np.sum((np.clip(raw, -1.0, 1.0) - previous) ** 2, axis=1)
    frequency = np.clip(raw, -1.0, 1.0)[:, 4:8]
    spread = -env.cfg.reward.frequency_spread_weight * np.sum((frequency - frequency.mean(1, keepdims=True)) ** 2, 1)
    spread_column = TERM_NAMES.index("frequency_spread")
    overspeed_column = TERM_NAMES.index("overspeed")
    cfg = env.cfg
    overspeeding = 0
    terms = env._reward_terms_t.numpy()
    for rt, (q0, qd0, rpy0) in zip(env._runtimes, before, strict=True):
        g = rt.group
        q1 = g.state_0.joint_q.numpy().reshape(g.world_count, -1).astype(np.float64)
        qd1 = g.state_0.joint_qd.numpy().reshape(g.world_count, -1).astype(np.float64)
        tau = g.control.joint_f.numpy().reshape(g.world_count, -1).astype(np.float64)
        dofs = g.qd_index.numpy()
        for w in range(g.world_count):
            row = rt.rows.start + w
            if dones[row]:
                continue  # a reset world's state is its new episode's
            progress, cap = q1[w, 0] - q0[w, 0], cfg.v_max * cfg.control_dt
            forward = cfg.reward.forward_weight * min(progress, cap)
            overspeed = -cfg.reward.overspeed_weight * max(progress - cap, 0.0)
            overspeeding += overspeed < 0.0
            d = _rpy(q1[w, 3:7] / np.linalg.norm(q1[w, 3:7])) - rpy0[w]
            d[2] = math.atan2(math.sin(d[2]), math.cos(d[2]))
            orientation = -cfg.reward.orientation_weight * np.linalg.norm(d)
            power = np.sum(tau[w, dofs[w]] * (qd1[w, dofs[w]] - qd0[w, dofs[w]]))
            energy = -cfg.reward.energy_weight * abs(power)
            expected = [forward, orientation, energy, bound[row], rate[row]]
            np.testing.assert_allclose(terms[row, :5], expected, rtol=1e-4, atol=1e-6)
            assert terms[row, spread_column] == pytest.approx(spread[row], rel=1e-4, abs=1e-6)
            assert terms[row, overspeed_column] == pytest.approx(overspeed, rel=1e-4, abs=1e-6)
            others = [c for c in range(5, len(TERM_NAMES)) if c not in (spread_column, overspeed_column)]
            assert (terms[row, others] == 0.0).all()  # the commanded policy's terms are off
            total = forward + orientation + energy + bound[row] + rate[row] + spread[row] + overspeed
            if cfg.reward.only_positive_total:
                total = max(total, 0.0)
            assert rew[row].item() == pytest.approx(total, rel=1e-4, abs=1e-6)
    assert overspeeding > 0 or cfg.reward.overspeed_weight == 0.0  # the term was exercised where it is on


def test_reset_touches_only_done_envs(env):
    gen = torch.Generator().manual_seed(2)
    env.step(_random_actions(env, gen))
    g = env.groups[0]
    q = wp.to_torch(g.state_0.joint_q).view(g.world_count, -1)
    lengths = env.episode_length_buf.clone()
    victim = 1
    q[victim, 2] = 0.02  # the base on the floor: a fall
    others_before = q.clone()
    _, _, dones, extras = env.step(torch.zeros(env.num_envs, 8))
    assert dones[victim] == 1 and not extras["time_outs"][victim]
    assert env.episode_length_buf[victim] == 0
    assert env._done_reason.numpy()[victim] in (k.DONE_LOW, k.DONE_BASE_CONTACT)
    survivors = (dones == 0).nonzero().flatten()
    assert len(survivors) >= env.num_envs - 2
    torch.testing.assert_close(env.episode_length_buf[survivors], lengths[survivors] + 1)
    # A survivor moved on from its own state; the victim was put back near its nominal height.
    q_after = wp.to_torch(g.state_0.joint_q).view(g.world_count, -1)
    nominal_z = g.assets[g.world_robot_np[victim]].params.nominal_base_z
    assert abs(q_after[victim, 2].item() - (nominal_z + env.cfg.reset.drop_height)) < 1e-5
    assert q_after[victim, 0].item() == 0.0 and others_before[victim, 2].item() == pytest.approx(0.02)


def _reset_state(reset: ResetConfig, gait: str = "trot") -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """Phases, joint positions (per group: 12- and 16-joint robots) and time-out lengths of every world right after
    construction (its first reset)."""
    env = ManyQuadrupedEnv(EnvConfig(robots=dict(MIX), seed=7, reset=reset, cpg=CpgConfig(coupling_gait=gait)))
    theta = np.concatenate([rt.controller.theta.numpy() for rt in env._runtimes]).astype(np.float64)
    q = [rt.group.state_0.joint_q.numpy() for rt in env._runtimes]
    lengths = np.concatenate([rt.time_out_length.numpy() for rt in env._runtimes])
    return theta, q, lengths


@pytest.mark.parametrize("gait", ["trot", "walk"])
def test_start_in_gait_shifts_the_gait_by_the_first_legs_draw_and_changes_nothing_else(gait):
    spread = dict(spread_time_outs=True)
    theta, q, lengths = _reset_state(ResetConfig(**spread), gait)
    in_gait, q_gait, lengths_gait = _reset_state(ResetConfig(start_in_gait=True, **spread), gait)
    offsets = gait_phase_offsets(gait)
    expected = np.mod(theta[:, :1] + offsets[None, :], 2.0 * np.pi)  # float64 reference
    np.testing.assert_allclose(in_gait, expected, atol=1e-5)
    assert len(np.unique(np.round(theta[:, 0], 4))) == len(theta)  # the common phase is still drawn per env
    for group_q_gait, group_q in zip(q_gait, q, strict=True):
        np.testing.assert_array_equal(group_q_gait, group_q)
    np.testing.assert_array_equal(lengths_gait, lengths)
    fixed, _, _ = _reset_state(ResetConfig(start_in_gait=True, random_phase=False), gait)
    np.testing.assert_allclose(fixed, np.broadcast_to(offsets, fixed.shape), atol=1e-6)


def test_nan_in_one_world_resets_only_that_world(env):
    gen = torch.Generator().manual_seed(4)
    env.step(_random_actions(env, gen))
    g = env.groups[0]
    qd = wp.to_torch(g.state_0.joint_qd).view(g.world_count, -1)
    count = env.nan_resets
    lengths = env.episode_length_buf.clone()
    qd[2, 8] = float("nan")
    obs, rew, dones, _ = env.step(_random_actions(env, gen))
    assert env.nan_resets == count + 1
    assert dones[2] == 1 and env._done_reason.numpy()[2] == k.DONE_NAN
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    assert torch.isfinite(qd).all()
    others = [i for i in range(env.num_envs) if i != 2 and not dones[i]]
    torch.testing.assert_close(env.episode_length_buf[others], lengths[others] + 1)
    for _ in range(3):  # and the physics carries on
        obs, rew, _, _ = env.step(_random_actions(env, gen))
    assert torch.isfinite(obs["policy"]).all() and env.nan_resets == count + 1


def test_same_seed_same_trajectory():
    def rollout():
        env = ManyQuadrupedEnv(EnvConfig(robots={"go1": 2, "dog1": 1}, seed=11))
        gen = torch.Generator().manual_seed(5)
        out = [env.get_observations()["policy"].clone()]
        for _ in range(30):
            obs, *_ = env.step(_random_actions(env, gen))
            out.append(obs["policy"].clone())
        return torch.stack(out)

    first, second = rollout(), rollout()
    assert torch.equal(first, second)
    third = ManyQuadrupedEnv(EnvConfig(robots={"go1": 2, "dog1": 1}, seed=12)).get_observations()["policy"]
    assert not torch.equal(first[0], third)  # the seed does change the resets


def test_heading_observation_is_the_yaw_since_reset_and_changes_nothing_else():
    def rollout(observe_heading: bool):
        env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 2, "dog1": 1}, seed=21, observe_heading=observe_heading))
        gen = torch.Generator().manual_seed(9)
        out = [env.get_observations()["policy"].clone()]
        for _ in range(25):
            obs, *_ = env.step(_random_actions(env, gen))
            out.append(obs["policy"].clone())
        return env, torch.stack(out)

    env, with_heading = rollout(True)
    _, without = rollout(False)
    assert env.obs_dim == k.OBS_DIM + k.HEADING_OBS_DIM and with_heading.shape[-1] == env.obs_dim
    assert torch.equal(with_heading[..., : k.OBS_DIM], without)  # the paper's block is untouched
    np.testing.assert_allclose(with_heading[0, :, k.OBS_DIM :].numpy(), [[1.0, 0.0]] * env.num_envs, atol=1e-6)
    # The last step's block against numpy: the base quaternion's yaw minus the yaw drawn at reset.
    yaw_at_reset = np.concatenate([rt.rpy_at_reset.numpy()[:, 2] for rt in env._runtimes])
    quats = np.concatenate([wp.to_torch(g.state_0.joint_q).view(g.world_count, -1)[:, 3:7].numpy() for g in env.groups])
    x, y, z, w = quats.astype(np.float64).T
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    turned = yaw - yaw_at_reset
    expected = np.stack([np.cos(turned), np.sin(turned)], axis=1)
    np.testing.assert_allclose(with_heading[-1, :, k.OBS_DIM :].numpy(), expected, atol=1e-5)
    assert np.abs(expected[:, 1]).max() > 1e-4  # the robots did turn: the check is not of zeros
    # metrics() (what play reports as the heading change) is the same angle.
    turned_wrapped = np.arctan2(expected[:, 1], expected[:, 0])
    np.testing.assert_allclose(env.metrics()["yaw_since_reset"].numpy(), turned_wrapped, atol=1e-5)
