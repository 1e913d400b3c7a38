"""Training phases: a curriculum inside one run, so that a policy that needs one retrains in one command.

A config's ``[[phases]]`` each start at a fraction of the run's iterations and change, from there on, PPO's
entropy coefficient and the reward's weights. Phases are cumulative (each lays its changes over the one before)
and switch at iteration boundaries: the runner sets ``alg.entropy_coef`` and calls the env's ``set_reward``.
A resumed run starts in the phase of its iteration, so stopping and resuming does not change the schedule.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from manyquad.envs.config import RewardConfig


@dataclass(kw_only=True)
class PhaseSection:
    """One phase of ``[[phases]]``: from ``start`` (a fraction of the run's iterations) on, these values."""

    start: float
    """Fraction of the run's iterations at which the phase begins, in (0, 1)."""
    entropy_coef: float | None = None
    """PPO's entropy bonus from here on (unset: the previous phase's)."""
    reward: dict[str, float] = field(default_factory=dict)
    """``[env.reward]`` weights from here on, by their config names (e.g. ``lin_vel_abs_error_weight``)."""


@dataclass(frozen=True)
class PhaseValues:
    """What a phase sets: the entropy coefficient and the whole reward config."""

    index: int
    """0: the config's own values, before the first phase; i: after the i-th phase began."""
    entropy_coef: float
    reward: RewardConfig


def phase_values(phases: tuple[PhaseSection, ...], entropy_coef: float, reward: RewardConfig) -> list[PhaseValues]:
    """The values of each phase, the config's own first: phases laid one over the other in order."""
    values = [PhaseValues(0, entropy_coef, reward)]
    for i, phase in enumerate(phases, start=1):
        last = values[-1]
        values.append(
            PhaseValues(
                i,
                last.entropy_coef if phase.entropy_coef is None else phase.entropy_coef,
                dataclasses.replace(last.reward, **phase.reward),  # type: ignore[arg-type]  # weights only
            )
        )
    return values


def phase_start_iterations(phases: tuple[PhaseSection, ...], max_iterations: int) -> list[int]:
    """The iteration (completed iterations, 0-based) at which each phase begins."""
    return [math.ceil(phase.start * max_iterations) for phase in phases]


def phase_at(iteration: int, starts: list[int]) -> int:
    """The phase in force once ``iteration`` iterations are done (0: before the first phase)."""
    return sum(iteration >= start for start in starts)
