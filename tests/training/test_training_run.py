"""``manyquad train``: ``quick`` trains and checkpoints; ``--resume`` restores iteration, learning rate, optimizer."""

import json
import re
import shutil
from types import SimpleNamespace

import pytest
import torch
from training_helpers import factory_args, run_cli, write_tiny_config

from manyquad.errors import ManyquadError
from manyquad.training.checkpoint import LATEST_POINTER, list_checkpoints
from manyquad.training.interrupt import StopRequest
from manyquad.training.runner import ManyQuadRunner
from manyquad.training.train import RESOLVED_CONFIG, load_run_config

PROGRESS = re.compile(
    r"^it (\d+)/(\d+) \| [\d,]+ samples/s \| trained \d+\.\d s \| ETA \d+:\d\d:\d\d \| "
    r"reward/step [+-]\d+\.\d+ episode \S+ \| "
    r"lr \S+ \| v_x\[m/s\] (.*)$"
)


def _progress(out: str) -> list[tuple[int, int, dict[str, float]]]:
    rows = []
    for line in out.splitlines():
        if match := PROGRESS.match(line):
            tokens = match.group(3).split()
            robots = {name: float(v) for name, v in zip(tokens[::2], tokens[1::2], strict=True)}
            rows.append((int(match.group(1)), int(match.group(2)), robots))
    return rows


def _spy_on_load(monkeypatch) -> list[dict]:
    """Record the runner's state right after ``load`` (before any further training)."""
    seen = []
    original = ManyQuadRunner.load

    def load(self, *args, **kwargs):
        infos = original(self, *args, **kwargs)
        seen.append(
            {
                "iterations": self.iterations_done,
                "alg_lr": self.alg.learning_rate,
                "group_lrs": [float(g["lr"]) for g in self.alg.optimizer.param_groups],  # DevicePPO's: a tensor
                "actor": {k: v.clone() for k, v in self.alg.actor.state_dict().items()},
                "adam_step": [s["step"].item() for s in self.alg.optimizer.state_dict()["state"].values()],
            }
        )
        return infos

    monkeypatch.setattr(ManyQuadRunner, "load", load)
    return seen


def test_quick_trains_two_iterations_and_writes_a_checkpoint(quick_run):
    run, out = quick_run
    assert [p.name for p in list_checkpoints(run)] == ["model_2.pt"]  # save_interval 10 > 2: only the last one
    assert json.loads((run / LATEST_POINTER).read_text()) == {"checkpoint": "model_2.pt", "iteration": 2}
    state = torch.load(run / "model_2.pt", weights_only=False)
    assert state["iter"] == 2 and state["infos"]["iterations"] == 2
    assert {"actor_state_dict", "critic_state_dict", "optimizer_state_dict"} <= set(state)
    infos = state["infos"]
    assert infos["train_config"]["name"] == "quick" and infos["num_actions"] == 8
    assert infos["rsl_rl_cfg"]["actor"]["hidden_dims"] == [512, 256, 128]
    assert load_run_config(run).name == "quick" and (run / RESOLVED_CONFIG).exists()
    progress = _progress(out)
    assert [(it, total) for it, total, _ in progress] == [(1, 2), (2, 2)], out
    for _, _, robots in progress:
        assert set(robots) == set(infos["robot_names"]) and len(robots) == 16
    assert list(run.glob("events.out.tfevents.*")), "no TensorBoard log"
    (clock,) = [line for line in out.splitlines() if line.startswith("wall-clock")]
    match = re.match(
        r"wall-clock (\S+) s: set-up (\S+) s \(env (\S+) s\), first iteration (\S+) s,"
        r" 1 more in (\S+) s \([\d,]+ samples/s\)",
        clock,
    )
    assert match, clock
    total, set_up, env, first, rest = map(float, match.groups())
    assert 0 <= env <= set_up and first > 0 and rest > 0 and set_up + first + rest <= total + 0.1, clock


def test_tensorboard_has_per_robot_metrics(quick_run):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run, _ = quick_run
    events = EventAccumulator(str(run))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"/robot/a1/forward_velocity", "/robot/dog3/forward_velocity", "Loss/learning_rate"} <= tags
    assert [e.step for e in events.Scalars("/robot/a1/forward_velocity")] == [0, 1]


