"""The ground of a scene: Newton's ground plane, or a random heightfield, and its height grid for the kernels.

:func:`make_ground` turns a :class:`TerrainConfig` into the ``ground`` callable that
``sim.groups.build_group`` calls on its scene builder (one static, global shape, so the group's shape indexing
holds) and a :class:`HeightGrid`: the ground height at grid points, which the env's kernels interpolate
bilinearly (foot contact, base height and base contact).

The heightfield: zero-mean heights uniform in ``[-roughness / 2, roughness / 2]`` on a grid of ``cell`` [m], flat
around the start (``|x| < flat_x``) with a ramp of ``ramp`` [m] to the full roughness, reaching ``length`` [m]
ahead of the start, ``behind`` [m] behind it and ``half_width`` [m] to each side. MuJoCo collides with it as
triangles between the grid points; the kernels' bilinear height differs from that surface inside a cell by at
most a quarter of the height differences across the cell's diagonals.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import newton
import numpy as np
import warp as wp

from manyquad.sim.terrain_config import TerrainConfig

Ground = Callable[[newton.ModelBuilder], None]
"""Adds the ground (one static, global shape) to a scene builder."""


@dataclass(frozen=True)
class HeightGrid:
    """Ground heights at grid points: ``heights[i, j]`` at ``(origin_x + j spacing, origin_y + i spacing)`` [m]."""

    heights: np.ndarray
    """(rows = y, cols = x) float32 ground heights [m]."""
    origin_x: float
    """x of column 0 [m]."""
    origin_y: float
    """y of row 0 [m]."""
    spacing: float
    """Grid spacing in x and y [m]."""

    @property
    def xs(self) -> np.ndarray:
        """x of the grid columns [m]."""
        return self.origin_x + self.spacing * np.arange(self.heights.shape[1])

    @property
    def ys(self) -> np.ndarray:
        """y of the grid rows [m]."""
        return self.origin_y + self.spacing * np.arange(self.heights.shape[0])

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Ground height [m] at points ``(x, y)`` [m] (float64; bilinear inside the grid, 0 outside it)."""
        z = self.heights.astype(np.float64)
        rows, cols = z.shape
        fx = (np.asarray(x, dtype=np.float64) - self.origin_x) / self.spacing
        fy = (np.asarray(y, dtype=np.float64) - self.origin_y) / self.spacing
        inside = (fx >= 0.0) & (fy >= 0.0) & (fx <= cols - 1) & (fy <= rows - 1)
        j0 = np.clip(np.floor(fx), 0, cols - 1).astype(int)
        i0 = np.clip(np.floor(fy), 0, rows - 1).astype(int)
        j1, i1 = np.minimum(j0 + 1, cols - 1), np.minimum(i0 + 1, rows - 1)
        u, v = np.clip(fx - j0, 0.0, 1.0), np.clip(fy - i0, 0.0, 1.0)
        top = z[i0, j0] * (1.0 - u) + z[i0, j1] * u
        bottom = z[i1, j0] * (1.0 - u) + z[i1, j1] * u
        return np.where(inside, top * (1.0 - v) + bottom * v, 0.0)

    def to_device(self, device: wp.Device | str | None = None) -> wp.array:
        """The heights as a ``wp.array2d[float]`` (rows, cols) on ``device``."""
        return wp.array(np.ascontiguousarray(self.heights, dtype=np.float32), dtype=float, device=device)


FLAT_GRID = HeightGrid(heights=np.zeros((1, 1), dtype=np.float32), origin_x=0.0, origin_y=0.0, spacing=1.0)
"""The plane z = 0 (the kernels read height 0 everywhere: inside this 1x1 grid and outside it)."""


def heightfield_grid(terrain: TerrainConfig) -> HeightGrid:
    """The random heightfield of ``terrain`` (see the module docstring), seeded by ``terrain.seed``."""
    cols = round((terrain.length + terrain.behind) / terrain.cell) + 1
    rows = round(2.0 * terrain.half_width / terrain.cell) + 1
    origin_x, origin_y = -terrain.behind, -0.5 * (rows - 1) * terrain.cell
    x = origin_x + terrain.cell * np.arange(cols)
    rng = np.random.default_rng(terrain.seed)
    z = terrain.roughness * (rng.random((rows, cols)) - 0.5)
    ramp = np.clip((np.abs(x) - terrain.flat_x) / terrain.ramp, 0.0, 1.0)
    heights = (z * ramp[None, :]).astype(np.float32)
    return HeightGrid(heights=heights, origin_x=origin_x, origin_y=origin_y, spacing=terrain.cell)


def add_heightfield(
    builder: newton.ModelBuilder, grid: HeightGrid, cfg: newton.ModelBuilder.ShapeConfig | None = None
) -> int:
    """Add ``grid`` to a scene as one static, global heightfield shape; returns its shape index."""
    z = np.ascontiguousarray(grid.heights, dtype=np.float32)
    rows, cols = z.shape
    lo, hi = float(z.min()), float(z.max())
    if hi - lo < 1e-9:  # a flat field: give the normalized data a range
        lo, hi = lo - 1e-6, hi + 1e-6
    hx, hy = 0.5 * (cols - 1) * grid.spacing, 0.5 * (rows - 1) * grid.spacing
    field = newton.Heightfield(data=z, nrow=rows, ncol=cols, hx=hx, hy=hy, min_z=lo, max_z=hi)
    centre = wp.transform((grid.origin_x + hx, grid.origin_y + hy, 0.0), wp.quat_identity())
    return builder.add_shape_heightfield(xform=centre, heightfield=field, cfg=cfg, label="terrain")


def make_ground(terrain: TerrainConfig) -> tuple[Ground, HeightGrid]:
    """The ``ground`` callable for ``build_groups`` and the height grid the kernels read, for ``terrain``."""
    if terrain.kind == "flat":

        def plane(builder: newton.ModelBuilder) -> None:
            builder.add_ground_plane()

        return plane, FLAT_GRID
    if terrain.kind == "heightfield":
        grid = heightfield_grid(terrain)

        def field(builder: newton.ModelBuilder) -> None:
            add_heightfield(builder, grid)

        return field, grid
    raise ValueError(f"unknown terrain kind {terrain.kind!r}")
