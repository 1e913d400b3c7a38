"""Time-outs stay spread after a wave of falls (``ResetConfig.spread_time_outs``; the GPU issue's second bug).

A fresh run's envs nearly all fall within the first second or two; restarted together, they timed out together,
every episode length, for the rest of the run. Here every env falls at once (its base pushed into the ground), then
the robots stand: without spreading, all time out on one step; with it, the time-outs spread over the episode.
"""

import numpy as np
import torch
import warp as wp

from manyquad.envs import EnvConfig, ManyQuadrupedEnv, ResetConfig
from manyquad.kernels import env_step as k

WORLDS = 16
EPISODE_STEPS = 30
HOLD = -1.0  # mu = 0.5 (no stride), f = 0: the robot stands


def _env(spread: bool) -> ManyQuadrupedEnv:
    reset = ResetConfig(spread_time_outs=spread)
    return ManyQuadrupedEnv(
        EnvConfig(robots={"a1": WORLDS}, episode_length_s=EPISODE_STEPS * 0.01, reset=reset, seed=5)
    )


def _time_outs_after_a_wave_of_falls(env: ManyQuadrupedEnv) -> np.ndarray:
    """(steps, worlds) time-out flags over 1.5 episode lengths after every env fell on one step."""
    hold = torch.full((env.num_envs, env.num_actions), HOLD)
    for _ in range(3):
        env.step(hold)
    g = env.groups[0]
    wp.to_torch(g.state_0.joint_q).view(g.world_count, -1)[:, 2] = 0.02  # the base into the ground: all fall
    _, _, dones, _ = env.step(hold)
    reasons = env._done_reason.numpy()
    assert dones.all() and np.isin(reasons, [k.DONE_LOW, k.DONE_BASE_CONTACT, k.DONE_NAN]).all()
    flags = []
    for _ in range(EPISODE_STEPS + EPISODE_STEPS // 2):
        _, _, dones, extras = env.step(hold)
        assert torch.equal(dones.bool(), extras["time_outs"]), "a robot fell while standing"
        flags.append(extras["time_outs"].numpy().copy())
    return np.array(flags)


def test_without_spreading_a_wave_of_falls_times_out_on_one_step():
    flags = _time_outs_after_a_wave_of_falls(_env(spread=False))
    per_step = flags.sum(axis=1)
    assert per_step.max() == WORLDS  # the bug: every env resets on the same step
    assert np.count_nonzero(per_step) == 1


def test_spread_time_outs_keep_a_wave_of_falls_apart():
    env = _env(spread=True)
    flags = _time_outs_after_a_wave_of_falls(env)
    first = flags.argmax(axis=0)  # the step of each env's first time-out after the wave
    assert flags.any(axis=0).all(), "every env times out within its first full episode"
    assert flags.sum(axis=1).max() <= WORLDS // 4
    assert len(np.unique(first)) >= WORLDS // 2
    # Drawn uniformly in [1, episode steps] after the fall; the full length once an episode has timed out.
    assert first.min() >= 0 and first.max() < EPISODE_STEPS
    length = env._runtimes[0].time_out_length.numpy()
    assert (length == EPISODE_STEPS).all()


def test_the_first_episodes_are_spread_too():
    env = _env(spread=True)
    length = env._runtimes[0].time_out_length.numpy()
    assert ((length >= 1) & (length <= EPISODE_STEPS)).all()
    assert len(np.unique(length)) >= WORLDS // 2
    assert (_env(spread=False)._runtimes[0].time_out_length.numpy() == EPISODE_STEPS).all()
