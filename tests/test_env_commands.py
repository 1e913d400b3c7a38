"""Velocity commands, the tracking terms and steering in the env: what the policy observes, how the
commands are drawn and held, the heading-frame velocities and terms against numpy, and the action layout."""

import dataclasses
import itertools
import math

import numpy as np
import pytest
import torch
import warp as wp

from manyquad.envs import CommandConfig, CpgConfig, EnvConfig, ManyQuadrupedEnv, RewardConfig
from manyquad.envs.rewards import COMMAND_TERMS, TERM_NAMES
from manyquad.kernels.base_motion import MOTION_COLUMN

ROBOTS = {"a1": 2, "dog1": 1}
OMNI_REWARD = RewardConfig(
    forward_weight=0.0,
    orientation_weight=0.0,
    lin_vel_tracking_weight=0.1,
    yaw_rate_tracking_weight=0.05,
    lin_vel_progress_weight=8.0,
    yaw_rate_progress_weight=4.0,
    roll_pitch_weight=0.25,
    lin_vel_z_weight=0.02,
    ang_vel_xy_weight=5e-4,
    action_rate_weight=0.003,
    action_bound_weight=0.002,
    lin_vel_abs_error_weight=4.0,
    yaw_rate_abs_error_weight=2.0,
    only_positive_total=False,
)


def _omni(**commands) -> EnvConfig:
    return EnvConfig(
        robots=dict(ROBOTS),
        seed=13,
        steering=True,
        commands=CommandConfig(enabled=True, **commands),
        reward=OMNI_REWARD,
    )


@pytest.fixture(scope="module")
def env():
    return ManyQuadrupedEnv(_omni(resampling_time_s=0.05))


def _actions(env, gen):
    return torch.rand(env.num_envs, env.num_actions, generator=gen) * 2.0 - 1.0


def test_the_omni_env_observes_its_command_and_acts_with_16_entries(env):
    assert env.num_actions == 16 and env.obs_dim == 53 + 8 + 3
    obs = env.get_observations()["policy"]
    torch.testing.assert_close(obs[:, env.obs_layout_slice("command")], env.commands, rtol=0, atol=0)
    previous = obs[:, env.obs_layout_slice("previous_action")]
    torch.testing.assert_close(previous, torch.tensor([[-1.0] * 8 + [0.0] * 8]).expand(env.num_envs, 16))
    ranges = env.cfg.commands
    c = env.commands
    for k, (lo, hi) in enumerate((ranges.lin_vel_x, ranges.lin_vel_y, ranges.yaw_rate)):
        assert (c[:, k] >= lo).all() and (c[:, k] <= hi).all()


def test_commands_are_redrawn_on_their_timer(env):
    gen = torch.Generator().manual_seed(0)
    seen = [env.commands]
    for _ in range(12):  # resampling every 5 steps
        obs, *_ = env.step(_actions(env, gen))
        seen.append(env.commands)
        torch.testing.assert_close(obs["policy"][:, env.obs_layout_slice("command")], seen[-1], rtol=0, atol=0)
    changes = [int((a != b).any(dim=1).sum()) for a, b in itertools.pairwise(seen)]
    assert sum(changes) >= 2 * env.num_envs  # at steps 5 and 10 (and at any reset)


def test_set_command_holds_through_resets_until_sampling_resumes(env):
    gen = torch.Generator().manual_seed(1)
    wanted = torch.tensor([[0.5, -0.2, 0.3], [0.0, 0.0, 0.0], [-1.0, 0.5, -1.0]])
    env.set_command(wanted)
    torch.testing.assert_close(env.get_observations()["policy"][:, env.obs_layout_slice("command")], wanted)
    g = env.groups[0]
    for step in range(12):
        if step == 3:
            wp.to_torch(g.state_0.joint_q).view(g.world_count, -1)[0, 2] = 0.02  # a fall: env 0 resets
        _, _, dones, _ = env.step(_actions(env, gen))
        if step == 3:
            assert dones[0]
        torch.testing.assert_close(env.commands, wanted, rtol=0, atol=0)
    env.set_command(torch.tensor([0.1, 0.2, 0.3]))  # one command for all
    torch.testing.assert_close(env.commands, torch.tensor([[0.1, 0.2, 0.3]]).expand(3, 3))
    env.resume_command_sampling()
    for _ in range(6):
        env.step(_actions(env, gen))
    assert not torch.equal(env.commands, torch.tensor([[0.1, 0.2, 0.3]]).expand(3, 3))
    with pytest.raises(ValueError, match="shape"):
        env.set_command(torch.zeros(2, 3))


