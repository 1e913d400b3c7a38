"""The env on CUDA (skipped without a GPU; CI has none, ``train/gpu/run.sh`` runs it on the GPU machine).

The CUDA path differs from the CPU one in three ways that these tests pin down: the control step is
captured as one CUDA graph and replayed, Warp launches on torch's stream, and float32 arithmetic
is the GPU's. So: the captured step equals the eager one, CUDA agrees with the CPU, and the NaN
guard works inside the graph.
"""

import pytest
import torch
import warp as wp

from manyquad.envs import EnvConfig, ManyQuadrupedEnv
from manyquad.kernels import env_step as k

wp.init()
pytestmark = pytest.mark.skipif(not wp.is_cuda_available(), reason="needs a CUDA device")

MIX = {"a1": 2, "anymal_c": 1, "dog1": 1}  # both topology groups, two leg morphologies
CUDA = "cuda:0"


def _actions(gen: torch.Generator, env: ManyQuadrupedEnv) -> torch.Tensor:
    return (torch.rand(env.num_envs, env.num_actions, generator=gen) * 2.0 - 1.0).to(env.device)


def _rollout(device: str, use_graph: bool, steps: int, seed: int = 7) -> tuple[ManyQuadrupedEnv, torch.Tensor]:
    env = ManyQuadrupedEnv(EnvConfig(robots=dict(MIX), device=device, seed=seed, use_graph=use_graph))
    gen = torch.Generator().manual_seed(seed)
    out = [env.get_observations()["policy"].cpu()]
    for _ in range(steps):
        obs, *_ = env.step(_actions(gen, env))
        out.append(obs["policy"].cpu())
    return env, torch.stack(out)


def test_the_captured_graph_replays_the_eager_step():
    graphed, with_graph = _rollout(CUDA, use_graph=True, steps=20)
    eager, without_graph = _rollout(CUDA, use_graph=False, steps=20)
    assert graphed._graph is not None and eager._graph is None
    assert torch.isfinite(with_graph).all()
    # Same launches, same inputs: only the contact solver's atomics may reorder float sums.
    diff = (with_graph - without_graph).abs().max().item()
    print(f"graph vs eager, 20 control steps: max |obs difference| = {diff:.2e}")
    assert diff < 1e-3


@pytest.mark.skipif(not wp.is_cpu_available(), reason="this Warp has no CPU compiler (the GPU machine's staged build)")
def test_cuda_agrees_with_the_cpu():
    _, on_cuda = _rollout(CUDA, use_graph=True, steps=3)
    _, on_cpu = _rollout("cpu", use_graph=True, steps=3)
    diff = (on_cuda - on_cpu).abs().amax(dim=(1, 2))
    print("CUDA vs CPU, max |obs difference| per control step:", [f"{d:.1e}" for d in diff.tolist()])
    assert diff[0] < 1e-5  # the reset: the same seeded draws, up to the devices' float32 trigonometry
    assert (diff[1:] < 1e-2).all()


def test_nan_guard_inside_the_graph_resets_only_that_world():
    env, _ = _rollout(CUDA, use_graph=True, steps=2)
    g = env.groups[0]
    qd = wp.to_torch(g.state_0.joint_qd).view(g.world_count, -1)
    count, lengths = env.nan_resets, env.episode_length_buf.clone()
    qd[1, 7] = float("nan")
    obs, rew, dones, _ = env.step(torch.zeros(env.num_envs, env.num_actions, device=env.device))
    assert env.nan_resets == count + 1
    assert dones[1] == 1 and env._done_reason.numpy()[1] == k.DONE_NAN
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(rew).all()
    others = [i for i in range(env.num_envs) if i != 1 and not dones[i]]
    torch.testing.assert_close(env.episode_length_buf[others], lengths[others] + 1)
