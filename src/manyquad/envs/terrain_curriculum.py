"""The terrain curriculum: each env's tile (level, column) of its robot's region of a terrain grid, moved at reset.

At a reset an env that walked farther than half a tile from its spawn point [m] moves up a level; one that covered
less than half its commanded distance (``|commanded velocity| * episode time`` [m]) moves down one (never below level
0); one that moves up from the top level goes to a level drawn uniformly from all levels. Start levels are drawn
uniformly in ``[0, max_start_level]``; the columns (tile types) are dealt round-robin over each robot's envs, so
every robot sees every type. Torch tensors on one device, vectorized over the envs; the draws come from the
curriculum's own seeded generator, so a run is deterministic from its seed. The tile layout comes from
:class:`manyquad.sim.terrain_grid.TerrainGrid` (``centre``, ``pad_height``, ``tile_size``).
"""

from __future__ import annotations

import numpy as np
import torch


class TerrainCurriculum:
    """Per env a terrain level and column, their spawn points, and the promotion rule (see the module docstring)."""

    def __init__(
        self,
        centre: np.ndarray,
        pad_height: np.ndarray,
        tile_size: np.ndarray,
        env_robot: np.ndarray,
        *,
        max_start_level: int = 0,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ):
        """``centre``: (robots, levels, columns, 2) tile centres x, y [m]; ``pad_height``: (robots, levels, columns)
        spawn pad heights [m]; ``tile_size``: (robots,) tile sides [m]; ``env_robot``: (envs,) each env's robot index;
        ``max_start_level``: the highest start level."""
        robots, levels, columns = pad_height.shape
        if centre.shape != (robots, levels, columns, 2) or tile_size.shape != (robots,):
            raise ValueError(
                f"TerrainCurriculum: centre {centre.shape} and tile_size {tile_size.shape} do not match"
                f" pad_height {pad_height.shape}"
            )
        env_robot = np.asarray(env_robot)
        if env_robot.ndim != 1 or env_robot.size == 0 or env_robot.min() < 0 or env_robot.max() >= robots:
            raise ValueError(f"TerrainCurriculum.env_robot must be (envs,) robot indices in [0, {robots})")
        if not 0 <= max_start_level < levels:
            raise ValueError(f"TerrainCurriculum.max_start_level must be in [0, {levels}), got {max_start_level}")
        self.device = torch.device(device)
        self.levels, self.columns = levels, columns
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        self.centre = torch.as_tensor(centre, dtype=torch.float32, device=self.device)
        self.pad_height = torch.as_tensor(pad_height, dtype=torch.float32, device=self.device)
        self.env_robot = torch.as_tensor(env_robot, dtype=torch.long, device=self.device)
        self.robot_count = robots
        self.env_tile_size = torch.as_tensor(tile_size, dtype=torch.float32, device=self.device)[self.env_robot]
        """(envs,) the side of each env's tiles [m]."""
        rank = np.zeros(env_robot.size, dtype=np.int64)  # each env's index among its robot's envs
        for r in range(robots):
            rank[env_robot == r] = np.arange(np.count_nonzero(env_robot == r))
        self.column = torch.as_tensor(rank % columns, dtype=torch.long, device=self.device)
        """(envs,) each env's tile column."""
        self.level = self._draw(env_robot.size, max_start_level + 1)
        """(envs,) each env's difficulty level."""

    def _draw(self, count: int, high: int) -> torch.Tensor:
        return torch.randint(0, high, (count,), generator=self.generator, device=self.device)

    def propose(self, distance: torch.Tensor, command_distance: torch.Tensor) -> torch.Tensor:
        """(envs,) the level each env would move to if it were reset now (the module docstring's rule), levels
        unchanged: with :meth:`commit` the env decides every env's next spawn point before the step whose done flags
        it cannot see from the host; no indexing by ids, so no host synchronization.

        ``distance``: (envs,) horizontal distance each walked from its spawn point [m];
        ``command_distance``: (envs,) ``|commanded velocity| * episode time`` [m].
        """
        up = distance > 0.5 * self.env_tile_size
        down = (distance < 0.5 * command_distance) & ~up
        level = self.level + up.long() - down.long()
        top = level >= self.levels
        return torch.where(top, self._draw(level.numel(), self.levels), level.clamp(min=0))

    def commit(self, reset: torch.Tensor, level: torch.Tensor) -> None:
        """Give the envs where ``reset`` (envs,) bool is set the ``level`` (envs,) of :meth:`propose`."""
        self.level.copy_(torch.where(reset, level, self.level))

    def spawn_points(self, level: torch.Tensor) -> torch.Tensor:
        """(envs, 3) each env's spawn point on its tile at ``level`` (envs,): the tile's centre at the height of its
        spawn pad [m] (the point under the robot's feet: add the standing height for the base)."""
        xy = self.centre[self.env_robot, level, self.column]
        return torch.cat([xy, self.pad_height[self.env_robot, level, self.column, None]], dim=1)

    def mean_level(self) -> torch.Tensor:
        """(robots,) each robot's mean level over its envs (NaN for a robot without envs), for logging."""
        total = torch.zeros(self.robot_count, device=self.device).index_add_(0, self.env_robot, self.level.float())
        count = torch.bincount(self.env_robot, minlength=self.robot_count).float()
        return total / count
