"""The env on CUDA (skipped without a GPU; CI has none, ``train/gpu/run.sh`` runs it on the GPU machine).

The CUDA path differs from the CPU one in four ways that these tests pin down: each group's control
step is captured as a CUDA graph and replayed, the groups run concurrently on streams of the env's own,
those streams are ordered with torch's by events (``manyquad.envs.torch_handoff``), and float32
arithmetic is the GPU's. So: the captured step equals the eager one under torch's default stream and
under a stream of the caller's, the env waits for torch's pending work and torch for the env's (no
host sync between), CUDA agrees with the CPU, and the NaN guard works inside the graph.

The stream tests are the regression tests of the first GPU run's failure: the env launched on torch's
current stream, CUDA's legacy default stream, where a graph cannot be captured ("unknown stream").
"""

import pytest
import torch
import warp as wp

from manyquad.envs import CpgConfig, EnvConfig, ManyQuadrupedEnv
from manyquad.kernels import env_step as k

wp.init()
pytestmark = pytest.mark.skipif(not wp.is_cuda_available(), reason="needs a CUDA device")

MIX = {"a1": 2, "anymal_c": 1, "dog1": 1}  # both topology groups, two leg morphologies
CUDA = "cuda:0"


def _actions(gen: torch.Generator, env: ManyQuadrupedEnv) -> torch.Tensor:
    return (torch.rand(env.num_envs, env.num_actions, generator=gen) * 2.0 - 1.0).to(env.device)


def _rollout(
    device: str, use_graph: bool, steps: int, seed: int = 7, cpg: CpgConfig | None = None
) -> tuple[ManyQuadrupedEnv, torch.Tensor]:
    cpg = cpg or CpgConfig()
    env = ManyQuadrupedEnv(EnvConfig(robots=dict(MIX), device=device, seed=seed, use_graph=use_graph, cpg=cpg))
    gen = torch.Generator().manual_seed(seed)
    out = [env.get_observations()["policy"].cpu()]
    for _ in range(steps):
        obs, *_ = env.step(_actions(gen, env))
        out.append(obs["policy"].cpu())
    return env, torch.stack(out)


@pytest.mark.parametrize(
    "cpg",
    [
        CpgConfig(),
        CpgConfig(frequency_tau_s=0.2, amplitude_tau_s=0.1),  # with the CPG filters too
        CpgConfig(phase_coupling=4.0),  # and the coupled oscillators (one thread per world)
    ],
    ids=["paper", "filters", "coupled"],
)
def test_the_captured_graph_replays_the_eager_step(cpg):
    assert torch.cuda.current_stream().cuda_stream == 0  # torch's default: the legacy stream, no capture there
    graphed, with_graph = _rollout(CUDA, use_graph=True, steps=20, cpg=cpg)
    eager, without_graph = _rollout(CUDA, use_graph=False, steps=20, cpg=cpg)
    assert graphed.captured and not eager.captured
    assert torch.isfinite(with_graph).all()
    # Same launches, same inputs: only the contact solver's atomics may reorder float sums.
    diff = (with_graph - without_graph).abs().max().item()
    print(f"graph vs eager, 20 control steps: max |obs difference| = {diff:.2e}")
    assert diff < 1e-3


def test_the_step_runs_on_a_torch_stream_of_the_callers():
    _, reference = _rollout(CUDA, use_graph=False, steps=10)
    with torch.cuda.stream(torch.cuda.Stream()):
        env, on_side_stream = _rollout(CUDA, use_graph=True, steps=10)
    assert env.captured
    assert (on_side_stream - reference).abs().max().item() < 1e-3


@wp.kernel
def _spin(cycles: int, sink: wp.array[float]):
    """Keeps the GPU busy for a while (a stand-in for slow work queued before the env's step)."""
    x = float(0.0)  # noqa: UP018 (a Warp loop-carried variable must be declared so)
    for _ in range(cycles):
        x = wp.sin(x + 1.0)
    sink[0] = x