def test_resume_restores_iteration_learning_rate_and_optimizer(quick_run, env_factory, tmp_path, monkeypatch):
    run = tmp_path / "run"
    shutil.copytree(quick_run[0], run)
    saved = torch.load(run / "model_2.pt", weights_only=False)
    seen = _spy_on_load(monkeypatch)
    out = run_cli(["train", "--resume", run, "--max-iterations", 1, *factory_args(env_factory)])
    (loaded,) = seen
    assert loaded["iterations"] == saved["iter"] == 2
    assert loaded["alg_lr"] == saved["infos"]["learning_rate"]
    # DevicePPO's Adam reads a float32 copy of the rate
    assert loaded["group_lrs"] == pytest.approx([saved["infos"]["learning_rate"]] * len(loaded["group_lrs"]), rel=1e-7)
    assert all(torch.equal(loaded["actor"][k], v) for k, v in saved["actor_state_dict"].items())
    saved_steps = [s["step"].item() for s in saved["optimizer_state_dict"]["state"].values()]
    assert loaded["adam_step"] == saved_steps and saved_steps[0] == 2 * 5 * 4  # 2 updates x 5 epochs x 4 batches
    assert [(it, total) for it, total, _ in _progress(out)] == [(3, 3)], out
    resumed = torch.load(run / "model_3.pt", weights_only=False)
    assert resumed["iter"] == 3
    assert json.loads((run / LATEST_POINTER).read_text())["checkpoint"] == "model_3.pt"


def test_resume_without_max_iterations_runs_to_the_config_total(env_factory, tmp_path):
    config = write_tiny_config(tmp_path, max_iterations=3, save_interval=2)
    run = tmp_path / "run"
    first = run_cli(["train", "--config", config, "--run-dir", run, "--max-iterations", 1, *factory_args(env_factory)])
    assert [it for it, _, _ in _progress(first)] == [1]
    assert [p.name for p in list_checkpoints(run)] == ["model_1.pt"]  # the last iteration is always saved
    rest = run_cli(["train", "--resume", run, *factory_args(env_factory)])
    assert [(it, total) for it, total, _ in _progress(rest)] == [(2, 3), (3, 3)]
    assert [p.name for p in list_checkpoints(run)] == ["model_1.pt", "model_2.pt", "model_3.pt"]
    assert "nothing to do" in run_cli(["train", "--resume", run, *factory_args(env_factory)])


def test_a_new_run_refuses_a_folder_with_checkpoints(quick_run, env_factory, capsys):
    from manyquad.cli import main

    code = main(["train", "--config", "experiments/quick", "--run-dir", str(quick_run[0]), *factory_args(env_factory)])
    assert code == 2 and "--resume" in capsys.readouterr().err


def _no_runner() -> SimpleNamespace:
    """What the CLI reads of the runner a stubbed ``train`` returns: no stop was requested."""
    return SimpleNamespace(stop_request=StopRequest())


def test_auto_without_cuda_says_it_runs_a_smoke_run_of_the_cpu_task(monkeypatch, tmp_path):
    from manyquad.cli import training as commands
    from manyquad.training import train

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    calls = []
    monkeypatch.setattr(train, "train", lambda cfg, run_dir, **kw: calls.append((cfg, run_dir, kw)) or _no_runner())
    monkeypatch.chdir(tmp_path)
    out = run_cli(["train", "--auto"])
    assert commands.NO_CUDA_MESSAGE.format(minutes=5) in out
    ((cfg, run_dir, kw),) = calls
    assert cfg.name == "cpu" and cfg.env.device == "cpu" and run_dir.parent.name == "runs"
    assert kw["time_limit_s"] == commands.SMOKE_SECONDS == 300.0


def test_auto_with_cuda_trains_the_headline_task(monkeypatch, tmp_path):
    from manyquad.training import train

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    calls = []
    monkeypatch.setattr(train, "train", lambda cfg, run_dir, **kw: calls.append((cfg, kw)) or _no_runner())
    monkeypatch.chdir(tmp_path)
    run_cli(["train", "--auto"])
    ((cfg, kw),) = calls
    assert cfg.name == "forward" and cfg.env.device == "cuda:0" and kw["time_limit_s"] is None


def test_a_cuda_config_without_cuda_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ManyquadError, match=r"paper runs on cuda:0, but torch sees no CUDA device \(--device cpu\)"):
        run_cli(["--debug", "train", "--config", "paper"])


def test_seed_overrides_the_configs_seed(monkeypatch, tmp_path):
    from manyquad.training import train

    calls = []
    monkeypatch.setattr(train, "train", lambda cfg, run_dir, **kw: calls.append(cfg) or _no_runner())
    run_cli(["train", "--config", "experiments/quick", "--seed", "7", "--run-dir", tmp_path / "run"])
    assert calls[0].env.seed == 7 and calls[0].name == "quick"
    with pytest.raises(ManyquadError, match="--seed is for new runs"):
        run_cli(["--debug", "train", "--resume", tmp_path / "run", "--seed", "3"])
