"""``DevicePPO``: rsl-rl's PPO update with the schedule and the loss sums on the device, the same numbers.

Both updates are built from one state dict and run on one rollout storage with the same minibatch order
(``torch.randperm`` under the same seed). The learning rate is rsl-rl's float64 arithmetic, so it must be equal;
parameters and losses differ only by Adam's float32 rounding (fused Adam, and a float32 tensor learning rate
against rsl-rl's Python float): ``ATOL``/``RTOL`` after one update, ten times that after three. On CUDA the update
that replays its minibatch step as a CUDA graph (``[ppo] cuda_graph``) is compared with the eager ``DevicePPO``
the same way (the ``gpu`` tests); on the CPU it is the eager one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import warnings

import pytest
import torch
from fake_env import FakeQuadrupedEnv
from rsl_rl.algorithms import PPO
from training_helpers import FAKE_ENV_FACTORY, factory_args, run_cli, write_tiny_config

import manyquad.training.ppo as device_ppo
from manyquad.envs.config import EnvConfig
from manyquad.policy.config import FieldError, PolicySection, PPOSection, RunnerSection, TrainConfig
from manyquad.training.ppo import DevicePPO, stock_optimizer_state
from manyquad.training.rsl_rl_cfg import rsl_rl_train_cfg
from manyquad.training.runner import ManyQuadRunner, set_learning_rate
from manyquad.training.train import RESOLVED_CONFIG

ATOL = 1e-6
"""Parameters after one update [parameter units]; they move by up to about 1e-2 (the largest learning rate)."""
RTOL = 1e-5
"""Losses after one update, relative."""
STEPS = 8


def _build(device_schedule: bool, env: FakeQuadrupedEnv, ppo: PPOSection, device: str, cuda_graph: bool = False) -> PPO:
    cfg = TrainConfig(
        name="t",
        env=env.cfg,
        ppo=dataclasses.replace(ppo, device_schedule=device_schedule, cuda_graph=cuda_graph),
        policy=PolicySection(actor_hidden_dims=[32, 32], critic_hidden_dims=[32, 32]),
        runner=RunnerSection(num_steps_per_env=STEPS, max_iterations=1),
    )
    with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints its models
        return PPO.construct_algorithm(env.get_observations(), env, rsl_rl_train_cfg(cfg), device)


def _pair(ppo: PPOSection, on: str = "cpu", graphed: bool = False) -> tuple[PPO, DevicePPO]:
    """Stock and device PPO from one state dict, sharing one filled rollout storage (on device ``on``); with
    ``graphed`` the eager device PPO and one with ``cuda_graph`` on instead."""
    env = FakeQuadrupedEnv(EnvConfig(robots={"a1": 4, "go1": 4}, device=on))
    torch.manual_seed(0)
    stock = _build(graphed, env, ppo, on)
    device = _build(True, env, ppo, on, cuda_graph=graphed)
    assert type(stock) is (DevicePPO if graphed else PPO) and isinstance(device, DevicePPO)
    device.actor.load_state_dict(stock.actor.state_dict())
    device.critic.load_state_dict(stock.critic.state_dict())
    device.storage = stock.storage
    obs = env.get_observations()
    with torch.inference_mode():
        for _ in range(STEPS):
            actions = stock.act(obs)
            obs, rewards, dones, extras = env.step(actions)
            stock.process_env_step(obs, rewards, dones, extras)
        stock.compute_returns(obs)
    return stock, device


def _params(alg: PPO) -> dict[str, torch.Tensor]:
    """Parameters and buffers (the normalizers) of actor and critic."""
    return {
        **{f"actor.{k}": v for k, v in alg.actor.state_dict().items()},
        **{f"critic.{k}": v for k, v in alg.critic.state_dict().items()},
    }


def _update(alg: PPO, seed: int) -> dict[str, float]:
    torch.manual_seed(seed)  # the minibatch order
    return alg.update()


def _assert_same(stock: PPO, device: DevicePPO, losses: tuple[dict, dict], scale: float) -> None:
    assert device.learning_rate == stock.learning_rate  # float64 both ways: equal, not close
    assert [float(g["lr"]) for g in device.optimizer.param_groups] == pytest.approx([stock.learning_rate], rel=1e-7)
    assert losses[1].keys() == losses[0].keys()
    for key, value in losses[0].items():
        assert losses[1][key] == pytest.approx(value, rel=scale * RTOL, abs=scale * ATOL), key
    expected = _params(stock)
    for key, value in _params(device).items():
        torch.testing.assert_close(value, expected[key], atol=scale * ATOL, rtol=scale * RTOL, msg=key)


@pytest.mark.parametrize(
    ("schedule", "desired_kl", "learning_rate"),
    [
        ("adaptive", 1e3, 1e-3),  # KL far below: the rate rises, up to its ceiling 1e-2
        ("adaptive", 1e-6, 1e-3),  # far above: it falls, down to its floor 1e-5
        ("adaptive", 0.05, 1e-3),  # near: either way, minibatch by minibatch
        ("fixed", 0.01, 3e-4),
    ],
)
def test_device_update_equals_rsl_rl_update(schedule, desired_kl, learning_rate):
    stock, device = _pair(PPOSection(schedule=schedule, desired_kl=desired_kl, learning_rate=learning_rate))
    _assert_same(stock, device, (_update(stock, 1), _update(device, 1)), scale=1.0)
    for seed in (2, 3):
        losses = _update(stock, seed), _update(device, seed)
    _assert_same(stock, device, losses, scale=10.0)
    if schedule == "fixed":
        assert device.learning_rate == learning_rate
    elif desired_kl == 1e3:
        assert device.learning_rate == pytest.approx(1e-2)
    elif desired_kl == 1e-6:
        assert device.learning_rate == pytest.approx(1e-5)


def test_the_schedule_moves_the_rate_minibatch_by_minibatch_like_rsl_rl():
    """One update of 5 x 4 minibatches from 1e-3: the KL first below half the target, so the rate rises (1.5 per
    minibatch) and the policy moves faster, until the KL stops it; equal to rsl-rl's at every step."""
    stock, device = _pair(PPOSection(desired_kl=0.01, learning_rate=1e-5, num_learning_epochs=5))
    rates = []
    for seed in range(4):
        _update(stock, seed), _update(device, seed)
        rates.append(device.learning_rate)
        assert device.learning_rate == stock.learning_rate
    assert len(set(rates)) > 1  # the schedule did something


