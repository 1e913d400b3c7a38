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
