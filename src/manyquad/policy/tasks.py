"""The tasks: a few named trainings, each one config ``train/configs/<task>.toml`` and one shipped policy
``policies/<task>.pt`` (with its run's ``.config.json``), a purpose, and a goal that the shipped policy is measured
against (``manyquad goal <task>``, recorded beside the policy as ``policies/<task>.goal.json``).

Wherever a command takes ``--checkpoint``, a task's name stands for its shipped policy (:func:`resolve_checkpoint`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manyquad.errors import ManyquadError

SOURCE_ROOT = Path(__file__).resolve().parents[3]
"""The source tree (an editable install): ``policies/`` and ``train/configs/`` are looked up here after ``./``."""


class TaskError(ManyquadError, ValueError):
    """An unknown task name, or a task whose shipped files are missing."""


@dataclass(frozen=True)
class Task:
    """One named training and its shipped policy."""

    name: str
    purpose: str
    """One line: what the policy does and who it is for."""
    goal: str
    """The goal it is measured against: a name of ``manyquad.evaluation.goals.GOALS``."""
    card: str
    """Where the shipped policy was trained (``NVIDIA H100``, ``2-core CPU``)."""
    wall_clock: str
    """How long its training took there, iterations only (``13 min``)."""
    note: str = ""
    """Anything a user must know about the shipped policy (e.g. that it came from another recipe)."""

    @property
    def config_path(self) -> Path:
        return shipped_file(Path("train") / "configs" / f"{self.name}.toml")

    @property
    def policy_path(self) -> Path:
        return shipped_file(Path("policies") / f"{self.name}.pt")

    @property
    def goal_record_path(self) -> Path:
        """The shipped policy's measured goal (written by ``manyquad goal <task> --record``)."""
        return self.policy_path.with_suffix(".goal.json")

    @property
    def retrain_command(self) -> str:
        device = " --device cpu" if self.card.endswith("CPU") else " --device cuda:0"
        return f"manyquad train --config {self.name}{device}"

    def policy_config(self) -> dict[str, Any]:
        """The shipped policy's run config (``policies/<task>.config.json``)."""
        path = self.policy_path.with_suffix(".config.json")
        try:
            return json.loads(path.read_text())
        except FileNotFoundError:
            raise TaskError(f"{path}: the task {self.name!r} has no shipped policy config") from None

    def goal_record(self) -> dict[str, Any] | None:
        """The recorded goal measurement of the shipped policy, or None if none was recorded."""
        try:
            return json.loads(self.goal_record_path.read_text())
        except FileNotFoundError:
            return None


def shipped_file(relative: Path) -> Path:
    """``./relative`` if it exists, else the source tree's (where an editable install keeps the shipped files and
    the docs)."""
    return relative if relative.exists() else SOURCE_ROOT / relative


TASKS: dict[str, Task] = {
    task.name: task
    for task in (
        Task(
            name="forward",
            purpose="headline: all 16 robots walk forward at the paper's velocity, heading observed",
            goal="forward",
            card="NVIDIA H100",
            wall_clock="13 min (partly beside another run)",
        ),
        Task(
            name="paper",
            purpose="the paper's experiment as the paper has it: its observation, networks, PPO and samples",
            goal="forward",
            card="NVIDIA H200",
            wall_clock="13 min",
        ),
        Task(
            name="forward_fast",
            purpose=(
                "the headline in 6 minutes from a fresh GPU machine: 16384 envs x 12 steps, the legs' phases"
                " coupled towards a trot"
            ),
            goal="forward",
            card="NVIDIA H200",
            wall_clock="5.7 min on a fresh machine",
        ),
        Task(
            name="velocity",
            purpose="joystick: v_x, v_y and yaw-rate commands for all 16 robots, standing at a zero command",
            goal="tracking",
            card="NVIDIA H100 + H200",
            wall_clock="about 40 min over four runs",
            note=(
                "shipped from a chain of four runs, 1.2e9 samples in all; the config's one run (5e8 samples,"
                " 15.4 min of training on an H200) meets the goal on 15 of 16"
            ),
        ),
        Task(
            name="robust",
            purpose=(
                "joystick for a real robot: the velocity task trained under random friction, base mass, motor"
                " strength, PD gains, 0-20 ms of latency, sensor noise and pushes"
            ),
            goal="tracking",
            card="NVIDIA H100",
            wall_clock="14.7 min",
        ),
        Task(
            name="smooth",
            purpose="smooth CPG commands: low-pass filtered frequency and amplitude, for hardware that feels jumps",
            goal="smooth",
            card="NVIDIA H100",
            wall_clock="not timed (a shared card)",
        ),
        Task(
            name="heldout",
            purpose="the paper's held-out test: trained on 13 robots, walks HyQ, Dog3 and B1 it never saw",
            goal="heldout",
            card="NVIDIA H100",
            wall_clock="3.8 min",
        ),
        Task(
            name="hardware",
            purpose="the paper's hardware policy (v_max 1 m/s) for all 16 robots; A1 carries 15 kg",
            goal="payload",
            card="NVIDIA H100",
            wall_clock="7.5 min (beside another run)",
        ),
        Task(
            name="cpu",
            purpose="the headline's setup trained on a 2-core CPU, no GPU needed",
            goal="forward",
            card="2-core CPU",
            wall_clock="about 1 h (2 processes)",
        ),
    )
}
"""Every task by name, in the order of the README's table."""

HEADLINE = "forward"
"""The task ``make train`` trains and the README leads with."""


def get_task(name: str) -> Task:
    """The task called ``name``; a TaskError naming the tasks otherwise."""
    try:
        return TASKS[name]
    except KeyError:
        raise TaskError(f"no task {name!r} (tasks: {', '.join(TASKS)})") from None


def resolve_checkpoint(text: str | Path) -> Path:
    """A checkpoint argument: a task's name stands for its shipped policy, anything else is a path."""
    if isinstance(text, str) and text in TASKS and not Path(text).exists():
        return TASKS[text].policy_path
    return Path(text)
