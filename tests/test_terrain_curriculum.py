"""The terrain curriculum: start levels, columns per robot, moves up and down at reset, spawn points, mean levels."""

import numpy as np
import pytest
import torch

from manyquad.envs.terrain_curriculum import TerrainCurriculum
from manyquad.sim.terrain_config import TerrainGridConfig
from manyquad.sim.terrain_grid import make_terrain_grid

GRID = make_terrain_grid(TerrainGridConfig(levels=5, columns=4, tile_size=2.0), {"big": 0.5, "small": 0.25})
"""2 robots x 5 levels x 4 columns; tiles of 2 m and 1 m."""
ENV_ROBOT = GRID.robot_index(["big", "small"] * 50)
"""100 envs, robots interleaved."""


def curriculum(max_start_level: int = 0, seed: int = 0, env_robot: np.ndarray = ENV_ROBOT) -> TerrainCurriculum:
    return TerrainCurriculum(
        GRID.centre, GRID.pad_height, GRID.tile_size, env_robot, max_start_level=max_start_level, seed=seed
    )


def test_start_levels_stay_at_or_below_the_max_and_follow_the_seed():
    c = curriculum(max_start_level=2, seed=5)
    assert c.level.min() >= 0 and c.level.max() == 2  # 100 draws from {0, 1, 2} reach 2
    torch.testing.assert_close(curriculum(max_start_level=2, seed=5).level, c.level)
    assert not torch.equal(curriculum(max_start_level=2, seed=6).level, c.level)
    assert not curriculum().level.any()


def test_each_robot_gets_every_column_in_turn():
    c = curriculum()
    for robot in (0, 1):
        columns = c.column[torch.as_tensor(ENV_ROBOT == robot)]
        assert columns[:8].tolist() == [0, 1, 2, 3, 0, 1, 2, 3]


def _reset(c: TerrainCurriculum, ids: torch.Tensor, distance: torch.Tensor, commanded: torch.Tensor) -> torch.Tensor:
    """The envs ``ids`` reset after walking ``distance`` against ``commanded`` [m] (the others stood, uncommanded);
    the proposed levels of every env."""
    n = len(ENV_ROBOT)
    walked, asked = torch.zeros(n), torch.zeros(n)
    walked[ids], asked[ids] = distance, commanded
    reset = torch.zeros(n, dtype=torch.bool)
    reset[ids] = True
    proposed = c.propose(walked, asked)
    c.commit(reset, proposed)
    return proposed


def test_a_reset_moves_up_down_or_keeps_the_level():
    c = curriculum()
    ids = torch.arange(6)
    c.level[ids] = torch.tensor([2, 2, 2, 0, 2, 2])
    c.level[6] = 3  # proposed a move up below (it walked far) but not reset: it keeps its level
    # Tiles: 2 m (robot 0, even envs), 1 m (robot 1, odd envs). Promotion beyond half a tile.
    distance = torch.tensor([1.1, 0.6, 0.9, 0.1, 0.3, 0.4])
    commanded = torch.tensor([4.0, 4.0, 1.0, 4.0, 0.4, 1.0])
    n = len(ENV_ROBOT)
    walked, asked = torch.zeros(n), torch.zeros(n)
    walked[:6], asked[:6] = distance, commanded
    walked[6] = 5.0
    proposed = c.propose(walked, asked)
    assert proposed[6] == 4
    c.commit(torch.arange(n) < 6, proposed)
    # up (1.1 > 1); up (0.6 > 0.5, though short of its command); kept (0.9: not far, not short of 0.5);
    # down but not below 0; kept (0.3 > 0.2); down (0.4 < 0.5)
    assert c.level[ids].tolist() == [3, 3, 2, 0, 2, 1]
    assert c.level[6] == 3 and not c.level[7:].any()  # the others were not reset


def test_envs_clearing_the_top_level_go_to_a_random_level():
    c = curriculum(seed=1)
    c.level[:] = c.levels - 1
    ids = torch.arange(len(ENV_ROBOT))
    _reset(c, ids, torch.full((len(ids),), 10.0), torch.zeros(len(ids)))
    assert c.level.min() >= 0 and c.level.max() < c.levels
    assert len(set(c.level.tolist())) == c.levels  # 100 draws reach every level
    c.level[:] = 1
    _reset(c, ids, torch.zeros(len(ids)), torch.zeros(len(ids)))  # no command: nothing to fall short of
    assert (c.level == 1).all()


def test_spawn_is_the_tile_centre_on_its_pad():
    c = curriculum()
    ids = torch.tensor([0, 1, 7])
    c.level[ids] = torch.tensor([4, 3, 1])
    spawn = c.spawn_points(c.level)[ids].numpy()
    robot, level, column = ENV_ROBOT[[0, 1, 7]], np.array([4, 3, 1]), c.column[ids].numpy()
    np.testing.assert_allclose(spawn[:, :2], GRID.centre[robot, level, column], atol=1e-5)
    np.testing.assert_allclose(spawn[:, 2], GRID.pad_height[robot, level, column], atol=1e-6)
    np.testing.assert_allclose(spawn[:, 2], GRID.grid.height_at(spawn[:, 0], spawn[:, 1]), atol=1e-6)
    assert spawn[1, 2] > 0.0  # env 1: column 0 (rough slope), level 3: its pad tops a hill
    proposed = _reset(c, ids, torch.zeros(3), torch.zeros(3))  # nothing walked, nothing asked: levels kept
    torch.testing.assert_close(c.spawn_points(proposed), c.spawn_points(c.level))


def test_mean_level_per_robot():
    c = curriculum()
    c.level[torch.as_tensor(ENV_ROBOT == 0)] = 4
    c.level[1] = 2
    torch.testing.assert_close(c.mean_level(), torch.tensor([4.0, 2.0 / 50]))


def test_bad_arguments_are_rejected():
    with pytest.raises(ValueError, match="max_start_level"):
        curriculum(max_start_level=5)
    with pytest.raises(ValueError, match="env_robot"):
        curriculum(env_robot=np.array([0, 2]))
    with pytest.raises(ValueError, match="no region for robots"):
        GRID.robot_index(["big", "medium"])
    with pytest.raises(ValueError, match="tile_size"):
        TerrainCurriculum(GRID.centre, GRID.pad_height, GRID.tile_size[:1], ENV_ROBOT)