class _Reads:
    """Counts the host reads of tensor values (each a device sync on a GPU) while installed."""

    NAMES = ("item", "tolist", "__bool__", "__float__", "__int__", "cpu", "numpy")

    def __init__(self, monkeypatch: pytest.MonkeyPatch):
        self.counts = dict.fromkeys(self.NAMES, 0)
        for name in self.NAMES:
            original = getattr(torch.Tensor, name)

            def counted(tensor, *args, _name=name, _original=original, **kwargs):
                self.counts[_name] += 1
                return _original(tensor, *args, **kwargs)

            monkeypatch.setattr(torch.Tensor, name, counted)


def test_the_device_update_reads_the_device_once(monkeypatch):
    stock, device = _pair(PPOSection())
    reads = _Reads(monkeypatch)
    _update(device, 1)
    assert reads.counts == {**dict.fromkeys(_Reads.NAMES, 0), "tolist": 1}
    _update(stock, 1)  # the counter sees rsl-rl's: 3 losses and 1-2 KL comparisons per minibatch (and Adam's
    # CPU steps, host tensors where rsl-rl runs on a GPU)
    assert reads.counts["item"] >= 3 * 20 and reads.counts["__bool__"] >= 20


def test_adamw_gives_the_same_numbers():
    stock, device = _pair(PPOSection(optimizer="adamw"))
    assert type(device.optimizer) is torch.optim.AdamW and device.optimizer.defaults["weight_decay"] == 0.01
    _assert_same(stock, device, (_update(stock, 1), _update(device, 1)), scale=1.0)


