"""``EnvConfig.actor_observes_lin_vel = False`` ("estimator-free"): the actor's observation leaves out the base's
linear velocity, the critic's keeps the full observation, and rsl-rl's models take each its own group."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from rsl_rl.models import MLPModel

from manyquad.envs import EnvConfig, ManyQuadrupedEnv, PerturbationConfig
from manyquad.training.rsl_rl_cfg import OBS_GROUPS


def test_the_actor_does_not_observe_the_base_velocity_and_the_critic_does():
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 2, "dog1": 1}, actor_observes_lin_vel=False, observe_heading=True))
    assert [name for name, _ in env.actor_obs_layout] == [n for n, _ in env.obs_layout if n != "root_lin_vel_b"]
    for _ in range(5):
        obs = env.step(torch.zeros(env.num_envs, env.num_actions))[0]
    actor, critic = obs["policy"].numpy(), obs["critic"].numpy()
    column = env.obs_layout_slice("root_lin_vel_b")
    assert critic.shape == (env.num_envs, env.obs_dim) and actor.shape == (env.num_envs, env.obs_dim - 3)
    assert env.actor_obs_dim == env.cfg.actor_observation_size == env.obs_dim - 3
    assert np.abs(critic[:, column]).max() > 1e-4, "the critic sees the base moving"
    np.testing.assert_array_equal(actor, np.delete(critic, np.arange(column.start, column.stop), axis=1))
    actor_model = MLPModel(obs, OBS_GROUPS, "actor", env.num_actions, hidden_dims=[8])
    critic_model = MLPModel(obs, OBS_GROUPS, "critic", 1, hidden_dims=[8])
    assert actor_model.mlp[0].in_features == env.obs_dim - 3 and critic_model.mlp[0].in_features == env.obs_dim
    assert actor_model(obs).shape == (env.num_envs, env.num_actions)


def test_the_default_actor_observes_everything():
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 1}))
    obs = env.get_observations()
    assert env.actor_obs_layout == env.obs_layout and env.actor_obs_dim == env.obs_dim
    np.testing.assert_array_equal(obs["policy"], obs["critic"])


def test_noise_on_the_velocity_the_actor_does_not_observe_is_refused():
    noise = PerturbationConfig(observation_noise={"root_lin_vel_b": 0.1})
    with pytest.raises(ValueError, match=r"observation_noise.*root_lin_vel_b"):
        EnvConfig(robots={"a1": 1}, actor_observes_lin_vel=False, perturbations=noise)
