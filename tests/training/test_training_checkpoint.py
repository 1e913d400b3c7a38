"""Atomic checkpoint files and the latest pointer (no env, no training)."""

import json

import pytest
import torch

from manyquad.training.checkpoint import (
    LATEST_POINTER,
    atomic_write,
    latest_checkpoint,
    list_checkpoints,
    remove_partial_files,
    save_checkpoint,
)


def test_save_checkpoint_writes_the_file_then_the_pointer(tmp_path):
    path = save_checkpoint(tmp_path, {"iter": 7, "w": torch.arange(3)}, 7)
    assert path == tmp_path / "model_7.pt"
    assert torch.load(path, weights_only=False)["iter"] == 7
    assert json.loads((tmp_path / LATEST_POINTER).read_text()) == {"checkpoint": "model_7.pt", "iteration": 7}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint_latest.json", "model_7.pt"]


def test_a_failed_write_leaves_the_previous_file_and_no_partial(tmp_path):
    target = tmp_path / "model_1.pt"
    atomic_write(target, lambda f: f.write(b"complete"))

    def dies_half_way(f):
        f.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, dies_half_way)
    assert target.read_bytes() == b"complete"
    assert [p.name for p in tmp_path.iterdir()] == ["model_1.pt"]


def test_latest_is_the_newest_complete_checkpoint(tmp_path):
    assert latest_checkpoint(tmp_path) is None
    for n in (1, 2, 10):
        save_checkpoint(tmp_path, {"iter": n}, n)
    assert latest_checkpoint(tmp_path).name == "model_10.pt"  # numeric, not lexical, order
    # A run killed between the checkpoint and the pointer: the newer file wins.
    (tmp_path / LATEST_POINTER).write_text(json.dumps({"checkpoint": "model_2.pt", "iteration": 2}))
    assert latest_checkpoint(tmp_path).name == "model_10.pt"
    assert [p.name for p in list_checkpoints(tmp_path)] == ["model_1.pt", "model_2.pt", "model_10.pt"]


def test_partial_files_are_never_checkpoints_and_are_removed(tmp_path):
    save_checkpoint(tmp_path, {"iter": 3}, 3)
    partial = tmp_path / ".model_4.pt.x1y2.partial"
    partial.write_bytes(b"\x80\x02 half a pickle")
    assert latest_checkpoint(tmp_path).name == "model_3.pt"
    assert remove_partial_files(tmp_path) == [partial] and not partial.exists()
