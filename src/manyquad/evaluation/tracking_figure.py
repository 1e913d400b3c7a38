"""The figures of a commanded run (PNG): per robot, commanded and measured v_x, v_y and yaw rate over time
(:func:`plot_tracking`), and each leg's CPG frequency and amplitude over time (:func:`plot_cpg`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from manyquad.control.constants import LEG_NAMES
from manyquad.evaluation.tracking import CommandRun
from manyquad.plotting import pyplot, save_figure

QUANTITIES = (("v_x [m/s]", 0), ("v_y [m/s]", 1), ("yaw rate [rad/s]", 2))
"""Column title and command component of each panel."""
SMOOTH_S = 0.5
"""Window of the moving mean drawn over the measured velocity [s] (the gait makes it oscillate within a stride)."""


def _moving_mean(x: np.ndarray, window: int) -> np.ndarray:
    if window <= 1 or x.size < window:
        return x
    kernel = np.ones(window) / window
    padded = np.concatenate([np.full(window - 1, x[0]), x])
    return np.convolve(padded, kernel, mode="valid")


def plot_tracking(run: CommandRun, path: str | Path, title: str = "") -> Path:
    """One row per robot (its first env), three panels: the command (black) and the measured velocity (thin: each
    control step; bold: its moving mean over :data:`SMOOTH_S`); a fall is a red line. Returns the path."""
    plt = pyplot()
    robots = run.robots
    fig, axes = plt.subplots(
        len(robots), 3, figsize=(13, 1.7 * len(robots) + 0.8), sharex=True, squeeze=False, layout="constrained"
    )
    t = run.time_s
    window = max(1, round(SMOOTH_S / run.control_dt))
    for row, name in enumerate(robots):
        env = int(np.flatnonzero(run.env_robot == row)[0])
        measured = np.concatenate([run.lin_vel_h[:, env], run.yaw_rate[:, env, None]], axis=1)
        for col, (label, k) in enumerate(QUANTITIES):
            ax = axes[row, col]
            ax.plot(t, measured[:, k], color="tab:blue", lw=0.5, alpha=0.45)
            ax.plot(t, _moving_mean(measured[:, k], window), color="tab:blue", lw=1.5, label="measured")
            ax.step(t, run.command[:, env, k], where="pre", color="black", lw=1.2, label="command")
            _mark_panel(ax, t[run.fell[:, env]], title=label if row == 0 else "", robot=name if col == 0 else "")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    handles.append(Line2D([], [], color="tab:red", lw=1.0))
    labels.append("fall (reset)")
    fig.legend(handles, labels, loc="outside lower center", ncols=3, frameon=False)
    return _save(fig, path, title)


def cpg_figure_path(tracking_path: str | Path) -> Path:
    """Where :func:`plot_cpg` goes beside the tracking figure: ``<stem>_cpg.png``."""
    path = Path(tracking_path)
    return path.with_name(f"{path.stem}_cpg.png")


def plot_cpg(run: CommandRun, path: str | Path, title: str = "") -> Path:
    """One row per robot (its first env), two panels: each leg's oscillator frequency ``omega / 2 pi`` [Hz] and
    amplitude r over time, the policy's CPG commands as the oscillators run them (after any filter); a fall is a
    red line. What a hardware user feels: a policy whose legs jump between frequencies from step to step shows as
    a band, a filtered one as lines. Returns the path."""
    plt = pyplot()
    robots = run.robots
    fig, axes = plt.subplots(
        len(robots), 2, figsize=(11, 1.5 * len(robots) + 0.8), sharex=True, squeeze=False, layout="constrained"
    )
    t = run.time_s
    for row, name in enumerate(robots):
        env = int(np.flatnonzero(run.env_robot == row)[0])
        for col, (label, values) in enumerate(
            (("frequency [Hz]", run.cpg_frequency), ("amplitude r", run.cpg_amplitude))
        ):
            ax = axes[row, col]
            for leg, leg_name in enumerate(LEG_NAMES):
                ax.plot(t, values[:, env, leg], lw=0.8, label=leg_name)
            _mark_panel(ax, t[run.fell[:, env]], title=label if row == 0 else "", robot=name if col == 0 else "")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(LEG_NAMES), frameon=False)
    return _save(fig, path, title)


def _mark_panel(ax, falls_s: np.ndarray, title: str, robot: str) -> None:
    """A panel's falls (red lines at their times [s]), grid, column title and robot name (empty: none)."""
    for when in falls_s:
        ax.axvline(when, color="tab:red", lw=1.0)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    if robot:
        ax.set_ylabel(robot, rotation=0, ha="right", va="center", fontsize=10)


def _save(fig, path: str | Path, title: str) -> Path:
    if title:
        fig.suptitle(title, fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
    pyplot().close(fig)
    return path
