"""Uneven ground for the terrain experiment: the env's heightfield terrain (:mod:`manyquad.sim.terrain`).

The env builds the field itself from ``EnvConfig.terrain`` (``TerrainConfig(kind="heightfield", ...)``); its
foot-contact flags, base-height and base-contact tests read the ground height under each point, so the policy's
observation and ``metrics()`` are right on the field. :func:`terrain_contact` recomputes the contact flags on
the host from recorded foot positions (a cross-check of the env's flags).
"""

from __future__ import annotations

import numpy as np

from manyquad.envs.config import TerrainConfig
from manyquad.sim.terrain import HeightGrid


def terrain_config(roughness: float, seconds: float, seed: int = 0) -> TerrainConfig:
    """A heightfield of ``roughness`` [m] peak-to-peak long enough for ``seconds`` [s] of walking (< 2 m/s)."""
    return TerrainConfig(kind="heightfield", roughness=roughness, length=2.0 * seconds + 5.0, seed=seed)


def terrain_contact(grid: HeightGrid, foot_pos_w: np.ndarray, foot_radius: np.ndarray, threshold: float) -> np.ndarray:
    """Contact flags (..., 4): the foot sphere's lowest point within ``threshold`` [m] of the ground under it.

    ``foot_pos_w`` (..., 4, 3) [m] foot centres; ``foot_radius`` broadcastable to (..., 4) [m].
    """
    ground = grid.height_at(foot_pos_w[..., 0], foot_pos_w[..., 1])
    return (foot_pos_w[..., 2] - foot_radius - ground < threshold).astype(np.float64)