def test_fallback_without_fused_adam_gives_the_same_numbers(monkeypatch):
    monkeypatch.setattr(device_ppo, "fused_adam_supported", lambda device: False)
    stock, device = _pair(PPOSection())
    assert not device.fused and device.optimizer.param_groups[0]["fused"] is None
    _assert_same(stock, device, (_update(stock, 1), _update(device, 1)), scale=1.0)


def test_fused_adam_on_this_torch_cpu():
    assert device_ppo.fused_adam_supported("cpu")  # torch >= 2.4: the CPU run tests the fused path
    _, device = _pair(PPOSection())
    assert device.fused and device.optimizer.param_groups[0]["fused"]


def test_set_learning_rate_reaches_the_device_tensor():
    stock, device = _pair(PPOSection(learning_rate=1e-3))
    for alg in (stock, device):
        set_learning_rate(alg, 4e-4)
    assert device.learning_rate == 4e-4 and device._lr64.item() == 4e-4
    assert all(g["lr"] is device._lr for g in device.optimizer.param_groups)
    _assert_same(stock, device, (_update(stock, 1), _update(device, 1)), scale=1.0)


def test_a_float_written_into_the_param_groups_is_adopted():
    """rsl-rl's own habit (``param_group["lr"] = ...``) still sets the rate the next update starts from."""
    stock, device = _pair(PPOSection(schedule="fixed"))
    for alg in (stock, device):
        for group in alg.optimizer.param_groups:
            group["lr"] = 2e-4
    _update(device, 1)
    assert device.learning_rate == 2e-4 and all(g["lr"] is device._lr for g in device.optimizer.param_groups)


def _roundtrip(source: PPO, target: PPO) -> None:
    saved = source.save()
    buffer = io.BytesIO()
    torch.save(saved, buffer)
    buffer.seek(0)
    target.load(torch.load(buffer, weights_only=False), None, strict=True)


@pytest.mark.parametrize("direction", ["device_to_stock", "stock_to_device"])
def test_checkpoints_of_either_update_load_in_the_other(direction):
    """After an update each, a checkpoint of one loads into a fresh one of the other kind; the next updates agree."""
    stock, device = _pair(PPOSection(desired_kl=0.05))
    _update(stock, 1), _update(device, 1)
    fresh_stock, fresh_device = _pair(PPOSection(desired_kl=0.05))
    if direction == "device_to_stock":
        _roundtrip(device, fresh_stock)
        _roundtrip(stock, fresh_device)  # the reference pair: both from the stock run's state
        _roundtrip(device, fresh_device)
        fresh_stock_state = fresh_stock.optimizer.state_dict()
        assert all(g["fused"] is None and isinstance(g["lr"], float) for g in fresh_stock_state["param_groups"])
        assert all(s["step"].device.type == "cpu" for s in fresh_stock_state["state"].values())
    else:
        _roundtrip(stock, fresh_device)
        _roundtrip(stock, fresh_stock)
        assert fresh_device.fused and all(g["lr"] is fresh_device._lr for g in fresh_device.optimizer.param_groups)
    assert fresh_device.learning_rate == fresh_stock.learning_rate
    step_of = {id(alg): [s["step"].item() for s in alg.optimizer.state.values()] for alg in (fresh_stock, fresh_device)}
    assert step_of[id(fresh_device)] == step_of[id(fresh_stock)] == [20.0] * len(step_of[id(fresh_stock)])
    _assert_same(fresh_stock, fresh_device, (_update(fresh_stock, 2), _update(fresh_device, 2)), scale=10.0)


def test_saved_optimizer_state_is_a_stock_adams():
    stock, device = _pair(PPOSection())
    _update(stock, 1), _update(device, 1)
    saved, reference = device.save()["optimizer_state_dict"], stock.save()["optimizer_state_dict"]
    assert [{k: v for k, v in g.items()} for g in saved["param_groups"]] == reference["param_groups"]
    assert saved["state"].keys() == reference["state"].keys()
    for key, state in saved["state"].items():
        assert state["step"].dtype == reference["state"][key]["step"].dtype == torch.float32
        assert state["step"].device.type == "cpu"
    assert stock_optimizer_state(saved, 1e-3)["param_groups"][0]["lr"] == 1e-3


