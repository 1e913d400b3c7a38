"""``EnvConfig.ground_contact = "feet_and_base"``: only the feet and the base reach the solver's collision, and
while nothing else touches the ground the env steps as with every shape colliding."""

from pathlib import Path

import numpy as np
import pytest
import torch

from manyquad.envs import EnvConfig, ManyQuadrupedEnv

ROBOTS = {"a1": 2, "dog1": 1}  # a 12-joint and a 16-joint robot


def _env(ground_contact: str) -> ManyQuadrupedEnv:
    return ManyQuadrupedEnv(EnvConfig(robots=ROBOTS, seed=3, ground_contact=ground_contact))


def test_only_the_feet_and_the_base_reach_the_solver():
    every, pruned = _env("all"), _env("feet_and_base")
    for full, few in zip(every.groups, pruned.groups, strict=True):
        # MuJoCo's geoms of the first world: the ground plane is global, then each world's shapes.
        assert few.solver.mj_model.ngeom == 1 + 4 + 1, few.robots
        assert full.solver.mj_model.ngeom > few.solver.mj_model.ngeom + 4, full.robots
        np.testing.assert_array_equal(full.model.body_mass.numpy(), few.model.body_mass.numpy())


@pytest.mark.slow  # 45 s on 2 cores; `make test-all` runs it
def test_the_forward_policy_walks_bit_for_bit_the_same_with_only_feet_and_base_colliding():
    """The shipped forward policy for 2 s: the robots walk on their feet, so the contacts the pruned env drops
    carry no force and both envs give the same observations, bit for bit."""
    from manyquad.evaluation.policy_env import make_policy_env

    policy = Path(__file__).resolve().parents[1] / "policies" / "forward.pt"
    every, pruned = (make_policy_env(policy, list(ROBOTS), ground_contact=kind) for kind in ("all", "feet_and_base"))
    obs_every, obs_pruned = every.env.get_observations(), pruned.env.get_observations()
    with torch.inference_mode():
        for _ in range(200):
            obs_every, _, done_every, _ = every.env.step(every.actor(obs_every))
            obs_pruned, _, done_pruned, _ = pruned.env.step(pruned.actor(obs_pruned))
            assert not done_every.any() and not done_pruned.any()
            torch.testing.assert_close(obs_pruned["policy"], obs_every["policy"], rtol=0, atol=0)


def test_an_unknown_ground_contact_is_refused_naming_the_field():
    with pytest.raises(ValueError, match=r"EnvConfig\.ground_contact must be one of"):
        EnvConfig(robots=ROBOTS, ground_contact="feet")
