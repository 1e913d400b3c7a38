"""A robot's initial conditions come from the robot and the seed alone, not from which robots share the batch.

Evaluation figures were one draw that changed with the set of robots played together (Go1 with a CPU policy:
0.04, 1.11 or 1.44 m/s in sets of 16, 4 or 18 robots): the reset's random numbers were keyed by the env's row.
"""

import numpy as np
import torch
import warp as wp

from manyquad.envs import EnvConfig, ManyQuadrupedEnv
from manyquad.envs.env import world_seed_keys


def _rollout_of(robot: str, mix: dict[str, int], steps: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """The observations and base positions of ``robot``'s envs after ``steps`` random-action steps, in ``mix``."""
    env = ManyQuadrupedEnv(EnvConfig(robots=mix, seed=9))
    rows = np.flatnonzero(env.env_robot.numpy() == env.robot_names.index(robot))
    gen = torch.Generator().manual_seed(1)
    for _ in range(steps):
        # Each robot's actions are its own too: the same draw for the k-th env of a robot in every mix.
        actions = torch.zeros(env.num_envs, env.num_actions)
        per_robot = torch.rand(mix[robot], env.num_actions, generator=gen) * 2.0 - 1.0
        actions[rows] = per_robot
        obs, *_ = env.step(actions)
    (rt,) = [rt for rt in env._runtimes if robot in rt.group.robots]
    g = rt.group
    worlds = g.worlds_of(robot)
    q = wp.to_torch(g.state_0.joint_q).view(g.world_count, -1)[worlds].numpy().copy()
    return obs["policy"][rows].numpy().copy(), q


def test_a_robots_envs_draw_the_same_initial_conditions_in_any_set():
    alone = _rollout_of("spot", {"spot": 2})
    with_others = _rollout_of("spot", {"little_dog": 1, "spot": 2, "a1": 3, "dog1": 1})
    for a, b in zip(alone, with_others, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)


def test_seed_keys_differ_between_robots_and_between_a_robots_envs(library_groups):
    for g in library_groups:
        keys = world_seed_keys(g)
        assert keys.dtype == np.int32 and len(np.unique(keys)) == g.world_count
