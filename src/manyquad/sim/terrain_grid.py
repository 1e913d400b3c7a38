"""A grid of terrain tiles for a rough-terrain curriculum: heights on a regular grid and the same surface as triangles.

:func:`make_terrain_grid` lays out, for each robot, ``levels`` rows (along +x) by ``columns`` columns (along +y) of
square tiles. Each column holds one of :data:`~manyquad.sim.terrain_config.TILE_TYPES` (shares
``TerrainGridConfig.proportions``, :func:`column_types`); row ``level`` has difficulty ``d = level / levels``. Every
tile has a flat square spawn pad in its centre, and every tile's border (its outermost ring of grid points) is at
z = 0, so neighbouring tiles join without a wall. With ``e`` a point's distance beyond the pad's edge (in the
Chebyshev distance from the tile's centre, so the tile's rings are squares) and ``E`` the largest ``e`` (at the
tile's border):

- ``flat``: z = 0.
- ``rough``: z uniform in ``+/- rough_height / 2``, except on the pad and the border.
- ``slope_up`` / ``slope_down``: a pit / hill of four faces of gradient ``g``, z = -/+ g (E - e); the pad at -/+ g E.
- ``rough_slope``: the hill plus the rough tile's bumps (none on the pad).
- ``stairs_up`` / ``stairs_down``: concentric square steps of tread ``step_width``, each riser ``step_height``; going
  out of the pad a robot climbs up (the pad at the bottom of a pit) / walks down (the pad on top); the outermost
  tread may be narrower.
- ``obstacles``: ``obstacle_count`` rectangular blocks, each of height uniform in ``+/- obstacle_height`` (blocks
  and holes), the pad and the border cleared to z = 0.

How robots of different sizes share the ground. Each robot gets its own sub-grid (region), a copy of one grid scaled
by ``s = h / reference_height`` for its standing height ``h``: heights (risers, blocks, bumps) *and* in-tile lengths
(tile side, pad, tread, block sides) scale by ``s``, gradients do not, so a level means the same terrain in body
heights for a 0.18 m and a 1 m robot. The regions are packed on shelves (:func:`pack_regions`), ``region_gap`` of
flat ground between them and around them, in one :class:`~manyquad.sim.terrain.HeightGrid` of one spacing
``cell``; a robot's worlds spawn on the tiles of its own region. Why this, and not one grid per group of worlds:

- A model's ground is one static, global shape that every world of the model collides with (the worlds are
  separate, they do not collide with each other), so all worlds may share one place and there is no per-world
  ground; a robot's worlds only need their own spawn points.
- A group (one model) mixes robots of one topology but very different sizes, so one grid per group could not be
  scaled to each robot.
- The env's kernels read one height grid (heights, origin, spacing) for foot contact and base height: one grid for
  all regions keeps them unchanged.

The price: the grid is one rectangle around the packed regions, and the shared spacing limits the smallest robot's
features (each length is snapped to whole cells; a tread is at least one cell). A tile's side is an even number of
cells, so its centre is a grid point. The random draws of a tile (bumps, blocks) are seeded by
``(seed, level, column)``: deterministic, and the block layouts are the same, scaled, in every region.

The surface: between grid points the heightfield is two triangles per cell, and :func:`grid_mesh` gives exactly those
triangles, so the two ground representations (:func:`add_grid_heightfield`, :func:`add_grid_mesh`) are one surface.
A riser is one cell wide in both. ``SolverMuJoCo`` collides a heightfield with its own contacts; a mesh it would
replace by its convex hull, so the mesh ground needs Newton's collision pipeline (``use_mujoco_contacts=False``).
On the CPU, a sphere (a foot) dropped on a tread comes to rest on it on the heightfield with either contacts and on
the mesh with Newton's; a box (a base) settles with Newton's contacts, but keeps rocking on the heightfield with
MuJoCo's own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import newton
import numpy as np

from manyquad.sim.terrain import Ground, HeightGrid, add_heightfield
from manyquad.sim.terrain_config import GRID_GROUNDS, TILE_TYPES, TerrainGridConfig

GROUND_REPRESENTATIONS = GRID_GROUNDS
"""How :func:`make_grid_ground` adds the grid to a scene."""


@dataclass(frozen=True)
class TerrainGrid:
    """The tiles of every robot's region and the height grid holding them all (see the module docstring)."""

    config: TerrainGridConfig
    robots: tuple[str, ...]
    """The robots, one region each (the order of ``standing_heights``; regions are placed by :func:`pack_regions`)."""
    scale: np.ndarray
    """(robots,) each robot's scale ``h / reference_height``."""
    tile_size: np.ndarray
    """(robots,) each robot's tile side [m] (the scaled ``tile_size``, snapped to an even number of cells)."""
    tile_type: np.ndarray
    """(columns,) each column's index into ``TILE_TYPES`` (the same in every region)."""
    centre: np.ndarray
    """(robots, levels, columns, 2) x, y of each tile's centre [m]."""
    pad_height: np.ndarray
    """(robots, levels, columns) z of each tile's spawn pad [m]."""
    grid: HeightGrid
    """The ground heights of all regions [m]."""

    def robot_index(self, names: Sequence[str]) -> np.ndarray:
        """(len(names),) each robot name's region index (e.g. per env, for :attr:`centre` and :attr:`pad_height`)."""
        missing = sorted(set(names) - set(self.robots))
        if missing:
            raise ValueError(f"TerrainGrid: no region for robots {missing} (regions: {list(self.robots)})")
        return np.array([self.robots.index(n) for n in names], dtype=np.int64)


