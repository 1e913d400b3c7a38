"""Uneven ground for the terrain experiment: a Newton heightfield in place of the ground plane.

``ManyQuadrupedEnv`` has no terrain option and ``sim.groups.build_group`` always calls the scene builder's
``add_ground_plane()``. Until a hook exists (see :func:`ground_replaced_by`), the env is built while
``newton.ModelBuilder.add_ground_plane`` is temporarily replaced by one that adds this heightfield instead: still
one global shape, so the env's shape indexing (one global ground shape) holds.

The field: zero-mean heights uniform in ``[-roughness / 2, roughness / 2]`` on a grid of ``cell`` [m] (MuJoCo
interpolates linearly between grid points), flat around the start (``|x| < flat_x``) with a ramp of ``ramp`` [m]
to the full roughness, reaching ``length`` [m] ahead of the start and ``half_width`` [m] to each side.

Limitations of the env on it: the env's foot-contact flags (the policy's observation and ``metrics()``) test the
foot's height above z = 0, and its fall test uses the base height above z = 0; on this ground both are off by the
local height (up to ``roughness / 2``). :func:`terrain_contact` recomputes the contact flags against the field's
height under each foot for the report (the policy still sees the env's flags).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import newton
import numpy as np
import warp as wp


@dataclass(frozen=True, kw_only=True)
class Terrain:
    """A random heightfield (see the module docstring); lengths [m]."""

    roughness: float = 0.02
    """Peak-to-peak height of the bumps [m]."""
    cell: float = 0.1
    """Grid spacing [m]."""
    length: float = 40.0
    """How far the field reaches ahead of the start (+x) [m]."""
    behind: float = 3.0
    """How far it reaches behind the start (-x) [m]."""
    half_width: float = 3.0
    """Half its extent in y [m]."""
    flat_x: float = 0.6
    """No bumps for ``|x| < flat_x`` (the robots start at the origin, the largest with feet at |x| < 0.5 m) [m]."""
    ramp: float = 0.4
    """The bumps grow linearly to full height over this distance beyond ``flat_x`` [m]."""
    seed: int = 0

    def __post_init__(self):
        if not 0.0 <= self.roughness < 0.5:
            raise ValueError(f"Terrain.roughness must be in [0, 0.5) m, got {self.roughness}")
        if self.cell <= 0.0 or self.ramp <= 0.0 or self.length <= 0.0 or self.behind < 0.0 or self.half_width <= 0.0:
            raise ValueError("Terrain.cell, ramp, length and half_width must be positive, behind >= 0")

    @property
    def grid_x(self) -> np.ndarray:
        """x of the grid columns [m]."""
        return np.linspace(-self.behind, self.length, round((self.length + self.behind) / self.cell) + 1)

    @property
    def grid_y(self) -> np.ndarray:
        """y of the grid rows [m]."""
        return np.linspace(-self.half_width, self.half_width, round(2 * self.half_width / self.cell) + 1)

    def heights(self) -> np.ndarray:
        """Ground height [m] at the grid points, (rows = y, columns = x)."""
        x, y = self.grid_x, self.grid_y
        rng = np.random.default_rng(self.seed)
        z = self.roughness * (rng.random((len(y), len(x))) - 0.5)
        ramp = np.clip((np.abs(x) - self.flat_x) / self.ramp, 0.0, 1.0)
        return z * ramp[None, :]

    def height_at(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Ground height [m] at points (bilinear in the grid; 0 outside it, where there is no ground at all)."""
        x, y, z = self.grid_x, self.grid_y, self.heights()
        fx = np.clip((np.asarray(px) - x[0]) / self.cell, 0.0, len(x) - 1.000001)
        fy = np.clip((np.asarray(py) - y[0]) / self.cell, 0.0, len(y) - 1.000001)
        i, j = np.floor(fy).astype(int), np.floor(fx).astype(int)
        u, v = fx - j, fy - i
        top = z[i, j] * (1 - u) + z[i, j + 1] * u
        bottom = z[i + 1, j] * (1 - u) + z[i + 1, j + 1] * u
        return top * (1 - v) + bottom * v

    def add_to(self, builder: newton.ModelBuilder, cfg: newton.ModelBuilder.ShapeConfig | None = None) -> int:
        """Add the field to a scene as one static, global shape; returns its shape index."""
        z = self.heights().astype(np.float32)
        x, y = self.grid_x, self.grid_y
        lo, hi = float(z.min()), float(z.max())
        if hi - lo < 1e-9:  # a flat field: give the normalized data a range
            lo, hi = lo - 1e-6, hi + 1e-6
        field = newton.Heightfield(
            data=z,
            nrow=len(y),
            ncol=len(x),
            hx=0.5 * (x[-1] - x[0]),
            hy=0.5 * (y[-1] - y[0]),
            min_z=lo,
            max_z=hi,
        )
        centre = wp.transform((0.5 * (x[0] + x[-1]), 0.5 * (y[0] + y[-1]), 0.0), wp.quat_identity())
        return builder.add_shape_heightfield(xform=centre, heightfield=field, cfg=cfg, label="terrain")


@contextlib.contextmanager
def ground_replaced_by(terrain: Terrain) -> Iterator[None]:
    """While open, ``ModelBuilder.add_ground_plane`` adds ``terrain`` instead (build the env inside it).

    The hook this stands in for: a ``ground`` callable (scene builder -> shape index) passed from
    ``EnvConfig`` through ``build_groups``/``build_group`` in place of their ``scene.add_ground_plane()``.
    """
    original = newton.ModelBuilder.add_ground_plane

    def add_terrain(self, *, height: float = 0.0, cfg=None, color=None, opacity=None, label=None) -> int:
        return terrain.add_to(self, cfg)

    newton.ModelBuilder.add_ground_plane = add_terrain
    try:
        yield
    finally:
        newton.ModelBuilder.add_ground_plane = original


def terrain_contact(terrain: Terrain, foot_pos_w: np.ndarray, foot_radius: np.ndarray, threshold: float) -> np.ndarray:
    """Contact flags (..., 4): the foot sphere's lowest point within ``threshold`` [m] of the field under it.

    ``foot_pos_w`` (..., 4, 3) [m] foot centres; ``foot_radius`` broadcastable to (..., 4) [m].
    """
    ground = terrain.height_at(foot_pos_w[..., 0], foot_pos_w[..., 1])
    return (foot_pos_w[..., 2] - foot_radius - ground < threshold).astype(np.float64)
