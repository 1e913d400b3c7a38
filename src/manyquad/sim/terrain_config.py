"""The ground's configuration (read by :mod:`manyquad.sim.terrain`); no physics imports, so configs load fast."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

GROUND_CONTACTS = ("all", "feet_and_base")
"""Which of a robot's shapes collide: ``all``, or only the four feet and the base (the legs' links pass through the
ground and each other: fewer contact pairs for the solver, but a fallen robot's knees go through the floor)."""

TERRAIN_KINDS = ("flat", "heightfield", "grid")
"""``flat``: Newton's ground plane at z = 0. ``heightfield``: random bumps (:mod:`manyquad.sim.terrain`). ``grid``:
the tiles of a rough-terrain curriculum (:class:`TerrainGridConfig`, :mod:`manyquad.sim.terrain_grid`), each env
spawning on its curriculum tile (``manyquad.envs.terrain_curriculum``)."""

GRID_GROUNDS = ("heightfield", "mesh")
"""How a grid terrain enters the scene: ``heightfield`` (SolverMuJoCo's own contacts) or ``mesh`` (the same
triangles; SolverMuJoCo would collide a mesh as its convex hull, so the mesh takes Newton's collision pipeline)."""


TILE_TYPES = ("flat", "rough", "slope_up", "slope_down", "rough_slope", "stairs_up", "stairs_down", "obstacles")
"""The tile types of a :class:`TerrainGridConfig` (:mod:`manyquad.sim.terrain_grid`): ``up`` and ``down`` as seen by a
robot walking out of the tile's centre pad; ``rough_slope`` is a rough hill (pad on top)."""


@dataclass(kw_only=True)
class TerrainGridConfig:
    """A grid of square terrain tiles, one sub-grid per robot, every length and height of which is given for a robot
    standing ``reference_height`` [m] tall and scaled by ``h / reference_height`` for a robot standing ``h`` tall
    (:mod:`manyquad.sim.terrain_grid`).

    A ``(a, b)`` pair is the value ``a + b d`` at difficulty ``d = level / levels``.

    The defaults are sized to build in seconds for all 16 robots: 5 levels x 8 columns of 4 m tiles (at the
    reference height) on 10 cm cells give 2449 x 558 = 1.37 M grid points: built in 0.2 s and finalized as a
    heightfield in 3.8 s on the 2-core CPU (the ground alone, no robots). legged_gym's 10 x 20 tiles on
    5 cm cells would be 14141 x 1761 = 25 M points, whose finalize took 174 s and 9.6 GB on the CPU. 10 cm still
    resolves the smallest robot's stairs (LittleDog, 0.18 m tall: 0.11 m treads, one cell, and 1.8-8.3 cm risers).
    """

    levels: int = 5
    """Rows of tiles (difficulty levels), along +x."""
    columns: int = 8
    """Columns of tiles (tile types), along +y."""
    proportions: tuple[float, ...] = (0.0, 0.0, 0.05, 0.05, 0.1, 0.35, 0.25, 0.2)
    """Share of the columns of each of :data:`TILE_TYPES` (in that order; normalized to sum 1)."""
    reference_height: float = 0.5
    """The standing height [m] for which the lengths and heights below are given."""
    tile_size: float = 4.0
    """Side of a tile at the reference height [m]."""
    cell: float = 0.1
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
    ground: str = "heightfield"
    """How the env adds the grid to its scenes: one of :data:`GRID_GROUNDS`."""
    max_start_level: int = 0
    """The curriculum's highest start level (each env's first level is drawn uniformly in ``[0, max_start_level]``)."""

    def __post_init__(self):
        if self.ground not in GRID_GROUNDS:
            raise ValueError(f"TerrainGridConfig.ground must be one of {GRID_GROUNDS}, got {self.ground!r}")
        for name in ("proportions", "step_height", "slope", "rough_height", "obstacle_height", "obstacle_size"):
            value = getattr(self, name)  # a TOML array arrives as a list
            if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                setattr(self, name, tuple(float(v) for v in value))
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
        if isinstance(self.max_start_level, bool) or not isinstance(self.max_start_level, int):
            raise ValueError(f"TerrainGridConfig.max_start_level must be an integer, got {self.max_start_level!r}")
        if not 0 <= self.max_start_level < self.levels:
            raise ValueError(
                f"TerrainGridConfig.max_start_level must be in [0, levels = {self.levels}), got {self.max_start_level}"
            )


@dataclass(kw_only=True)
class TerrainConfig:
    """The ground: a plane, a random heightfield with a flat pad around the start (lengths [m]), or a grid of
    curriculum tiles (``grid``; the fields from ``roughness`` to ``ramp`` are the random heightfield's)."""

    kind: str = "flat"
    """One of :data:`TERRAIN_KINDS`."""
    grid: TerrainGridConfig = field(default_factory=lambda: TerrainGridConfig())
    """The tiles of ``kind = "grid"`` (``[env.terrain.grid]`` in a TOML config); unused by the other kinds."""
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
