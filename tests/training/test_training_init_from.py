"""``manyquad train --init-from CHECKPOINT``: a new run starts from another policy's weights (fine-tuning); the
optimizer, learning rate and iteration count start fresh, the source is recorded, and a policy of other sizes or a
resume is refused by name."""

import json
import shutil
from pathlib import Path

import pytest
import torch
from training_helpers import factory_args, run_cli

from manyquad.cli import main
from manyquad.errors import ManyquadError
from manyquad.training import train as train_module
from manyquad.training.checkpoint import list_checkpoints
from manyquad.training.train import RESOLVED_CONFIG

POLICIES = Path(__file__).resolve().parents[2] / "policies"


def _spy_on_start(monkeypatch) -> list[dict]:
    """The runner's actor and critic right after ``--init-from`` loaded them (before any update)."""
    seen = []
    original = train_module._start_from_policy

    def start(runner, state, source):
        original(runner, state, source)
        seen.append(
            {
                "actor": {k: v.clone() for k, v in runner.alg.actor.state_dict().items()},
                "critic": {k: v.clone() for k, v in runner.alg.critic.state_dict().items()},
                "iterations": runner.iterations_done,
            }
        )

    monkeypatch.setattr(train_module, "_start_from_policy", start)
    return seen


def test_a_new_run_starts_from_a_run_checkpoint_s_actor_and_critic(quick_run, env_factory, tmp_path, monkeypatch):
    source = quick_run[0] / "model_2.pt"
    saved = torch.load(source, weights_only=False)
    seen = _spy_on_start(monkeypatch)
    run = tmp_path / "tuned"
    argv = ["train", "--config", "experiments/quick", "--run-dir", run, "--init-from", source, "--max-iterations", 1]
    out = run_cli(argv + factory_args(env_factory))
    (start,) = seen
    assert start["iterations"] == 0 and f"started from {source}: its actor and critic" in out
    assert all(torch.equal(start["actor"][k], v) for k, v in saved["actor_state_dict"].items())
    assert all(torch.equal(start["critic"][k], v) for k, v in saved["critic_state_dict"].items())
    assert [p.name for p in list_checkpoints(run)] == ["model_1.pt"]  # its own count, from 0
    tuned = torch.load(run / "model_1.pt", weights_only=False)
    assert tuned["infos"]["init_from"] == str(source)
    assert json.loads((run / RESOLVED_CONFIG).read_text())["derived"]["init_from"] == str(source)
    steps = [s["step"].item() for s in tuned["optimizer_state_dict"]["state"].values()]
    assert steps[0] == 1 * 5 * 4  # a fresh optimizer: one update (5 epochs x 4 minibatches), not the source's 2 more


def test_a_committed_policy_gives_the_actor_and_a_fresh_critic(env_factory, tmp_path, monkeypatch):
    if env_factory is not None:
        pytest.skip("the committed policy fits the real env's observation only")
    seen = _spy_on_start(monkeypatch)
    policy = POLICIES / "cpu.pt"
    argv = [
        "train",
        "--config",
        "experiments/quick",
        "--run-dir",
        tmp_path / "run",
        "--init-from",
        policy,
        "--max-iterations",
        1,
    ]
    out = run_cli(argv)
    assert "no critic in the file: the critic starts fresh" in out
    saved = torch.load(policy, weights_only=False)
    assert all(torch.equal(seen[0]["actor"][k], v) for k, v in saved["actor_state_dict"].items())