def test_device_schedule_needs_adam_and_a_bool():
    with pytest.raises(FieldError, match="device_schedule"):
        PPOSection(optimizer="sgd")
    with pytest.raises(FieldError, match="device_schedule"):
        PPOSection(device_schedule="yes")  # type: ignore[arg-type]
    assert not PPOSection(optimizer="sgd", device_schedule=False).device_schedule
    with pytest.raises(FieldError, match="cuda_graph"):
        PPOSection(cuda_graph=1)  # type: ignore[arg-type]


def test_cuda_graph_on_the_cpu_is_the_eager_update():
    """``cuda_graph`` (the default) where no CUDA graph applies: the eager update, bit for bit."""
    eager, graphed = _pair(PPOSection(desired_kl=0.05), graphed=True)
    assert graphed.cuda_graph and not eager.cuda_graph and not graphed.graphed
    for seed in (1, 2):
        losses = _update(eager, seed), _update(graphed, seed)
        assert losses[0] == losses[1] and graphed.learning_rate == eager.learning_rate
    assert graphed._graph is None
    for key, value in _params(graphed).items():
        torch.testing.assert_close(value, _params(eager)[key], atol=0.0, rtol=0.0, msg=key)


def _cuda_syncs(alg: PPO) -> int:
    """Synchronizing CUDA calls of one update, as torch's sync debug mode reports them."""
    torch.cuda.synchronize()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        torch.cuda.set_sync_debug_mode("warn")
        try:
            _update(alg, 1)
        finally:
            torch.cuda.set_sync_debug_mode("default")
    return sum("synchronizing CUDA operation" in str(w.message) for w in caught)


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_on_cuda_the_device_update_syncs_per_update_not_per_minibatch():
    """Fused Adam with a tensor learning rate on the GPU: no sync per minibatch (one update of 1 minibatch and one
    of 5 x 4 sync equally often: the read of the losses and what the normalizers' update does once), the same
    numbers as rsl-rl's there too, and checkpoints in stock form."""
    counts = {}
    for epochs, batches in ((1, 1), (5, 4)):
        stock, device = _pair(PPOSection(num_learning_epochs=epochs, num_mini_batches=batches), on="cuda:0")
        assert device.fused and device._lr.device.type == "cuda"
        _update(stock, 0), _update(device, 0)  # warm-up: Adam's state, cuBLAS handles
        counts[epochs * batches] = _cuda_syncs(stock), _cuda_syncs(device)
        _assert_same(stock, device, (_update(stock, 2), _update(device, 2)), scale=10.0)
        saved = device.save()["optimizer_state_dict"]
        assert all(s["step"].device.type == "cpu" for s in saved["state"].values())
    assert counts[20][1] == counts[1][1] >= 1, counts
    assert counts[20][0] > counts[1][0], counts  # rsl-rl's: per minibatch