def _delayed_rollout(delay: bool, steps: int = 6) -> torch.Tensor:
    """A rollout in which, if ``delay``, torch writes each step's actions only after slow GPU work on its stream,
    and the env's stream is busy before each step; nothing synchronizes the host in between."""
    env = ManyQuadrupedEnv(EnvConfig(robots=dict(MIX), device=CUDA, seed=11))
    gen = torch.Generator().manual_seed(11)
    sink = wp.zeros(1, dtype=float, device=CUDA)
    actions = torch.zeros(env.num_envs, env.num_actions, device=CUDA)
    out = []
    for _ in range(steps):
        wanted = _actions(gen, env)
        if delay:
            torch.cuda._sleep(20_000_000)  # torch's stream: busy, then the actions land
            with wp.ScopedStream(env._streams.main, sync_enter=False):
                wp.launch(_spin, dim=1, inputs=[200_000, sink], device=CUDA)  # the env's stream: busy
        actions.copy_(wanted)
        obs, *_ = env.step(actions)
        out.append(obs["policy"].clone())  # read on torch's stream right after the step was queued
        if not delay:
            torch.cuda.synchronize()
    torch.cuda.synchronize()
    return torch.stack(out).cpu()


def test_the_env_and_torch_wait_for_each_other_without_a_host_sync():
    reference = _delayed_rollout(delay=False)
    delayed = _delayed_rollout(delay=True)
    # Reading actions before torch wrote them, or observations before the env wrote them, would differ by O(1).
    diff = (delayed - reference).abs().max().item()
    print(f"with the streams delayed: max |obs difference| = {diff:.2e}")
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


def test_reward_switched_between_captured_steps_equals_an_env_built_with_it():
    """A training phase's ``set_reward`` drops the captured graphs; the re-captured step pays the new reward."""
    from manyquad.envs.config import RewardConfig

    new = RewardConfig(forward_weight=4.0, energy_weight=0.0, roll_pitch_weight=0.5, lin_vel_z_weight=0.1)
    switched = ManyQuadrupedEnv(EnvConfig(robots=dict(MIX), device=CUDA))
    built = ManyQuadrupedEnv(EnvConfig(robots=dict(MIX), device=CUDA, reward=new))
    gen = torch.Generator().manual_seed(3)
    for step in range(8):
        if step == 4:
            switched.set_reward(new)
        actions = _actions(gen, switched)
        _, reward_switched, _, _ = switched.step(actions)
        _, reward_built, _, _ = built.step(actions)
        if step >= 4:
            assert torch.equal(reward_switched, reward_built)
    assert switched.captured


ALL_PERTURBATIONS = {
    "friction": [0.4, 1.2],
    "base_mass_fraction": [-0.1, 0.2],
    "base_com_offset": [-0.02, 0.02],
    "motor_strength": [0.8, 1.2],
    "kp_scale": [0.9, 1.1],
    "kd_scale": [0.9, 1.1],
    "action_latency_steps": [0, 2],
    "observation_noise": {"root_lin_vel_b": 0.1, "root_ang_vel_b": 0.2},
    "push_velocity": [0.5, 1.0],
    "push_interval_s": [0.05, 0.1],
}
"""Every perturbation term on, pushes every 5-10 control steps: the kernels that draw in the step run in the graph."""


def _perturbed_rollout(use_graph: bool, steps: int) -> tuple[ManyQuadrupedEnv, torch.Tensor, torch.Tensor, float]:
    from manyquad.envs import PerturbationConfig

    cfg = EnvConfig(
        robots=dict(MIX),
        device=CUDA,
        seed=3,
        use_graph=use_graph,
        perturbations=PerturbationConfig(**ALL_PERTURBATIONS),
    )
    env = ManyQuadrupedEnv(cfg)
    gen = torch.Generator().manual_seed(3)
    actor, critic, pushed = [], [], 0.0
    for _ in range(steps):
        obs, *_ = env.step(_actions(gen, env))
        actor.append(obs["policy"].cpu())
        critic.append(obs["critic"].cpu())
        pushed = max(pushed, float(env._push_velocity_t.norm(dim=1).max()))
    return env, torch.stack(actor), torch.stack(critic), pushed


def test_the_perturbed_step_replays_in_the_graph_with_fresh_noise_and_pushes():
    graphed, actor_g, critic_g, pushed = _perturbed_rollout(use_graph=True, steps=20)
    eager, actor_e, critic_e, _ = _perturbed_rollout(use_graph=False, steps=20)
    assert graphed.captured and not eager.captured and torch.isfinite(actor_g).all()
    diff = max((actor_g - actor_e).abs().max().item(), (critic_g - critic_e).abs().max().item())
    print(f"perturbed, graph vs eager, 20 control steps: max |obs difference| = {diff:.2e}")
    assert diff < 1e-3  # the same draws (seeded counters on the device), in the graph as eagerly
    noise = actor_g - critic_g  # the actor's noise: drawn anew at every replay, not frozen at capture
    assert (noise[1:] - noise[:-1]).abs().amax(dim=(1, 2)).min().item() > 1e-3
    assert pushed >= 0.5, "a push in the graph's steps"
