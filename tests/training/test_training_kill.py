"""A run killed with SIGKILL mid-way resumes from its last complete checkpoint; no checkpoint is ever partial."""

import json
import os
import signal
import subprocess
import sys
import time

import torch
from training_helpers import HERE, factory_args, run_cli, write_tiny_config

from manyquad.training.checkpoint import LATEST_POINTER, checkpoint_iteration, latest_checkpoint, list_checkpoints
from manyquad.training.runner import ManyQuadRunner

KILL_AFTER_CHECKPOINTS = 3
START_TIMEOUT_S = 300.0  # a cold Warp kernel cache compiles for a minute or two first


def _load_every_checkpoint(run, seen: dict) -> None:
    """torch.load each checkpoint file not loaded yet (while the writer may be writing the next one)."""
    for path in list_checkpoints(run):
        if path.name not in seen:
            seen[path.name] = torch.load(path, weights_only=False)["iter"]
            assert seen[path.name] == checkpoint_iteration(path)


def test_sigkill_mid_run_resumes_from_the_last_complete_checkpoint(env_factory, tmp_path, monkeypatch):
    config = write_tiny_config(tmp_path, max_iterations=100_000, save_interval=1)
    run = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    env["MANYQUAD_FAKE_ENV_STEP_S"] = "0.002"  # the fake env is otherwise too fast to catch mid-run
    argv = [sys.executable, "-m", "manyquad.cli", "train", "--config", config, "--run-dir", run]
    log = (tmp_path / "train.log").open("w")
    proc = subprocess.Popen([str(a) for a in argv + factory_args(env_factory)], env=env, stdout=log, stderr=log)
    seen: dict[str, int] = {}
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while len(seen) < KILL_AFTER_CHECKPOINTS:
            assert proc.poll() is None, (tmp_path / "train.log").read_text()
            assert time.monotonic() < deadline, "no checkpoints in time:\n" + (tmp_path / "train.log").read_text()
            if run.exists():
                _load_every_checkpoint(run, seen)
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL

    _load_every_checkpoint(run, seen)  # every file the killed run left is complete
    last = latest_checkpoint(run)
    assert checkpoint_iteration(last) == max(seen.values())
    pointer = json.loads((run / LATEST_POINTER).read_text())
    assert pointer["iteration"] in (checkpoint_iteration(last), checkpoint_iteration(last) - 1)

    loaded = []
    original = ManyQuadRunner.load
    monkeypatch.setattr(
        ManyQuadRunner, "load", lambda self, path, *a, **k: loaded.append(path) or original(self, path, *a, **k)
    )
    out = run_cli(["train", "--resume", run, "--max-iterations", 2, *factory_args(env_factory)])
    n = checkpoint_iteration(last)
    assert loaded == [last]
    assert f"it {n + 1}/{n + 2} " in out and f"it {n + 2}/{n + 2} " in out, out
    assert torch.load(run / f"model_{n + 2}.pt", weights_only=False)["iter"] == n + 2
    assert not [p for p in run.iterdir() if p.name.endswith(".partial")]