GRAPH_CASES = [
    PPOSection(desired_kl=0.05),  # the adaptive schedule moves the rate minibatch by minibatch
    PPOSection(schedule="fixed", normalize_advantage_per_mini_batch=True, use_clipped_value_loss=False),
    PPOSection(optimizer="adamw", num_learning_epochs=2, num_mini_batches=1),
]


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("ppo", GRAPH_CASES, ids=["adaptive", "fixed-normalized", "adamw-one-minibatch"])
def test_on_cuda_the_graphed_update_equals_the_eager_one(ppo):
    """Update 1 eager (the warm-up), 2 captures and replays, 3 and 4 replay: the same rate, losses and parameters
    as the eager device update from the same state, rollout and seeds."""
    eager, graphed = _pair(ppo, on="cuda:0", graphed=True)
    assert graphed.graphed and not eager.graphed
    graphs = []
    for seed in (1, 2, 3, 4):
        # rsl-rl's compute_returns assigns a new advantages tensor at every rollout (the storage is shared)
        graphed.storage.advantages = graphed.storage.advantages.clone()
        _assert_same(eager, graphed, (_update(eager, seed), _update(graphed, seed)), scale=10.0)
        graphs.append(graphed._graph)
    assert graphs[0] is None and graphs[1] is not None and graphs[3] is graphs[1]


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_on_cuda_the_graphed_update_follows_a_load():
    """A checkpoint loaded after the capture replaces Adam's state tensors: the next update runs eagerly on them,
    the one after captures anew, and both still equal the eager update's (which loads the same checkpoint). A
    rollback: the checkpoint is one update old, so a graph on the replaced tensors would go astray."""
    eager, graphed = _pair(PPOSection(desired_kl=0.05), on="cuda:0", graphed=True)
    for seed in (1, 2):
        _update(eager, seed), _update(graphed, seed)
    buffer = io.BytesIO()
    torch.save(eager.save(), buffer)
    for seed in (3,):
        _update(eager, seed), _update(graphed, seed)
    captured = graphed._graph
    assert captured is not None
    for alg in (eager, graphed):
        buffer.seek(0)
        alg.load(torch.load(buffer, weights_only=False), None, strict=True)
    for seed in (4, 5, 6):
        _assert_same(eager, graphed, (_update(eager, seed), _update(graphed, seed)), scale=10.0)
    assert graphed._graph is not None and graphed._graph is not captured


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_on_cuda_the_graphed_update_syncs_per_update_not_per_minibatch():
    """After the capture an update of 1 minibatch and one of 5 x 4 replays sync equally often, and no more often
    than the eager device update does."""
    counts = {}
    for epochs, batches in ((1, 1), (5, 4)):
        eager, graphed = _pair(
            PPOSection(num_learning_epochs=epochs, num_mini_batches=batches), on="cuda:0", graphed=True
        )
        for seed in (0, 1):  # the warm-up, then the capture
            _update(eager, seed), _update(graphed, seed)
        assert graphed._graph is not None
        counts[epochs * batches] = _cuda_syncs(eager), _cuda_syncs(graphed)
    assert counts[20][1] == counts[1][1] >= 1, counts
    assert counts[20][1] <= counts[20][0], counts


def test_a_run_resumes_across_a_switch_of_the_update(tmp_path, monkeypatch):
    """A run of rsl-rl's update resumed with ours, then with rsl-rl's again (``config.json`` edited in between):
    each resume restores the learning rate and Adam's state from the other's checkpoint."""
    config = write_tiny_config(tmp_path, max_iterations=2)
    config.write_text(config.read_text() + "\n[ppo]\ndevice_schedule = false\n")
    run = tmp_path / "run"
    run_cli(["train", "--config", config, "--run-dir", run, *factory_args(FAKE_ENV_FACTORY)])
    seen = []
    original = ManyQuadRunner.load

    def load(self, *args, **kwargs):
        infos = original(self, *args, **kwargs)
        steps = [s["step"].item() for s in self.alg.optimizer.state_dict()["state"].values()]
        seen.append((type(self.alg), self.alg.learning_rate, steps))
        return infos

    monkeypatch.setattr(ManyQuadRunner, "load", load)
    for device_schedule, done in ((True, 3), (False, 4)):
        resolved = json.loads((run / RESOLVED_CONFIG).read_text())
        resolved["train_config"]["ppo"]["device_schedule"] = device_schedule
        (run / RESOLVED_CONFIG).write_text(json.dumps(resolved))
        before = torch.load(run / f"model_{done - 1}.pt", weights_only=False)
        run_cli(["train", "--resume", run, "--max-iterations", 1, *factory_args(FAKE_ENV_FACTORY)])
        kind, learning_rate, steps = seen.pop()
        assert (kind is DevicePPO) == device_schedule
        assert learning_rate == before["infos"]["learning_rate"]
        assert steps == [(done - 1) * 5 * 4] * len(steps)  # iterations x 5 epochs x 4 minibatches
        after = torch.load(run / f"model_{done}.pt", weights_only=False)
        assert after["iter"] == done and isinstance(after["infos"]["learning_rate"], float)
        assert all(isinstance(g["lr"], float) for g in after["optimizer_state_dict"]["param_groups"])
