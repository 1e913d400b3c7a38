"""The smooth-CPG goal, per robot of an evaluation: smooth CPG commands at the paper's velocity.

A robot meets it when, over the evaluated seconds (after the warm-up), its legs' CPG frequency and amplitude
vary by less than 0.5 Hz and 0.5 (std over steps, legs and envs), it walks at least at the paper's velocity,
and it falls at most once in all its envs. Where the paper's text gives no velocity, its Figure 3 shows about
1.5 m/s, which the goal takes.

The pooled std counts steady differences between legs too (a gait whose hind legs hold 5 Hz and front legs 3.2 Hz
has a pooled std of 0.9 Hz without any change over time). The paper's Figure 3 plots one leg over time, and the
issue is about commands that jump from step to step, so each row also gets ``smooth_goal_over_time``: the same goal
on each leg's std over time (``time_std``, :mod:`manyquad.evaluation.metrics`), and ``smooth_goal_stepped``: the
frequency bound on the rate the oscillators' phases actually advance (``stepping_frequency_hz``, pooled like
``std``), which phase coupling (beyond the paper) makes differ from the commanded frequency: coupled legs with
different commands step at one rate. ``smooth_goal`` stays the strict reading.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from manyquad.evaluation.paper import PAPER_FIGURE3_VELOCITY


@dataclass(frozen=True)
class SmoothGoal:
    """The goal's bounds: stds below ``frequency_std_hz`` [Hz] and ``amplitude_std``, falls at most ``max_falls``."""

    frequency_std_hz: float = 0.5
    amplitude_std: float = 0.5
    max_falls: int = 1
    velocity_without_paper_figure: float = PAPER_FIGURE3_VELOCITY
    """[m/s] for robots whose paper velocity the text does not state (``evaluation.paper``)."""


SMOOTH_GOAL = SmoothGoal()


READINGS = {
    "pooled": ("smooth_goal", "cpg_frequency_hz", "std", "", "std", ""),
    "per_leg": ("smooth_goal_over_time", "cpg_frequency_hz", "time_std", "/leg", "time_std", "/leg"),
    "stepped": ("smooth_goal_stepped", "stepping_frequency_hz", "std", " stepped", "std", ""),
}
"""Reading -> (row key, frequency block, its spread, label; the amplitude's spread, label)."""


def smooth_goal_misses(row: dict[str, Any], goal: SmoothGoal = SMOOTH_GOAL, reading: str = "pooled") -> list[str]:
    """What keeps one robot's summary row (``evaluation.metrics``) from the goal; empty when it meets it.
    ``reading``: ``"pooled"`` (the strict one), ``"per_leg"`` (each leg's std over time) or ``"stepped"`` (the
    phase's rate for the frequency), :data:`READINGS`."""
    if reading not in READINGS:
        raise ValueError(f"smooth-goal reading must be one of {sorted(READINGS)}, got {reading!r}")
    _, frequency, f_spread, f_label, r_spread, r_label = READINGS[reading]
    paper = row["paper_forward_velocity"]
    velocity_goal = goal.velocity_without_paper_figure if paper is None else paper
    misses = []
    if row["forward_velocity"] < velocity_goal:
        misses.append(f"v_x {row['forward_velocity']:.2f} < {velocity_goal:g}")
    if row["falls"] > goal.max_falls:
        misses.append(f"{row['falls']} falls")
    f_std = row[frequency][f_spread]
    if f_std is None:  # no step of the rollout kept a rate (every step a reset)
        misses.append(f"f std{f_label} n/a")
    elif f_std >= goal.frequency_std_hz:
        misses.append(f"f std{f_label} {f_std:.2f}")
    if row["cpg_amplitude"][r_spread] >= goal.amplitude_std:
        misses.append(f"r std{r_label} {row['cpg_amplitude'][r_spread]:.2f}")
    return misses


def _verdict(misses: list[str]) -> str:
    return "yes" if not misses else "no: " + ", ".join(misses)


def with_smooth_goal(rows: Sequence[dict[str, Any]], goal: SmoothGoal = SMOOTH_GOAL) -> list[dict[str, Any]]:
    """The rows with ``smooth_goal``, ``smooth_goal_over_time`` and ``smooth_goal_stepped`` added: ``"yes"`` or what
    it misses (``"no: f std 0.97, 16 falls"``)."""
    return [
        {**row, **{key: _verdict(smooth_goal_misses(row, goal, reading)) for reading, (key, *_) in READINGS.items()}}
        for row in rows
    ]


def _met(rows: Sequence[dict[str, Any]], key: str) -> str:
    met = [row["robot"] for row in rows if row[key] == "yes"]
    return f"{len(met)} of {len(rows)} robots" + (f" ({', '.join(met)})" if met else "")


def smooth_goal_summary(rows: Sequence[dict[str, Any]]) -> str:
    """One line: how many robots meet the goal, and which; then the same per leg over time, and stepped."""
    return (
        f"smooth-CPG goal: {_met(rows, 'smooth_goal')}; "
        f"per leg over time: {_met(rows, 'smooth_goal_over_time')}; "
        f"stepped: {_met(rows, 'smooth_goal_stepped')}"
    )
