"""Training curves of a run folder: the per-robot statistics rsl-rl's writer logged, against samples seen.

``manyquad curves RUN_DIR -o curves.png`` plots, per robot, the mean forward velocity, the fall rate and the
mean time since reset over each iteration's rollout (the env's ``extras["log"]``, TensorBoard tags
``/robot/<name>/<stat>``) against the number of samples collected so far (iteration x samples per update, read
from the run's ``config.json``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from manyquad.training.progress import ROBOT_LOG_PREFIX
from manyquad.training.train import RESOLVED_CONFIG

PLOTTED = (
    ("forward_velocity", "forward velocity [m/s]"),
    ("fall_rate", "falls per control step"),
    ("episode_length", "time since reset [s]"),
)
"""The per-robot statistics plotted, one panel each (side by side), with their axis labels."""

COMMANDED_PLOTTED = (
    ("lin_vel_error", "linear tracking error [m/s]"),
    ("yaw_rate_error", "yaw-rate tracking error [rad/s]"),
    ("fall_rate", "falls per control step"),
    ("episode_length", "time since reset [s]"),
)
"""The panels of a run with velocity commands: there the mean forward velocity averages commands of every
direction to about 0, and how far each robot is from its command says how it learns."""


@dataclass
class RunCurves:
    samples: np.ndarray
    """Samples collected by the end of each logged iteration, shape (iterations,)."""
    robots: dict[str, dict[str, np.ndarray]]
    """robot -> statistic -> value per logged iteration."""


def plotted_statistics(curves: RunCurves) -> tuple[tuple[str, str], ...]:
    """:data:`COMMANDED_PLOTTED` when the run logged tracking errors, else :data:`PLOTTED`."""
    commanded = any("lin_vel_error" in stats for stats in curves.robots.values())
    return COMMANDED_PLOTTED if commanded else PLOTTED


def read_curves(run_dir: str | Path) -> RunCurves:
    """The per-robot curves of ``run_dir`` (all its TensorBoard event files, later values win on a step)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run_dir = Path(run_dir)
    config = run_dir / RESOLVED_CONFIG
    if not config.is_file():
        raise FileNotFoundError(f"{run_dir}: no {RESOLVED_CONFIG} (not a manyquad run folder)")
    samples_per_update = json.loads(config.read_text())["derived"]["samples_per_update"]
    events = sorted(run_dir.glob("events.out.tfevents.*"))
    if not events:
        raise FileNotFoundError(f"{run_dir}: no TensorBoard event files")
    values: dict[str, dict[int, float]] = {}
    for path in events:  # one file per (resumed) training process, in the order written
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            if tag.startswith(ROBOT_LOG_PREFIX):
                values.setdefault(tag, {}).update({e.step: e.value for e in acc.Scalars(tag)})
    if not values:
        raise ValueError(f"{run_dir}: the event files hold no per-robot statistics ({ROBOT_LOG_PREFIX}<name>/...)")
    steps = sorted({s for series in values.values() for s in series})
    robots: dict[str, dict[str, np.ndarray]] = {}
    for tag, series in values.items():
        name, stat = tag[len(ROBOT_LOG_PREFIX) :].split("/", 1)
        robots.setdefault(name, {})[stat] = np.array([series.get(s, np.nan) for s in steps])
    return RunCurves(samples=(np.array(steps) + 1) * samples_per_update, robots=robots)


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Moving mean over the last ``window`` values (fewer at the start), NaN-aware."""
    out = np.empty_like(values, dtype=float)
    for i in range(len(values)):
        chunk = values[max(0, i - window + 1) : i + 1]
        finite = chunk[np.isfinite(chunk)]
        out[i] = finite.mean() if finite.size else np.nan
    return out


def plot_curves(curves: RunCurves, path: str | Path, window: int = 10) -> Path:
    """One column per statistic of :func:`plotted_statistics`, one line per robot, smoothed over ``window``
    iterations."""
    from manyquad.plotting import pyplot, save_figure

    plt = pyplot()
    panels = plotted_statistics(curves)
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 5.2), squeeze=False)
    cmap = plt.get_cmap("tab20")
    for ax, (stat, label) in zip(axes[0], panels, strict=True):
        for i, (name, stats) in enumerate(sorted(curves.robots.items())):
            if stat in stats:
                ax.plot(curves.samples / 1e6, smooth(stats[stat], window), color=cmap(i % 20), lw=1.2, label=name)
        ax.set_xlabel("samples [millions]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=8, fontsize=8, frameon=False)
    fig.suptitle(f"training curves per robot (moving mean over {window} iterations)")
    fig.tight_layout(rect=(0.0, 0.1, 1.0, 1.0))  # room below for the legend
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


class Compared(NamedTuple):
    """How :func:`plot_comparison` shows one statistic."""

    title: str
    """What it is, in words (the plot's title, the command's summary)."""
    axis_label: str
    worst: str
    """What the dashed line is: the worst robot, picked over the robots by ``pick``."""
    pick: Callable[..., np.ndarray]


COMPARED = {
    "forward_velocity": Compared("forward velocity", "forward velocity [m/s]", "slowest", np.nanmin),
    "lin_vel_error": Compared("linear tracking error", "linear tracking error [m/s]", "worst", np.nanmax),
}
"""The statistics :func:`plot_comparison` compares: the forward velocity for the paper's task, the tracking error
for runs with velocity commands."""


def compared_statistic(runs: dict[str, RunCurves]) -> str:
    """``lin_vel_error`` if every run logged it (runs with velocity commands), ``forward_velocity`` if none did;
    ``ValueError`` naming the runs for a mix (a forward velocity and a tracking error do not share an axis)."""
    commanded = {label: plotted_statistics(curves) is COMMANDED_PLOTTED for label, curves in runs.items()}
    if all(commanded.values()):
        return "lin_vel_error"
    if not any(commanded.values()):
        return "forward_velocity"
    with_commands = ", ".join(label for label, c in commanded.items() if c)
    without = ", ".join(label for label, c in commanded.items() if not c)
    raise ValueError(f"cannot compare runs with velocity commands ({with_commands}) and without ({without})")


def robot_spread(curves: RunCurves, stat: str, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per logged iteration, the smoothed ``stat`` (a key of :data:`COMPARED`) averaged over the robots and its
    worst over them (the slowest robot's velocity, the largest tracking error)."""
    per_robot = np.stack([smooth(s[stat], window) for s in curves.robots.values()])
    return np.nanmean(per_robot, axis=0), COMPARED[stat].pick(per_robot, axis=0)


def plot_comparison(runs: dict[str, RunCurves], path: str | Path, window: int = 10) -> Path:
    """One line pair per run: the mean over the robots (solid) and the worst robot (dashed) of the forward velocity,
    or of the linear tracking error for runs with velocity commands (:func:`compared_statistic`)."""
    from manyquad.plotting import pyplot, save_figure

    stat = compared_statistic(runs)
    shown = COMPARED[stat]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.8))
    for i, (label, curves) in enumerate(runs.items()):
        mean, extreme = robot_spread(curves, stat, window)
        color = plt.get_cmap("tab10")(i % 10)
        ax.plot(curves.samples / 1e6, mean, color=color, lw=1.6, label=f"{label}: mean over robots")
        ax.plot(curves.samples / 1e6, extreme, color=color, lw=1.0, ls="--", label=f"{label}: {shown.worst} robot")
    ax.set_xlabel("samples [millions]")
    ax.set_ylabel(shown.axis_label)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"training {shown.title} (moving mean over {window} iterations)")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
