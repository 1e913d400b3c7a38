"""Ctrl-C and SIGTERM stop a real training process cleanly: the iteration finishes, a checkpoint is written and
named by ``checkpoint_latest.json``, the process exits 130 / 143 without a traceback, and ``--resume`` goes on."""

import json
import signal
import subprocess
import sys

import pytest
from training_helpers import run_cli, write_tiny_config

from manyquad.training.checkpoint import LATEST_POINTER


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_training_after_the_iteration_with_a_checkpoint(tmp_path, signum, status):
    # save_interval 100: no periodic checkpoint comes before the signal, so the one there is the stop's.
    config = write_tiny_config(tmp_path, max_iterations=100, save_interval=100)
    run = tmp_path / "run"
    argv = [sys.executable, "-u", "-m", "manyquad.cli", "train", "--config", str(config), "--run-dir", str(run)]
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout is not None
    seen = []
    for line in process.stdout:  # wait until training runs: the second iteration's progress line
        seen.append(line)
        if line.startswith("it 2/100"):
            process.send_signal(signum)
            break
    out, err = process.communicate(timeout=300)
    out = "".join(seen) + out
    assert process.returncode == status, out + err
    assert "Traceback" not in err and "Traceback" not in out
    name = signal.Signals(signum).name
    (stop,) = [line for line in out.splitlines() if line.startswith(f"{name} received: stopped after iteration")]
    done = int(stop.split("iteration ")[1].split()[0])
    assert 2 <= done < 100
    assert json.loads((run / LATEST_POINTER).read_text())["checkpoint"] == f"model_{done}.pt"
    assert f"resume with: manyquad train --resume {run}" in out
    resumed = run_cli(["train", "--resume", run, "--max-iterations", 1])
    assert f"iterations {done + 1}..{done + 1}" in resumed and f"it {done + 1}/{done + 1}" in resumed
