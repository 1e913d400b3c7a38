"""The ground's configuration (read by :mod:`manyquad.sim.terrain`); no physics imports, so configs load fast."""

from __future__ import annotations

import math
from dataclasses import dataclass

GROUND_CONTACTS = ("all", "feet_and_base")
"""Which of a robot's shapes collide: ``all``, or only the four feet and the base (the legs' links pass through the
ground and each other: fewer contact pairs for the solver, but a fallen robot's knees go through the floor)."""

TERRAIN_KINDS = ("flat", "heightfield")
"""``flat``: Newton's ground plane at z = 0. ``heightfield``: random bumps (:mod:`manyquad.sim.terrain`)."""


@dataclass(kw_only=True)
class TerrainConfig:
    """The ground: a plane, or a random heightfield with a flat pad around the start (lengths [m])."""

    kind: str = "flat"
    """One of :data:`TERRAIN_KINDS`."""
    roughness: float = 0.0
    """Peak-to-peak height of the heightfield's bumps [m] (heights uniform in +/- roughness / 2)."""
    seed: int = 0
    """Seed of the heightfield's random heights."""
    cell: float = 0.1
    """Heightfield grid spacing [m]."""
    length: float = 40.0
    """How far the heightfield reaches ahead of the start (+x) [m]."""
    behind: float = 3.0
    """How far it reaches behind the start (-x) [m]."""
    half_width: float = 3.0
    """Half its extent in y [m]."""
    flat_x: float = 0.6
    """No bumps for ``|x| < flat_x`` (the robots start at the origin, the largest with feet at |x| < 0.5 m) [m]."""
    ramp: float = 0.4
    """The bumps grow linearly to full height over this distance beyond ``flat_x`` [m]."""

    def __post_init__(self):
        if self.kind not in TERRAIN_KINDS:
            raise ValueError(f"TerrainConfig.kind must be one of {TERRAIN_KINDS}, got {self.kind!r}")
        if not math.isfinite(self.roughness) or not 0.0 <= self.roughness < 0.5:
            raise ValueError(f"TerrainConfig.roughness must be in [0, 0.5) m, got {self.roughness}")
        for name in ("cell", "length", "half_width", "ramp"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"TerrainConfig.{name} must be finite and > 0 m, got {value}")
        for name in ("behind", "flat_x"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"TerrainConfig.{name} must be finite and >= 0 m, got {value}")
        if self.cell > min(self.length + self.behind, 2.0 * self.half_width):
            raise ValueError(f"TerrainConfig.cell ({self.cell} m) must not exceed the field's extent")


TILE_TYPES = ("flat", "rough", "slope_up", "slope_down", "rough_slope", "stairs_up", "stairs_down", "obstacles")
"""The tile types of a :class:`TerrainGridConfig` (:mod:`manyquad.sim.terrain_grid`): ``up`` and ``down`` as seen by a
robot walking out of the tile's centre pad; ``rough_slope`` is a rough hill (pad on top)."""


@dataclass(kw_only=True)
class TerrainGridConfig:
    """A grid of square terrain tiles, one sub-grid per robot, every length and height of which is given for a robot
    standing ``reference_height`` [m] tall and scaled by ``h / reference_height`` for a robot standing ``h`` tall
    (:mod:`manyquad.sim.terrain_grid`).

    A ``(a, b)`` pair is the value ``a + b d`` at difficulty ``d = level / levels``.
    """

    levels: int = 10
    """Rows of tiles (difficulty levels), along +x."""
    columns: int = 20
    """Columns of tiles (tile types), along +y."""
    proportions: tuple[float, ...] = (0.0, 0.0, 0.05, 0.05, 0.1, 0.35, 0.25, 0.2)
    """Share of the columns of each of :data:`TILE_TYPES` (in that order; normalized to sum 1)."""
    reference_height: float = 0.5
    """The standing height [m] for which the lengths and heights below are given."""
    tile_size: float = 4.0
    """Side of a tile at the reference height [m]."""
    cell: float = 0.05
    """Spacing of the height grid [m], shared by all robots (not scaled)."""
    pad_size: float = 1.0
    """Side of the flat spawn pad in each tile's centre at the reference height [m]."""
    region_gap: float = 1.0
    """Flat ground (z = 0) between two robots' sub-grids [m] (not scaled)."""
    step_height: tuple[float, float] = (0.05, 0.18)
    """Stair riser height at the reference height [m]."""
    step_width: float = 0.3
    """Stair tread depth at the reference height [m]."""
    slope: tuple[float, float] = (0.0, 0.4)
    """Gradient of the slope tiles (rise over run, not scaled)."""
    rough_height: tuple[float, float] = (0.02, 0.08)
    """Peak-to-peak height of the random bumps of rough tiles at the reference height [m]."""
    obstacle_height: tuple[float, float] = (0.05, 0.2)
    """Largest height (or depth) of an obstacle block at the reference height [m]."""
    obstacle_size: tuple[float, float] = (0.3, 1.0)
    """Smallest and largest side of an obstacle block at the reference height [m] (a range, not a pair in d)."""
    obstacle_count: int = 20
    """Obstacle blocks per obstacle tile."""
    seed: int = 0
    """Seed of the random heights (rough tiles, obstacles)."""

    def __post_init__(self):
        for name in ("levels", "columns", "obstacle_count"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < (0 if name == "obstacle_count" else 1):
                raise ValueError(f"TerrainGridConfig.{name} must be a positive integer, got {value!r}")
        if len(self.proportions) != len(TILE_TYPES) or not all(math.isfinite(p) and p >= 0.0 for p in self.proportions):
            raise ValueError(
                f"TerrainGridConfig.proportions must be {len(TILE_TYPES)} finite shares >= 0 (one per {TILE_TYPES}),"
                f" got {self.proportions}"
            )
        if sum(self.proportions) <= 0.0:
            raise ValueError(f"TerrainGridConfig.proportions must not all be 0, got {self.proportions}")
        for name in ("reference_height", "tile_size", "cell", "pad_size", "step_width"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"TerrainGridConfig.{name} must be finite and > 0 m, got {value}")
        if not math.isfinite(self.region_gap) or self.region_gap < 0.0:
            raise ValueError(f"TerrainGridConfig.region_gap must be finite and >= 0 m, got {self.region_gap}")
        for name in ("step_height", "slope", "rough_height", "obstacle_height", "obstacle_size"):
            value = getattr(self, name)
            if len(value) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in value):
                raise ValueError(f"TerrainGridConfig.{name} must be two finite values >= 0, got {value}")
        if not 0.0 < self.obstacle_size[0] <= self.obstacle_size[1]:
            raise ValueError(
                f"TerrainGridConfig.obstacle_size must be 0 < smallest <= largest, got {self.obstacle_size}"
            )
        if self.pad_size >= self.tile_size:
            raise ValueError(f"TerrainGridConfig.pad_size ({self.pad_size} m) must be smaller than tile_size")
        if self.cell > self.step_width:
            raise ValueError(f"TerrainGridConfig.cell ({self.cell} m) must not exceed step_width")
