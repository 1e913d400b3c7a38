"""The env on a terrain grid: each env spawns on its curriculum tile, the curriculum moves levels at reset by the
distance walked against the commanded distance, the levels are logged, and the grid's config keys parse from TOML."""

import numpy as np
import pytest
import torch
import warp as wp

from manyquad.envs import EnvConfig, ManyQuadrupedEnv
from manyquad.envs.config import CommandConfig
from manyquad.envs.grid_terrain import LEVEL_LOG_PREFIX
from manyquad.policy.config import ConfigError, config_from_dict
from manyquad.sim.terrain_config import TerrainConfig, TerrainGridConfig

GRID = TerrainGridConfig(levels=3, columns=2, tile_size=2.0, max_start_level=2, seed=1)
"""3 levels x 2 columns (stairs up, obstacles) of 2 m tiles at the reference height: a few thousand grid points."""
ROBOTS = {"a1": 2, "dog1": 2}
"""A 12-joint and a 16-joint robot (two topology groups), two envs each."""


def base_q(env: ManyQuadrupedEnv) -> torch.Tensor:
    """(envs, 3) base x, y, z [m] (views of the groups' states, in env row order)."""
    views = [
        wp.to_torch(rt.group.state_0.joint_q.reshape((rt.group.world_count, rt.group.coord_stride)))
        for rt in env._runtimes
    ]
    return torch.cat([v[:, :3] for v in views])


@pytest.fixture(scope="module")
def env() -> ManyQuadrupedEnv:
    commands = CommandConfig(
        enabled=True, lin_vel_x=[1.0, 1.0], lin_vel_y=[0.0, 0.0], yaw_rate=[0.0, 0.0], zero_fraction=0.0
    )
    cfg = EnvConfig(
        robots=ROBOTS, terrain=TerrainConfig(kind="grid", grid=GRID), commands=commands, episode_length_s=2.0
    )
    return ManyQuadrupedEnv(cfg)


def test_every_env_spawns_on_its_tile_above_its_pad(env):
    tiles, c = env.terrain_grid, env._grid_spawns.curriculum
    region = tiles.robot_index(env.robot_names)[env.env_robot.numpy()]
    level, column = c.level.numpy(), c.column.numpy()
    q = base_q(env).numpy()
    centre = tiles.centre[region, level, column]
    np.testing.assert_allclose(q[:, :2], centre, atol=1e-5)  # right after the reset: exactly on the centre
    pad = tiles.pad_height[region, level, column]
    assert (q[:, 2] > pad + 0.1).all()  # the base stands above its pad (robots 0.3 m tall and more)
    assert set(column.tolist()) == {0, 1} and level.max() <= GRID.max_start_level


def test_a_reset_promotes_the_far_walker_demotes_the_short_one_and_logs_levels(env):
    zero = torch.zeros(env.num_envs, env.num_actions)
    env.step(zero)
    c = env._grid_spawns.curriculum
    c.level[:] = 1
    tiles = env.terrain_grid
    far = 0  # an A1 env: moved a whole tile (its 1.2 m) away from its spawn point, above the ground
    views = [
        wp.to_torch(rt.group.state_0.joint_q.reshape((rt.group.world_count, rt.group.coord_stride)))
        for rt in env._runtimes
    ]
    views[0][far, 1] += float(tiles.tile_size[tiles.robot_index(["a1"])[0]])
    views[0][far, 2] += 0.3
    env.episode_length_buf = torch.full((env.num_envs,), env.max_episode_length - 2)
    env.step(zero)  # the next spawn points are proposed from here: 1 m/s for 2 s commanded, almost nothing walked
    _, _, done, extras = env.step(zero)  # every env times out and resets
    assert done.all()
    expected = [2, 0, 0, 0]  # far: up; the others fell short of half their commanded distance: down
    assert c.level.tolist() == expected
    region = tiles.robot_index(env.robot_names)[env.env_robot.numpy()]
    centre = tiles.centre[region, np.array(expected), c.column.numpy()]
    np.testing.assert_allclose(base_q(env).numpy()[:, :2], centre, atol=1e-5)
    log = {k: float(v) for k, v in extras["log"].items() if k.startswith(LEVEL_LOG_PREFIX)}
    assert log == {f"{LEVEL_LOG_PREFIX}a1": 1.0, f"{LEVEL_LOG_PREFIX}dog1": 0.0}
    assert env.terrain_levels() == {"a1": 1.0, "dog1": 0.0}


def test_without_commands_the_curriculum_measures_against_v_max():
    """A forward task's env (no velocity commands): an env that walked almost nothing in 2 s, against v_max = 1.5 m/s
    as its commanded speed, moves down a level at its reset."""
    cfg = EnvConfig(robots={"a1": 1}, terrain=TerrainConfig(kind="grid", grid=GRID), episode_length_s=2.0)
    env = ManyQuadrupedEnv(cfg)
    zero = torch.zeros(env.num_envs, env.num_actions)
    env.step(zero)
    c = env._grid_spawns.curriculum
    c.level[:] = 1
    env.episode_length_buf = torch.full((env.num_envs,), env.max_episode_length - 2)
    env.step(zero)
    _, _, done, _ = env.step(zero)
    assert done.all() and c.level.tolist() == [0]


def test_the_grid_parses_from_toml_tables():
    data = {
        "env": {
            "robots": ["a1"],
            "envs_per_robot": 1,
            "terrain": {"kind": "grid", "grid": {"levels": 4, "cell": 0.1, "slope": [0.0, 0.3], "ground": "mesh"}},
        },
        "runner": {"max_iterations": 1},
    }
    grid = config_from_dict(data).env.terrain.grid
    assert (grid.levels, grid.slope, grid.ground) == (4, (0.0, 0.3), "mesh")


@pytest.mark.parametrize(
    ("grid", "match"),
    [
        ({"ground": "bricks"}, r"\[env.terrain.grid\].*ground"),
        ({"levels": 0}, "levels"),
        ({"max_start_level": 3, "levels": 3}, "max_start_level"),
        ({"cell": 0.5}, "cell"),
        ({"tiles": 3}, r"\[env.terrain.grid\].tiles: unknown key"),
    ],
)
def test_bad_grid_values_name_their_field(grid, match):
    data = {"env": {"robots": {"a1": 1}, "terrain": {"kind": "grid", "grid": grid}}, "runner": {"max_iterations": 1}}
    with pytest.raises(ConfigError, match=match):
        config_from_dict(data)
