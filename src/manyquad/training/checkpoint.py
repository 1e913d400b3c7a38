"""Checkpoint files of a run folder, written atomically, and the ``checkpoint_latest.json`` pointer.

A checkpoint ``model_<n>.pt`` holds the state after ``n`` completed PPO iterations. Every file is written to a
temporary name in the same folder, flushed and fsynced, then renamed over its final name (``os.replace`` is atomic
on POSIX), and the folder is fsynced: a reader, or a run killed at any instant, sees either the previous complete
file or the new complete file, never a partial one. The pointer is replaced the same way, after the checkpoint.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from manyquad.files import TEMP_SUFFIX, atomic_write

CHECKPOINT_PATTERN = re.compile(r"model_(\d+)\.pt")
"""Checkpoint file names; the number is the count of completed iterations."""
LATEST_POINTER = "checkpoint_latest.json"
"""Names the last complete checkpoint of a run: ``{"checkpoint": "model_<n>.pt", "iteration": n}``."""


def checkpoint_path(run_dir: str | Path, iterations_done: int) -> Path:
    """``run_dir/model_<iterations_done>.pt``."""
    return Path(run_dir) / f"model_{iterations_done}.pt"


def save_checkpoint(run_dir: str | Path, state: dict[str, Any], iterations_done: int) -> Path:
    """Write ``model_<iterations_done>.pt`` (``torch.save`` of ``state``), then point the latest pointer at it."""
    import torch

    path = atomic_write(checkpoint_path(run_dir, iterations_done), lambda f: torch.save(state, f))
    pointer = json.dumps({"checkpoint": path.name, "iteration": iterations_done}).encode()
    atomic_write(Path(run_dir) / LATEST_POINTER, lambda f: f.write(pointer))
    return path


def checkpoint_iteration(path: str | Path) -> int:
    """The number of completed iterations in a checkpoint's file name."""
    match = CHECKPOINT_PATTERN.fullmatch(Path(path).name)
    if match is None:
        raise ValueError(f"{path}: not a checkpoint name (model_<n>.pt)")
    return int(match.group(1))


def list_checkpoints(run_dir: str | Path) -> list[Path]:
    """The run's checkpoint files, oldest first."""
    paths = [p for p in Path(run_dir).iterdir() if CHECKPOINT_PATTERN.fullmatch(p.name)]
    return sorted(paths, key=checkpoint_iteration)


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """The last complete checkpoint: the pointer's, or a newer file if the run died between the file and the pointer."""
    run_dir = Path(run_dir)
    candidates = list_checkpoints(run_dir)
    pointer = run_dir / LATEST_POINTER
    if pointer.exists():
        named = run_dir / json.loads(pointer.read_text())["checkpoint"]
        if named.exists():
            candidates.append(named)
    return max(candidates, key=checkpoint_iteration, default=None)


def remove_partial_files(run_dir: str | Path) -> list[Path]:
    """Delete temporary files a killed run left behind; return their paths."""
    stale = [p for p in Path(run_dir).iterdir() if p.name.startswith(".") and p.name.endswith(TEMP_SUFFIX)]
    for path in stale:
        path.unlink(missing_ok=True)
    return stale