def test_init_from_a_policy_of_other_sizes_or_with_resume_is_refused(quick_run, env_factory, tmp_path):
    if env_factory is not None:
        pytest.skip("sizes are the real env's")
    omni = POLICIES / "velocity.pt"
    with pytest.raises(
        ManyquadError, match=rf"{omni}: trained on 64 observations and 16 actions, this env gives 55 and 8"
    ):
        main(
            [
                "--debug",
                "train",
                "--config",
                "experiments/quick",
                "--run-dir",
                str(tmp_path / "a"),
                "--init-from",
                str(omni),
            ]
        )
    run = tmp_path / "b"
    shutil.copytree(quick_run[0], run)
    with pytest.raises(ManyquadError, match="--init-from starts a new run"):
        main(["--debug", "train", "--resume", str(run), "--init-from", str(quick_run[0] / "model_2.pt")])
    missing = tmp_path / "none.pt"
    with pytest.raises(ManyquadError, match=rf"{missing}: no such checkpoint file"):
        main(
            [
                "--debug",
                "train",
                "--config",
                "experiments/quick",
                "--run-dir",
                str(tmp_path / "c"),
                "--init-from",
                str(missing),
            ]
        )
    assert not (tmp_path / "c" / RESOLVED_CONFIG).exists()  # refused before the run folder was written


def test_critic_warmup_trains_the_critic_only_then_both(env_factory, tmp_path, monkeypatch):
    """``--critic-warmup 2``: the first two updates leave the loaded actor's parameters bit-equal (its observation
    normalizer, a buffer, keeps counting) and the learning rate at the config's, while the fresh critic learns; the
    third update trains the actor again, from the learning rate the source's run ended at."""
    if env_factory is not None:
        pytest.skip("the committed policy fits the real env's observation only")
    after_update = []
    original = train_module.warm_up_critic_first

    def spy(alg, iterations, actor_learning_rate):
        original(alg, iterations, actor_learning_rate)
        update = alg.update

        def update_and_record():
            learning_rate = alg.learning_rate
            out = update()
            after_update.append(
                {
                    "actor": {k: v.detach().clone() for k, v in alg.actor.named_parameters()},
                    "critic": {k: v.detach().clone() for k, v in alg.critic.named_parameters()},
                    "learning_rate": alg.learning_rate,
                    "learning_rate_before": learning_rate,
                    "actor_trainable": all(p.requires_grad for p in alg.actor.parameters()),
                }
            )
            return out

        alg.update = update_and_record

    monkeypatch.setattr(train_module, "warm_up_critic_first", spy)
    seen = _spy_on_start(monkeypatch)
    policy = POLICIES / "cpu.pt"
    run = tmp_path / "run"
    argv = [
        "train",
        "--config",
        "experiments/quick",
        "--run-dir",
        run,
        "--init-from",
        policy,
        "--max-iterations",
        3,
        "--critic-warmup",
        2,
    ]
    out = run_cli(argv)
    source_lr = torch.load(policy, weights_only=False)["infos"]["learning_rate"]
    assert "critic warm-up: the first 2 updates train the critic only" in out
    assert f"then the actor learns from learning rate {source_lr:.3e}, the source's last" in out
    loaded = seen[0]  # state dicts: the parameters and the normalizers' buffers
    first, second, third = after_update
    for frozen in (first, second):
        assert all(torch.equal(v, loaded["actor"][k]) for k, v in frozen["actor"].items())
        assert (
            frozen["learning_rate_before"] == 1.0e-3
        )  # experiments/quick.toml's, not moved by the zero KL of a frozen actor
        assert frozen["actor_trainable"]  # given back after each update
    assert not all(torch.equal(v, loaded["critic"][k]) for k, v in first["critic"].items())
    assert not all(torch.equal(v, first["critic"][k]) for k, v in second["critic"].items())
    assert not all(torch.equal(v, loaded["actor"][k]) for k, v in third["actor"].items())
    assert first["learning_rate"] == 1.0e-3
    assert third["learning_rate_before"] == pytest.approx(source_lr) and source_lr != 1.0e-3
    assert torch.load(run / "model_3.pt", weights_only=False)["infos"]["critic_warmup_iterations"] == 2


def test_critic_warmup_without_init_from_is_refused(tmp_path):
    with pytest.raises(ManyquadError, match="--critic-warmup is for a run started with --init-from"):
        main(
            [
                "--debug",
                "train",
                "--config",
                "experiments/quick",
                "--run-dir",
                str(tmp_path / "a"),
                "--critic-warmup",
                "3",
            ]
        )
