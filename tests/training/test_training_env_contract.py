"""What rsl-rl's learn loop needs of an env beyond ``VecEnv``'s signatures."""

import torch

from manyquad.envs.config import EnvConfig
from manyquad.policy.env_factory import resolve_env_factory


def test_observations_are_not_overwritten_by_the_next_step(env_factory):
    """rsl-rl's ``PPO.act`` keeps the observation TensorDict of step t and copies it into the rollout storage only
    after ``env.step``: an env returning views of a buffer that the next step overwrites trains PPO on
    (s_t+1, a_t) pairs."""
    env = resolve_env_factory(env_factory)(EnvConfig(robots={"a1": 1, "dog1": 1}))
    obs = env.get_observations()
    before = obs.clone()
    after_step, *_ = env.step(torch.zeros(env.num_envs, env.num_actions, device=env.device))
    assert not torch.equal(after_step["policy"], before["policy"])  # the step changed the state...
    for group in before.keys():
        assert torch.equal(obs[group], before[group]), f"obs[{group!r}] was overwritten by the next step"


def test_metrics_and_robot_rows(env_factory):
    env = resolve_env_factory(env_factory)(EnvConfig(robots={"a1": 2, "dog1": 1}))
    env.step(torch.zeros(env.num_envs, env.num_actions, device=env.device))
    m = env.metrics()
    assert sorted(env.robot_names) == ["a1", "dog1"] and env.env_robot.shape == (3,)
    assert torch.bincount(env.env_robot).tolist() == [env.cfg.robots[name] for name in env.robot_names]
    shapes = {"forward_velocity": (3,), "tilt": (3,), "cpg_frequency": (3, 4), "cpg_amplitude": (3, 4)}
    for key, shape in shapes.items():
        assert m[key].shape == shape and torch.isfinite(m[key]).all(), key
    assert m["fell"].dtype == torch.bool
