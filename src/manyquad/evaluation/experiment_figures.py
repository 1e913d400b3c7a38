"""Figures of the experiment tables: each robot's velocity and falls against a condition (load, roughness)."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from manyquad.plotting import pyplot, save_figure


def condition_figure(
    rows: Sequence[dict[str, Any]], condition: str, label: str, path: str | Path, title: str = ""
) -> Path:
    """Forward velocity (mean over envs, with their spread) and falls of each robot against ``rows[i][condition]``
    (e.g. ``load_kg``, ``roughness_m``), one line per robot; written as a PNG to ``path``."""
    if not rows:
        raise ValueError("no rows to plot")
    plt = pyplot()
    robots = list(dict.fromkeys(row["robot"] for row in rows))
    fig, (ax_v, ax_f) = plt.subplots(1, 2, figsize=(12, 4.5))
    cmap = plt.get_cmap("tab20")
    for i, robot in enumerate(robots):
        mine = sorted((row for row in rows if row["robot"] == robot), key=lambda row: row[condition])
        x = np.array([row[condition] for row in mine], dtype=float)
        v = np.array([row["forward_velocity"] for row in mine])
        sd = np.array([row.get("forward_velocity_env_sd", 0.0) for row in mine])
        color = cmap(i % 20)
        ax_v.errorbar(x, v, yerr=sd, marker="o", ms=3, capsize=2, color=color, label=robot)
        ax_f.plot(x, [row["falls"] for row in mine], marker="o", ms=3, color=color, label=robot)
    ax_v.set(xlabel=label, ylabel="forward velocity [m/s] (mean, sd over envs)")
    ax_f.set(xlabel=label, ylabel="falls (all envs)")
    ax_f.set_ylim(0.0, 1.1 * max(1, max(row["falls"] for row in rows)))  # falls count from 0, even when none
    low, high = ax_v.get_ylim()
    ax_v.set_ylim(min(low, 0.0), max(high, 0.0))  # from 0: a few cm/s of spread must not look like a collapse
    for ax in (ax_v, ax_f):
        ax.grid(alpha=0.3)
    ax_f.legend(fontsize=7, ncol=2, loc="upper left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def open_loop_figure(rows: Sequence[dict[str, Any]], path: str | Path, title: str = "") -> Path:
    """One heat map per robot of :func:`manyquad.evaluation.open_loop.open_loop_grid`'s rows: forward velocity
    over amplitude command (rows) x frequency command (columns), red backward, blue forward (one colour scale for
    all robots), each cell's falls written in it; a PNG at ``path``."""
    if not rows:
        raise ValueError("no rows to plot")
    plt = pyplot()
    robots = list(dict.fromkeys(row["robot"] for row in rows))
    mus = sorted({row["amplitude_mu"] for row in rows})
    freqs = sorted({row["frequency_hz"] for row in rows})
    limit = max(0.1, max(abs(row["forward_velocity"]) for row in rows))
    cols = min(4, len(robots))
    nrows = -(-len(robots) // cols)
    width = 3.0 * cols + 1.0
    fig, axes = plt.subplots(nrows, cols, figsize=(width, 2.6 * nrows + 0.6), squeeze=False, layout="constrained")
    image = None
    for k, (ax, robot) in enumerate(zip(axes.flat, robots, strict=False)):
        grid = np.full((len(mus), len(freqs)), np.nan)
        falls = np.zeros_like(grid)
        for row in rows:
            if row["robot"] == robot:
                i, j = mus.index(row["amplitude_mu"]), freqs.index(row["frequency_hz"])
                grid[i, j], falls[i, j] = row["forward_velocity"], row["falls"]
        image = ax.imshow(grid, origin="lower", cmap="RdBu", vmin=-limit, vmax=limit, aspect="auto")
        for i in range(len(mus)):
            for j in range(len(freqs)):
                if falls[i, j] > 0:
                    ax.text(j, i, f"{int(falls[i, j])}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(freqs)), [f"{f:g}" for f in freqs], fontsize=7)
        ax.set_yticks(range(len(mus)), [f"{m:g}" for m in mus], fontsize=7)
        ax.set_title(robot, fontsize=9)
        if k % cols == 0:  # the axes are the same in every panel: label the outer ones only
            ax.set_ylabel("amplitude command mu", fontsize=7)
        if k + cols >= len(robots):
            ax.set_xlabel("frequency command [Hz]", fontsize=7)
    for ax in list(axes.flat)[len(robots) :]:
        ax.axis("off")
    fig.colorbar(image, ax=axes, shrink=0.6, label="forward velocity [m/s] (numbers: falls)")
    if title:  # wrapped to the figure's width (about 12 characters an inch at 10 pt): one robot's panel is narrow
        fig.suptitle(textwrap.fill(title, width=int(12 * width)), fontsize=10)
    path = Path(path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
