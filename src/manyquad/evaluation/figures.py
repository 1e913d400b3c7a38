"""Figures of a rollout (PNG, matplotlib's Agg backend): the paper's Figure 3, gait diagrams, foot trajectories, and
each leg's commanded CPG frequency beside the rate its oscillator actually steps at."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from manyquad.evaluation.metrics import FRONT_RIGHT, phase_rate_hz
from manyquad.evaluation.recorder import Recording
from manyquad.plotting import pyplot, save_figure

LEG_LABELS = ("FL", "FR", "HL", "HR")
ROBOTS_PER_PANEL = 3
"""Figure 3 puts a few robots in each column of panels, as the paper does, so that the lines stay readable."""


def _first_row(rec: Recording, robot: str) -> int:
    return int(rec.rows_of(robot)[0])


def figure3(rec: Recording, path: str | Path) -> Path:
    """Base forward velocity, and the front-right leg's CPG frequency and amplitude, over time, per robot.

    Rows: the three quantities; columns: groups of up to :data:`ROBOTS_PER_PANEL` robots, one line each
    (the first env of each robot).
    """
    plt = pyplot()
    names = rec.robot_names
    columns = max(1, math.ceil(len(names) / ROBOTS_PER_PANEL))
    width = max(3.6 * columns + 1.0, 6.0)  # the title's width, for a single column
    fig, axes = plt.subplots(3, columns, figsize=(width, 7.5), sharex=True, sharey="row", squeeze=False)
    t = rec.time
    quantities = (
        ("forward_velocity", None, "base velocity [m/s]"),
        ("cpg_frequency", FRONT_RIGHT, "FR CPG frequency [Hz]"),
        ("cpg_amplitude", FRONT_RIGHT, "FR CPG amplitude r [-]"),
    )
    for col in range(columns):
        group = names[col * ROBOTS_PER_PANEL : (col + 1) * ROBOTS_PER_PANEL]
        for row, (key, leg, label) in enumerate(quantities):
            ax = axes[row, col]
            for k, name in enumerate(group):
                values = rec.data[key][:, _first_row(rec, name)]
                if leg is not None:  # a reset restarts the oscillators: that step holds no command
                    values = np.where(rec.data["reset"][:, _first_row(rec, name), None] > 0.5, np.nan, values)
                ax.plot(t, values if leg is None else values[:, leg], lw=1.0, color=f"C{k}", label=name)
                if row == 0:  # falls (the env resets the robot there): thin dotted lines in the robot's colour
                    for t_fall in t[rec.data["fell"][:, _first_row(rec, name)] > 0.5]:
                        ax.axvline(t_fall, color=f"C{k}", lw=0.6, ls=":")
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(label)
            if row == 2:
                ax.set_xlabel("time [s]")
        axes[0, col].legend(fontsize=8, loc="lower right")
    fig.suptitle("Base velocity, front-right CPG frequency and amplitude\n(cf. the paper's Figure 3; dotted: falls)")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))  # room for the two-line title
    return _save(fig, path)


def gait_diagram(rec: Recording, path: str | Path, contact: np.ndarray | None = None, last_s: float = 4.0) -> Path:
    """Foot contacts over the last ``last_s`` seconds: a bar where each foot touches the ground, per robot."""
    plt = pyplot()
    contact = rec.data["foot_contact"] if contact is None else contact
    names = rec.robot_names
    columns = 1 if len(names) <= 4 else 2
    rows = math.ceil(len(names) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(7.0 * columns, 1.3 * rows + 0.8), squeeze=False, sharex=True)
    t0 = rec.time - rec.control_dt
    first = max(0, rec.steps - round(last_s / rec.control_dt))
    for i, name in enumerate(names):
        ax = axes[i // columns, i % columns]
        c = contact[first:, _first_row(rec, name)] > 0.5
        for leg in range(4):
            ax.broken_barh(_runs(c[:, leg], t0[first:], rec.control_dt), (3 - leg - 0.4, 0.8), color=f"C{leg}")
        ax.set_yticks(range(4), LEG_LABELS[::-1])
        ax.set_ylim(-0.6, 3.6)
        ax.set_title(name, fontsize=9, loc="left")
    for j in range(len(names), rows * columns):
        axes[j // columns, j % columns].axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Gait diagram: foot contacts (bars) over time")
    fig.tight_layout()
    return _save(fig, path)


def _runs(mask: np.ndarray, t: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """(start, duration) of each run of True in ``mask`` sampled at times ``t``."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(float(t[s]), float((e - s) * dt)) for s, e in zip(starts, ends, strict=True)]


