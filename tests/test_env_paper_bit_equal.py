"""The paper's configuration is today's env bit for bit: observations, rewards, reward terms and dones over a few
hundred CPU steps against values recorded from the fused kernel (``evaluate_step``) before the reward became terms.

``tests/data/paper_env_steps.npz`` was recorded on main at 38db8b0 (the last commit with ``evaluate_step``) by the
rollouts below: ``paper``: the paper's reward, short episodes with spread time-outs (falls, time-outs and resets
happen); ``variant``: the heading in the observation, the unclipped total and the two action terms.
"""

from pathlib import Path

import numpy as np
import torch

from manyquad.envs import EnvConfig, ManyQuadrupedEnv, ResetConfig, RewardConfig

FIXTURE = Path(__file__).parent / "data" / "paper_env_steps.npz"
PAPER_TERMS = 5
"""The recorded ``reward_terms`` columns: forward, orientation, energy, action_bound, action_rate."""


def _rollout(cfg: EnvConfig, steps: int, scale: float, seed: int) -> dict[str, np.ndarray]:
    """The recording script's rollout: seeded uniform actions times ``scale``."""
    env = ManyQuadrupedEnv(cfg)
    gen = torch.Generator().manual_seed(seed)
    out: dict[str, list] = {k: [] for k in ("obs", "reward", "done", "time_out", "terms", "forward_velocity")}
    obs0 = env.get_observations()["policy"].numpy().copy()
    for _ in range(steps):
        a = (torch.rand(env.num_envs, env.num_actions, generator=gen) * 2 - 1) * scale
        obs, rew, done, extras = env.step(a)
        out["obs"].append(obs["policy"].numpy().copy())
        out["reward"].append(rew.numpy().copy())
        out["done"].append(done.numpy().copy())
        out["time_out"].append(extras["time_outs"].numpy().copy())
        out["terms"].append(env._reward_terms_t.numpy()[:, :PAPER_TERMS].copy())
        out["forward_velocity"].append(env.metrics()["forward_velocity"].numpy().copy())
    return {"obs0": obs0, **{k: np.asarray(v) for k, v in out.items()}}


def _compare(got: dict[str, np.ndarray], prefix: str, exact_reward: bool) -> None:
    ref = np.load(FIXTURE)
    for key in ("obs0", "obs", "done", "time_out", "terms"):
        np.testing.assert_array_equal(got[key], ref[f"{prefix}_{key}"], err_msg=f"{prefix}: {key}")
    if exact_reward:
        np.testing.assert_array_equal(got["reward"], ref[f"{prefix}_reward"], err_msg=f"{prefix}: reward")
    else:
        np.testing.assert_allclose(got["reward"], ref[f"{prefix}_reward"], rtol=0, atol=6e-8, err_msg=prefix)
    np.testing.assert_array_equal(got["forward_velocity"], ref[f"{prefix}_metrics"][..., 0])


def test_the_paper_configuration_is_bit_equal_to_the_fused_kernel():
    robots = {"a1": 2, "dog1": 1, "little_dog": 1}
    cfg = EnvConfig(robots=robots, seed=7, episode_length_s=1.0, reset=ResetConfig(spread_time_outs=True))
    got = _rollout(cfg, steps=300, scale=1.5, seed=0)
    assert got["done"].sum() > got["time_out"].sum() > 0  # falls, time-outs and their resets are in the record
    _compare(got, "paper", exact_reward=True)


def test_the_heading_and_action_term_variant_matches_the_fused_kernel():
    """The heading block and the action terms: observations, dones and every term's column bit for bit; the total
    within float32 rounding, since it now adds the action terms' columns one by one where the fused kernel
    subtracted their sum (``total - (bound + rate)``): a last-bit difference on about one step in five."""
    reward = RewardConfig(only_positive_total=False, action_bound_weight=0.02, action_rate_weight=0.005)
    cfg = EnvConfig(robots={"a1": 1, "dog1": 1}, seed=8, observe_heading=True, reward=reward)
    _compare(_rollout(cfg, steps=100, scale=2.0, seed=1), "variant", exact_reward=False)
