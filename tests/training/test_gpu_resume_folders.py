"""The GPU runs committed under train/gpu/resume/ (to go on in a later session): each must resume as it is."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from manyquad.training.checkpoint import LATEST_POINTER
from manyquad.training.train import load_run_config, resumable_checkpoint

RESUME_DIR = Path(__file__).resolve().parents[2] / "train" / "gpu" / "resume"
RUNS = sorted(p for p in RESUME_DIR.glob("*") if p.is_dir())


@pytest.mark.parametrize("run_dir", RUNS, ids=lambda p: p.name)
def test_a_committed_gpu_run_resumes_from_its_latest_checkpoint(run_dir):
    pointer = json.loads((run_dir / LATEST_POINTER).read_text())
    checkpoint, saved = resumable_checkpoint(run_dir)
    assert checkpoint.name == pointer["checkpoint"], "the newest readable checkpoint is the one the pointer names"
    assert saved["iter"] == pointer["iteration"]
    assert "optimizer_state_dict" in saved, "a resume needs the optimizer's moments (the actor alone loses them)"
    cfg = load_run_config(run_dir)
    assert cfg.name == run_dir.name and cfg.env.device.startswith("cuda")
    total = json.loads((run_dir / "config.json").read_text())["derived"]["max_iterations"]
    assert pointer["iteration"] < total, "a finished run belongs under policies/, not here"