def foot_trajectory(rec: Recording, path: str | Path, leg: int = FRONT_RIGHT, last_s: float = 2.0) -> Path:
    """One leg's foot target (CPG pattern) and measured foot position, x-z in its hip frame, per robot."""
    plt = pyplot()
    names = rec.robot_names
    columns = min(4, len(names))
    rows = math.ceil(len(names) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.4 * columns, 3.2 * rows + 0.6), squeeze=False)
    first = max(0, rec.steps - round(last_s / rec.control_dt))
    for i, name in enumerate(names):
        ax = axes[i // columns, i % columns]
        row = _first_row(rec, name)
        # A reset after a fall teleports the foot: break the lines there.
        cut = rec.data["fell"][first:, row, None] > 0.5
        target = np.where(cut, np.nan, rec.data["foot_target_h"][first:, row, leg])
        measured = np.where(cut, np.nan, rec.data["foot_measured_h"][first:, row, leg])
        ax.plot(target[:, 0], target[:, 2], lw=1.5, label="target")
        ax.plot(measured[:, 0], measured[:, 2], lw=1.0, alpha=0.8, label="measured")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.set_title(name, fontsize=9, loc="left")
        ax.set_xlabel("x [m]")
        if i % columns == 0:
            ax.set_ylabel("z [m]")
    for j in range(len(names), rows * columns):
        axes[j // columns, j % columns].axis("off")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{LEG_LABELS[leg]} foot in the hip frame, last {last_s:g} s: CPG target vs measured (FK)")
    fig.tight_layout()
    return _save(fig, path)


def leg_frequencies(rec: Recording, path: str | Path, last_s: float = 4.0) -> Path:
    """Each leg's commanded CPG frequency (solid) and the rate its phase advances (dashed), over the last ``last_s``
    seconds, per robot (first env). Uncoupled the two lines coincide; with phase coupling the legs can step at one
    rate while their commands differ."""
    plt = pyplot()
    names = rec.robot_names
    columns = min(4, len(names))
    rows = math.ceil(len(names) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.4 * columns, 2.4 * rows + 0.8), squeeze=False, sharey=True)
    first = max(1, rec.steps - round(last_s / rec.control_dt))
    t = rec.time[first:]
    for i, name in enumerate(names):
        ax = axes[i // columns, i % columns]
        row = _first_row(rec, name)
        phase = rec.data["cpg_phase"][first - 1 :, row]
        rate = phase_rate_hz(phase, rec.control_dt)
        rate[rec.data["reset"][first:, row] > 0.5] = np.nan  # a reset jumps the phase: no rate there
        for leg in range(4):
            commanded = np.where(np.isnan(rate[:, leg]), np.nan, rec.data["cpg_frequency"][first:, row, leg])
            ax.plot(t, commanded, lw=1.0, color=f"C{leg}", label=LEG_LABELS[leg])
            ax.plot(t, rate[:, leg], lw=1.0, ls="--", color=f"C{leg}")
        ax.grid(alpha=0.3)
        ax.set_title(name, fontsize=9, loc="left")
        if i % columns == 0:
            ax.set_ylabel("[Hz]")
        if i // columns == rows - 1:
            ax.set_xlabel("time [s]")
    for j in range(len(names), rows * columns):
        axes[j // columns, j % columns].axis("off")
    axes[0, 0].legend(fontsize=7, ncol=2, loc="lower left")
    fig.suptitle("Each leg's CPG frequency: commanded (solid) and stepped, the phase's rate (dashed)")
    fig.tight_layout()
    return _save(fig, path)


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def write_figures(rec: Recording, out_dir: str | Path, contact: np.ndarray | None = None) -> list[Path]:
    """The four figures into ``out_dir``: ``figure3.png``, ``gait.png``, ``foot_trajectory.png``,
    ``leg_frequencies.png``."""
    out = Path(out_dir)
    return [
        figure3(rec, out / "figure3.png"),
        gait_diagram(rec, out / "gait.png", contact=contact),
        foot_trajectory(rec, out / "foot_trajectory.png"),
        leg_frequencies(rec, out / "leg_frequencies.png"),
    ]
