"""The env's ground, and on a terrain grid (``TerrainConfig(kind="grid")``) the curriculum that picks each env's spawn.

The grid (:mod:`manyquad.sim.terrain_grid`) gives every robot a region of tiles scaled by its standing height (its
nominal base height); :class:`GridSpawns` keeps each env's curriculum tile (:class:`TerrainCurriculum`) and writes
its spawn point into the device array that the reset kernel reads (``ResetModel.spawn_point``).

Why the next spawn point is decided before the step that may reset the env: the reset runs inside the captured step,
right after the termination terms, so no host code runs between an env's done flag and its new pose. So after every
step, on the device (no host synchronization), each env's level *if it were reset now* is proposed from the distance
its base walked from the episode's spawn point and its commanded distance (``|command (v_x, v_y)| * episode
time``), and that level's spawn point is written; after the next step the envs that did reset take the proposed level
(:meth:`TerrainCurriculum.commit`). The rule thus sees the state one control step (10 ms) before the reset. Without
velocity commands (the forward tasks) the env passes ``(v_max, 0)`` as the command: the speed those tasks reward.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from manyquad.envs.terrain_curriculum import TerrainCurriculum
from manyquad.robots.usd_reader import read_robot_params, robot_usd_path
from manyquad.sim.terrain import Ground, HeightGrid, make_ground
from manyquad.sim.terrain_config import TerrainConfig
from manyquad.sim.terrain_grid import TerrainGrid, make_grid_ground, make_terrain_grid

LEVEL_LOG_PREFIX = "terrain/level/"
"""The env's per-robot mean terrain level in ``extras["log"]``: ``terrain/level/<robot>`` (a TensorBoard tag)."""


def standing_heights(robots: Sequence[str], robot_dirs: Sequence[str] = ()) -> dict[str, float]:
    """{robot: its nominal base height [m]} read from each robot's file (what the grid scales its tiles by)."""
    return {name: float(read_robot_params(robot_usd_path(name, robot_dirs)).nominal_base_z) for name in robots}


def env_ground(
    terrain: TerrainConfig, robots: Sequence[str], robot_dirs: Sequence[str] = ()
) -> tuple[Ground, HeightGrid, TerrainGrid | None]:
    """The ``ground`` callable for ``build_groups``, the height grid the kernels read, and the terrain grid (only
    for ``kind = "grid"``, built for ``robots``)."""
    if terrain.kind != "grid":
        ground, grid = make_ground(terrain)
        return ground, grid, None
    tiles = make_terrain_grid(terrain.grid, standing_heights(robots, robot_dirs))
    return make_grid_ground(tiles, terrain.grid.ground), tiles.grid, tiles


class GridSpawns:
    """Each env's curriculum tile and the spawn points the reset reads (see the module docstring)."""

    def __init__(
        self,
        tiles: TerrainGrid,
        robot_names: Sequence[str],
        env_robot: torch.Tensor,
        spawn_point: torch.Tensor,
        *,
        max_start_level: int,
        seed: int,
    ):
        """``robot_names``: the env's robots, which ``env_robot`` (envs,) indexes; ``spawn_point``: (envs, 3) the
        torch view of the device array the reset reads, written here."""
        self.robot_names = list(robot_names)
        region = torch.as_tensor(tiles.robot_index(self.robot_names), device=env_robot.device)
        self._region = region
        """(robots,) each robot's region of the grid."""
        self.curriculum = TerrainCurriculum(
            tiles.centre,
            tiles.pad_height,
            tiles.tile_size,
            region[env_robot].cpu().numpy(),
            max_start_level=max_start_level,
            seed=seed,
            device=env_robot.device,
        )
        self.spawn_point = spawn_point
        self._next_level = self.curriculum.level.clone()
        spawn_point.copy_(self.curriculum.spawn_points(self._next_level))
        self.episode_spawn = spawn_point.clone()
        """(envs, 3) where each env's current episode started [m]."""

    def after_step(
        self, reset: torch.Tensor, base_xy: torch.Tensor, command_xy: torch.Tensor, episode_time: torch.Tensor
    ) -> None:
        """After a step: the envs that reset (``reset`` (envs,) bool) take the level they were placed on; then every
        env's next spawn point, from ``base_xy`` (envs, 2) [m], ``command_xy`` (envs, 2) [m/s] and the episode's
        ``episode_time`` (envs,) [s] so far."""
        self.curriculum.commit(reset, self._next_level)
        self.episode_spawn.copy_(torch.where(reset[:, None], self.spawn_point, self.episode_spawn))
        distance = (base_xy - self.episode_spawn[:, :2]).norm(dim=1)
        commanded = command_xy.norm(dim=1) * episode_time
        self._next_level = self.curriculum.propose(distance, commanded)
        self.spawn_point.copy_(self.curriculum.spawn_points(self._next_level))

    def mean_levels(self) -> torch.Tensor:
        """(robots,) each of ``robot_names``' mean level over its envs (a device tensor)."""
        return self.curriculum.mean_level()[self._region]

    def log(self) -> Mapping[str, torch.Tensor]:
        """``terrain/level/<robot>``: each robot's mean level (:data:`LEVEL_LOG_PREFIX`)."""
        levels = self.mean_levels()
        return {f"{LEVEL_LOG_PREFIX}{name}": levels[i] for i, name in enumerate(self.robot_names)}