def column_types(config: TerrainGridConfig) -> np.ndarray:
    """(columns,) each column's index into ``TILE_TYPES``: column ``c`` takes the type whose share of the normalized
    cumulative ``proportions`` holds ``(c + 1/2) / columns``."""
    share = np.cumsum(np.asarray(config.proportions, dtype=np.float64))
    share /= share[-1]
    where = (np.arange(config.columns) + 0.5) / config.columns
    return np.minimum(np.searchsorted(share, where, side="right"), len(TILE_TYPES) - 1).astype(np.int32)


def _at(pair: tuple[float, float], d: float) -> float:
    """A ``(value at d = 0, added at d = 1)`` pair at difficulty ``d``."""
    return pair[0] + pair[1] * d


def tile_heights(
    kind: str, d: float, s: float, half: int, pad: int, config: TerrainGridConfig, rng: np.random.Generator
) -> np.ndarray:
    """The heights [m] of one tile at its ``(2 half + 1)^2`` grid points (rows y, columns x), centre at the middle.

    ``kind``: one of ``TILE_TYPES``; ``d``: difficulty in [0, 1); ``s``: the robot's scale; ``half``: half the tile's
    side in cells; ``pad``: the pad's half side in cells (the pad is the points ``k <= pad``); ``rng``: the tile's
    random draws.
    """
    cell = config.cell
    offset = np.arange(-half, half + 1)
    k = np.maximum(np.abs(offset)[:, None], np.abs(offset)[None, :])  # Chebyshev distance [cells]
    on_pad = k <= pad
    out = k - pad  # cells beyond the pad's edge (<= 0 on it)
    reach = half - pad  # ... at the tile's border
    if kind == "flat":
        return np.zeros(k.shape)
    if kind in ("rough", "rough_slope"):
        bumps = s * _at(config.rough_height, d) * (rng.random(k.shape) - 0.5)
        bumps[on_pad | (k == half)] = 0.0
        if kind == "rough":
            return bumps
        return bumps + tile_heights("slope_down", d, s, half, pad, config, rng)
    if kind in ("slope_up", "slope_down"):
        hill = _at(config.slope, d) * cell * (reach - np.clip(out, 0, reach))
        return -hill if kind == "slope_up" else hill
    if kind in ("stairs_up", "stairs_down"):
        tread = max(1, round(s * config.step_width / cell))
        steps = -(-reach // tread)  # ceil: steps from the pad out to the border
        below = steps - np.clip(-(-out // tread), 0, steps)  # risers between a point and the border
        stairs = s * _at(config.step_height, d) * below
        return -stairs if kind == "stairs_up" else stairs
    if kind == "obstacles":
        z = np.zeros(k.shape)
        top = s * _at(config.obstacle_height, d)
        side = 2 * half * cell
        lo, hi = config.obstacle_size
        x = offset * cell
        for _ in range(config.obstacle_count):
            cx, cy = (rng.random(2) - 0.5) * side
            wx, wy = s * (lo + (hi - lo) * rng.random(2))
            height = top * (2.0 * rng.random() - 1.0)
            inside = (np.abs(x - cy)[:, None] <= 0.5 * wy) & (np.abs(x - cx)[None, :] <= 0.5 * wx)
            z[inside] = height
        z[on_pad | (k == half)] = 0.0
        return z
    raise ValueError(f"unknown tile type {kind!r} (one of {TILE_TYPES})")


def _shelves(height: np.ndarray, width: np.ndarray, gap: int, limit: int) -> tuple[np.ndarray, tuple[int, int]]:
    """Regions on shelves no wider than ``limit`` (tallest first, each shelf filled along +x): each region's
    (row, column) corner and the grid's (rows, columns) of points, all in cells."""
    corner = np.zeros((len(height), 2), dtype=int)
    x, y, shelf = gap, gap, 0
    for r in np.argsort(-height, kind="stable"):
        if x > gap and x + width[r] > gap + limit:
            x, y, shelf = gap, y + shelf + gap, 0
        corner[r] = y, x
        x += width[r] + gap
        shelf = max(shelf, int(height[r]))
    return corner, (y + shelf + gap + 1, gap + max(limit, int(width.max())) + gap + 1)


def pack_regions(height: np.ndarray, width: np.ndarray, gap: int) -> tuple[np.ndarray, tuple[int, int]]:
    """Place regions of ``height`` x ``width`` cells (rows y, columns x) in one grid, ``gap`` cells apart and from
    the grid's edge: shelf packing, with the shelf width among 1 to 4 times the widest region that gives the grid
    of fewest points. Returns each region's (row, column) corner and the grid's (rows, columns) of points."""
    widest = int(width.max())
    return min(
        (_shelves(height, width, gap, widest * k // 4) for k in range(4, 17)),
        key=lambda packed: packed[1][0] * packed[1][1],
    )


def make_terrain_grid(config: TerrainGridConfig, standing_heights: Mapping[str, float]) -> TerrainGrid:
    """One region of tiles per robot of ``standing_heights`` ({robot name: standing height [m]}), in that order, in
    one height grid (see the module docstring); deterministic from ``config.seed``."""
    if not standing_heights:
        raise ValueError("make_terrain_grid: standing_heights is empty")
    for name, h in standing_heights.items():
        if not np.isfinite(h) or h <= 0.0:
            raise ValueError(f"make_terrain_grid: standing height of {name!r} must be finite and > 0 m, got {h}")
    cell, levels, columns = config.cell, config.levels, config.columns
    robots = tuple(standing_heights)
    scale = np.array([standing_heights[r] / config.reference_height for r in robots])
    half = np.maximum(1, np.round(scale * config.tile_size / (2.0 * cell))).astype(int)  # half a tile [cells]
    pad = np.minimum(half - 1, np.maximum(1, np.round(scale * config.pad_size / (2.0 * cell)))).astype(int)
    gap = round(config.region_gap / cell)
    types = column_types(config)

    corner, (rows, cols) = pack_regions(columns * 2 * half, levels * 2 * half, gap)
    heights = np.zeros((rows, cols))
    centre = np.zeros((len(robots), levels, columns, 2))
    pad_height = np.zeros((len(robots), levels, columns))
    origin = -gap * cell  # the grid starts a gap before the first region's corner, at x = y = 0
    for r in range(len(robots)):
        n = 2 * half[r]
        for level in range(levels):
            for column in range(columns):
                rng = np.random.default_rng([config.seed, level, column])
                z = tile_heights(TILE_TYPES[types[column]], level / levels, scale[r], half[r], pad[r], config, rng)
                i, j = corner[r, 0] + column * n, corner[r, 1] + level * n
                heights[i : i + n + 1, j : j + n + 1] = z
                centre[r, level, column] = origin + cell * (j + half[r]), origin + cell * (i + half[r])
                pad_height[r, level, column] = z[half[r], half[r]]
    grid = HeightGrid(heights=heights.astype(np.float32), origin_x=origin, origin_y=origin, spacing=cell)
    return TerrainGrid(
        config=config,
        robots=robots,
        scale=scale,
        tile_size=2.0 * half * cell,
        tile_type=types,
        centre=centre,
        pad_height=pad_height.astype(np.float32).astype(np.float64),  # what the float32 grid holds
        grid=grid,
    )


def grid_mesh(grid: HeightGrid) -> tuple[np.ndarray, np.ndarray]:
    """The surface of ``grid`` as triangles: (vertices (points, 3) float32 [m], indices (3 triangles,) int32), one
    vertex per grid point and two triangles per cell, wound counter-clockwise seen from above (normals up)."""
    rows, cols = grid.heights.shape
    x, y = np.meshgrid(grid.xs, grid.ys)
    vertices = np.stack([x.ravel(), y.ravel(), grid.heights.ravel()], axis=1).astype(np.float32)
    idx = np.arange(rows * cols).reshape(rows, cols)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()  # (i, j), (i, j + 1)
    c, e = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()  # (i + 1, j + 1), (i + 1, j)
    return vertices, np.stack([a, b, c, a, c, e], axis=1).astype(np.int32).ravel()


def add_grid_heightfield(
    builder: newton.ModelBuilder, terrain: TerrainGrid, cfg: newton.ModelBuilder.ShapeConfig | None = None
) -> int:
    """Add the grid to a scene as one static, global heightfield shape; returns its shape index."""
    return add_heightfield(builder, terrain.grid, cfg)


def add_grid_mesh(
    builder: newton.ModelBuilder, terrain: TerrainGrid, cfg: newton.ModelBuilder.ShapeConfig | None = None
) -> int:
    """Add the grid to a scene as one static, global triangle-mesh shape; returns its shape index. ``SolverMuJoCo``
    needs ``use_mujoco_contacts=False`` (Newton's collision pipeline) for it (see the module docstring)."""
    vertices, indices = grid_mesh(terrain.grid)
    mesh = newton.Mesh(vertices, indices, compute_inertia=False)
    return builder.add_shape_mesh(-1, mesh=mesh, cfg=cfg, label="terrain")


def make_grid_ground(terrain: TerrainGrid, representation: str = "heightfield") -> Ground:
    """The ``ground`` callable for ``build_groups`` that adds ``terrain`` as a heightfield or a mesh."""
    if representation not in GROUND_REPRESENTATIONS:
        raise ValueError(f"representation must be one of {GROUND_REPRESENTATIONS}, got {representation!r}")
    add = add_grid_heightfield if representation == "heightfield" else add_grid_mesh

    def ground(builder: newton.ModelBuilder) -> None:
        add(builder, terrain)

    return ground


def surface_counts(terrain: TerrainGrid) -> dict[str, int]:
    """The size of each representation: heightfield grid points and cells, mesh vertices and triangles."""
    rows, cols = terrain.grid.heights.shape
    return {
        "heightfield_points": rows * cols,
        "heightfield_cells": (rows - 1) * (cols - 1),
        "mesh_vertices": rows * cols,
        "mesh_triangles": 2 * (rows - 1) * (cols - 1),
    }
