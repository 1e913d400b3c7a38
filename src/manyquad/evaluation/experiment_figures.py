"""Figures of the experiment tables: each robot's velocity and falls against a condition (load, roughness)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from manyquad.plotting import pyplot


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
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