def _yaw(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_heading_frame_velocities_and_the_new_terms_match_numpy(env):
    gen = torch.Generator().manual_seed(2)
    env.resume_command_sampling()
    for _ in range(20):
        env.step(_actions(env, gen))

    def base_q() -> np.ndarray:  # (num_envs, 7): the base's position and quaternion, group after group
        return np.concatenate(
            [
                wp.to_torch(g.state_0.joint_q).view(g.world_count, -1)[:, :7].numpy().astype(np.float64)
                for g in env.groups
            ]
        )

    q0 = base_q()
    command = env.commands.numpy().astype(np.float64)
    _, rew, dones, _ = env.step(_actions(env, gen))
    q1 = base_q()
    live = ~dones.bool().numpy()
    assert live.any()
    yaw0, yaw1 = _yaw(q0[:, 3:7] / np.linalg.norm(q0[:, 3:7], axis=1, keepdims=True)), _yaw(q1[:, 3:7])
    turned = np.arctan2(np.sin(yaw1 - yaw0), np.cos(yaw1 - yaw0))
    heading = yaw0 + 0.5 * turned
    d = q1[:, :2] - q0[:, :2]
    dt = env.cfg.control_dt
    v_h = (
        np.stack(
            [
                np.cos(heading) * d[:, 0] + np.sin(heading) * d[:, 1],
                -np.sin(heading) * d[:, 0] + np.cos(heading) * d[:, 1],
            ],
            axis=1,
        )
        / dt
    )
    np.testing.assert_allclose(env.base_lin_vel_h.numpy()[live], v_h[live], rtol=1e-3, atol=2e-3)
    np.testing.assert_allclose(env.base_yaw_rate.numpy()[live], turned[live] / dt, rtol=1e-3, atol=2e-3)
    terms = env._reward_terms_t.numpy()
    r = env.cfg.reward
    lin = r.lin_vel_tracking_weight * np.exp(-np.sum((v_h - command[:, :2]) ** 2, axis=1) / r.lin_vel_sigma)
    yaw = r.yaw_rate_tracking_weight * np.exp(-((turned / dt - command[:, 2]) ** 2) / r.yaw_rate_sigma)
    np.testing.assert_allclose(terms[live, TERM_NAMES.index("lin_vel_tracking")], lin[live], rtol=1e-3, atol=1e-5)
    np.testing.assert_allclose(terms[live, TERM_NAMES.index("yaw_rate_tracking")], yaw[live], rtol=1e-3, atol=1e-5)
    speed = np.linalg.norm(command[:, :2], axis=1)
    along = np.where(speed > 0, np.minimum(np.sum(v_h * command[:, :2], axis=1) / np.maximum(speed, 1e-12), speed), 0)
    progress = r.lin_vel_progress_weight * along * dt
    turn = r.yaw_rate_progress_weight * np.minimum(turned / dt * np.sign(command[:, 2]), np.abs(command[:, 2])) * dt
    lin_abs = -r.lin_vel_abs_error_weight * np.linalg.norm(v_h - command[:, :2], axis=1) * dt
    yaw_abs = -r.yaw_rate_abs_error_weight * np.abs(turned / dt - command[:, 2]) * dt
    for name, expected in (
        ("lin_vel_progress", progress),
        ("yaw_rate_progress", turn),
        ("lin_vel_abs_error", lin_abs),
        ("yaw_rate_abs_error", yaw_abs),
    ):
        got = terms[live, TERM_NAMES.index(name)]
        np.testing.assert_allclose(got, expected[live], rtol=1e-3, atol=2e-5, err_msg=name)
    for off in ("forward", "orientation"):
        assert (terms[:, TERM_NAMES.index(off)] == 0.0).all()  # weight 0: not launched
    np.testing.assert_allclose(rew.numpy()[live], terms[live].sum(axis=1), rtol=1e-5, atol=1e-7)
    log_keys = {f"/robot/a1/{s}" for s in ("lin_vel_error", "yaw_rate_error", "reward_lin_vel_tracking")}
    _, _, _, extras = env.step(_actions(env, gen))
    assert log_keys <= set(extras["log"])
    m = env.metrics()
    assert m["lin_vel_h"].shape == (3, 2) and m["yaw_rate"].shape == (3,) and m["command"].shape == (3, 3)
    assert torch.equal(m["forward_velocity"], env._motion_t[:, MOTION_COLUMN["forward_velocity"]])


def test_the_zero_command_frequency_term_costs_the_legs_stepping_under_a_zero_command_only():
    reward = RewardConfig(zero_command_frequency_weight=2.5, only_positive_total=False)
    cpg = CpgConfig(frequency_min_hz=1.0, stand_on_zero_command=True)
    cfg = dataclasses.replace(_omni(), reward=reward, cpg=cpg)
    env = ManyQuadrupedEnv(cfg)
    commands = torch.zeros(env.num_envs, 3)
    commands[0] = torch.tensor([0.0, 0.0, 0.5])  # a turn in place: not the zero command
    env.set_command(commands)
    gen = torch.Generator().manual_seed(3)
    env.step(_actions(env, gen))
    actions = _actions(env, gen) * 1.5
    _, _, dones, _ = env.step(actions)
    frequency = np.clip(actions.numpy().astype(np.float64)[:, 4:8], -1.0, 1.0)
    expected = -2.5 * np.mean((frequency + 1.0) / 2.0, axis=1) * cfg.control_dt
    expected[0] = 0.0
    got = env._reward_terms_t.numpy()[:, TERM_NAMES.index("zero_command_frequency")]
    live = ~dones.bool().numpy()
    np.testing.assert_allclose(got[live], expected[live], rtol=1e-6, atol=1e-9)
    assert got[0] == 0.0 and (got[1:] < 0.0).all()
    with pytest.raises(ValueError, match=r"zero_command_frequency_weight.*stand_on_zero_command"):
        dataclasses.replace(cfg, cpg=CpgConfig(frequency_min_hz=1.0))


@pytest.mark.parametrize("term", COMMAND_TERMS)
def test_tracking_terms_need_commands(term):
    with pytest.raises(ValueError, match=rf"commands\.enabled.*{term}|{term}.*commands\.enabled"):
        EnvConfig(robots={"a1": 1}, reward=RewardConfig(**{f"{term}_weight": 1.0}))
    with pytest.raises(ValueError, match="range"):
        CommandConfig(lin_vel_x=[1.0, -1.0])
    with pytest.raises(ValueError, match="commands"):
        ManyQuadrupedEnv(EnvConfig(robots={"a1": 1})).set_command(torch.zeros(3))


DIRECTIONS = {
    "forward": (1.0, 0.0, 1.0, 0.0),
    "backward": (-1.0, 0.0, -1.0, 0.0),
    "left": (0.0, 1.0, 0.0, 1.0),
    "turn": (0.0, 1.0, 0.0, -1.0),  # front legs stride left, hind legs right: counter-clockwise
}
"""Stride directions (u_x, u_y) of the front legs, then of the hind legs."""


def test_steering_walks_backward_sideways_and_turns_open_loop():
    """With the stride directions alone (no policy), a trotting a1 goes where its legs point: four a1 at 2 Hz,
    amplitude mu = 1.375 (a quarter of the range), diagonal legs in phase, for 1.5 s (the last second measured)."""
    from manyquad.envs import ResetConfig

    reset = ResetConfig(random_phase=False, yaw_range=0.0)
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": len(DIRECTIONS)}, seed=0, steering=True, reset=reset))
    trot = np.tile(np.array([0.0, math.pi, math.pi, 0.0], dtype=np.float32), (env.num_envs, 1))  # FL+HR, FR+HL
    env._runtimes[0].controller.theta.assign(trot)
    action = torch.tensor([[-0.5] * 4 + [-0.2] * 4 + [fx, fx, hx, hx] + [fy, fy, hy, hy]
                           for fx, fy, hx, hy in DIRECTIONS.values()])  # fmt: skip
    velocities = []
    for step in range(150):
        _, _, dones, _ = env.step(action)
        assert not dones.any()
        if step >= 50:
            velocities.append(torch.cat([env.base_lin_vel_h, env.base_yaw_rate[:, None]], dim=1))
    v = dict(zip(DIRECTIONS, torch.stack(velocities).mean(dim=0).tolist(), strict=True))
    print({name: [round(x, 3) for x in value] for name, value in v.items()})
    assert v["forward"][0] > 0.1 and v["backward"][0] < -0.1
    assert v["left"][1] > 0.1 and abs(v["left"][0]) < 0.5 * v["left"][1]
    assert v["turn"][2] > 0.5 and abs(v["turn"][2]) > 3.0 * abs(v["forward"][2])
