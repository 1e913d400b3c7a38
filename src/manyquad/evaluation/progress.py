"""Progress lines for rollouts that take minutes on a CPU (play's goal, the open-loop sweep)."""

from __future__ import annotations

import time
from collections.abc import Callable

Progress = Callable[[str], None]
"""Called with one line of progress."""


class RolloutProgress:
    """Reports ``label``'s rollout of ``steps`` control steps of ``envs`` envs to ``progress`` about every
    ``every_s`` simulated seconds: simulated time, env steps per second of wall-clock time, ETA."""

    def __init__(self, progress: Progress | None, label: str, steps: int, envs: int, control_dt: float, every_s: float):
        self.progress, self.label, self.steps, self.envs, self.control_dt = progress, label, steps, envs, control_dt
        self.every = max(1, round(every_s / control_dt))
        self.start = time.perf_counter()

    def step(self, step: int) -> None:
        """Before control step ``step`` (0-based): a line every ``every_s`` simulated seconds after the first."""
        if self.progress is None or step == 0 or step % self.every:
            return
        self.progress(
            progress_line(self.label, step, self.steps, self.envs, time.perf_counter() - self.start, self.control_dt)
        )


def progress_line(label: str, step: int, steps: int, envs: int, elapsed: float, control_dt: float) -> str:
    """``label: 4.0/20.0 s simulated, 32 envs, 1,234 env steps/s, ETA 12 s`` after ``step`` of ``steps`` control
    steps in ``elapsed`` seconds of wall-clock time."""
    rate = step / max(elapsed, 1e-9)
    return (
        f"{label}: {step * control_dt:.1f}/{steps * control_dt:.1f} s simulated, {envs} envs,"
        f" {rate * envs:,.0f} env steps/s, ETA {(steps - step) / rate:.0f} s"
    )
