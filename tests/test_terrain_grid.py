"""The terrain tile grid: heights per tile type, the spawn pads, scaling by the standing height, determinism, the
mesh twin of the heightfield, and bodies resting on a stair tread with ``SolverMuJoCo`` for both representations."""

import dataclasses

import newton
import numpy as np
import pytest
import warp as wp

from manyquad.sim.terrain_config import TILE_TYPES, TerrainGridConfig
from manyquad.sim.terrain_grid import (
    TerrainGrid,
    add_grid_heightfield,
    add_grid_mesh,
    column_types,
    grid_mesh,
    make_grid_ground,
    make_terrain_grid,
    surface_counts,
)

SMALL = TerrainGridConfig(levels=3, columns=4, tile_size=2.0, cell=0.05, pad_size=1.0, seed=3)
"""3 levels x 4 columns of 2 m tiles: rough slope, stairs up, stairs down, obstacles (the default proportions)."""
SMOOTH = dataclasses.replace(SMALL, proportions=(1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0))
"""The same grid with flat, rough, slope-up and slope-down columns."""
STAIRS = dataclasses.replace(SMALL, columns=1, proportions=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0))
"""One column of stairs down, 3 levels."""
HEIGHTS = {"big": 0.5, "small": 0.25}
"""The reference robot (scale 1) and one half its size (scale 0.5)."""


@pytest.fixture(scope="module")
def stairs() -> TerrainGrid:
    return make_terrain_grid(SMALL, HEIGHTS)


@pytest.fixture(scope="module")
def smooth() -> TerrainGrid:
    return make_terrain_grid(SMOOTH, HEIGHTS)


def tile(t: TerrainGrid, robot: int, level: int, column: int) -> np.ndarray:
    """A tile's heights at its grid points (rows y, columns x), its centre in the middle."""
    g = t.grid
    half = round(t.tile_size[robot] / (2.0 * g.spacing))
    x, y = t.centre[robot, level, column]
    i, j = round((y - g.origin_y) / g.spacing), round((x - g.origin_x) / g.spacing)
    return g.heights[i - half : i + half + 1, j - half : j + half + 1].astype(np.float64)


def ray(t: TerrainGrid, robot: int, level: int, column: int) -> np.ndarray:
    """The heights from a tile's centre out to its +x border."""
    z = tile(t, robot, level, column)
    half = z.shape[0] // 2
    return z[half, half:]


def pad_cells(t: TerrainGrid, robot: int) -> int:
    """Half the pad's side in cells."""
    return round(t.scale[robot] * t.config.pad_size / (2.0 * t.config.cell))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"levels": 0}, "levels"),
        ({"columns": 2.5}, "columns"),
        ({"proportions": (1.0, 0.0)}, "proportions"),
        ({"proportions": (0.0,) * 8}, "proportions"),
        ({"proportions": (-1.0, 1, 1, 1, 1, 1, 1, 1)}, "proportions"),
        ({"tile_size": float("nan")}, "tile_size"),
        ({"cell": 0.0}, "cell"),
        ({"step_height": (0.05, -0.1)}, "step_height"),
        ({"obstacle_size": (1.0, 0.5)}, "obstacle_size"),
        ({"pad_size": 5.0}, "pad_size"),
        ({"region_gap": -1.0}, "region_gap"),
    ],
)
def test_grid_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TerrainGridConfig(**kwargs)


def test_columns_take_the_types_in_proportion():
    assert [TILE_TYPES[i] for i in column_types(SMALL)] == ["rough_slope", "stairs_up", "stairs_down", "obstacles"]
    assert [TILE_TYPES[i] for i in column_types(SMOOTH)] == ["flat", "rough", "slope_up", "slope_down"]
    counts = np.bincount(column_types(TerrainGridConfig(columns=20)), minlength=len(TILE_TYPES))
    assert dict(zip(TILE_TYPES, counts.tolist(), strict=True)) == {
        "flat": 0,
        "rough": 0,
        "slope_up": 1,
        "slope_down": 1,
        "rough_slope": 2,
        "stairs_up": 7,
        "stairs_down": 5,
        "obstacles": 4,
    }


def test_stairs_climb_and_descend_by_the_stated_step_height(stairs):
    for robot, h in enumerate(HEIGHTS.values()):
        for level in range(SMALL.levels):
            step = (0.05 + 0.18 * level / SMALL.levels) * h / 0.5
            for column, sign in ((1, 1.0), (2, -1.0)):  # stairs up, stairs down
                z = ray(stairs, robot, level, column)
                rise = np.diff(z)
                assert np.all(sign * rise >= -1e-6), (robot, level, column, z)
                risers = rise[np.abs(rise) > 1e-6]
                assert len(risers) == 2  # two treads between the pad and the border
                np.testing.assert_allclose(sign * risers, step, atol=1e-5)
                assert z[-1] == 0.0  # the border
                np.testing.assert_allclose(stairs.pad_height[robot, level, column], -sign * 2 * step, atol=1e-5)


def test_slopes_have_the_stated_gradient(smooth):
    for robot in range(len(HEIGHTS)):
        p = pad_cells(smooth, robot)
        for level in range(SMOOTH.levels):
            gradient = 0.4 * level / SMOOTH.levels
            for column, sign in ((2, 1.0), (3, -1.0)):  # slope up (pit), slope down (hill)
                z = ray(smooth, robot, level, column)
                np.testing.assert_allclose(np.diff(z[p:]) / SMOOTH.cell, sign * gradient, atol=1e-4)
                np.testing.assert_allclose(z[: p + 1], z[0], atol=1e-6)  # the pad
                assert z[-1] == 0.0


def test_every_pad_is_flat_at_the_spawn_height_and_every_border_at_zero(stairs, smooth):
    for t in (stairs, smooth):
        for robot in range(len(HEIGHTS)):
            p = pad_cells(t, robot)
            for level in range(t.config.levels):
                for column in range(t.config.columns):
                    z = tile(t, robot, level, column)
                    half = z.shape[0] // 2
                    pad = z[half - p : half + p + 1, half - p : half + p + 1]
                    np.testing.assert_allclose(pad, t.pad_height[robot, level, column], atol=1e-6)
                    x, y = t.centre[robot, level, column]
                    assert t.grid.height_at(x, y) == pytest.approx(t.pad_height[robot, level, column], abs=1e-6)
                    for border in (z[0], z[-1], z[:, 0], z[:, -1]):  # tiles join without a wall
                        assert not border.any()


def test_obstacles_and_bumps_stay_within_the_stated_heights(stairs, smooth):
    for robot, h in enumerate(HEIGHTS.values()):
        s = h / 0.5
        for level in range(SMALL.levels):
            d = level / SMALL.levels
            blocks = tile(stairs, robot, level, 3)
            top = (0.05 + 0.2 * d) * s
            assert np.abs(blocks).max() <= top + 1e-6
            assert np.abs(blocks).max() > 0.3 * top  # there are blocks
            bumps = tile(smooth, robot, level, 1)
            amplitude = (0.02 + 0.08 * d) * s
            assert np.abs(bumps).max() <= amplitude / 2 + 1e-6
            assert np.abs(bumps).max() > 0.4 * amplitude
            assert not tile(smooth, robot, level, 0).any()  # flat


def test_a_smaller_robot_gets_the_same_region_scaled(stairs, smooth):
    """Scale 0.5: half the tile, every height halved; on the deterministic tiles (stairs, slopes) the small region
    is the big one at every second grid point, halved."""
    np.testing.assert_allclose(stairs.tile_size, [2.0, 1.0])
    for t, columns in ((stairs, (1, 2)), (smooth, (2, 3))):
        for level in range(t.config.levels):
            for column in columns:
                big, small = tile(t, 0, level, column), tile(t, 1, level, column)
                np.testing.assert_allclose(small, 0.5 * big[::2, ::2], atol=1e-6)
        np.testing.assert_allclose(t.pad_height[1], 0.5 * t.pad_height[0], atol=1e-6)
    lo, hi = region_bounds(stairs)
    assert np.any((lo[0] >= hi[1] + SMALL.region_gap - 1e-9) | (lo[1] >= hi[0] + SMALL.region_gap - 1e-9))  # apart


def region_bounds(t: TerrainGrid) -> tuple[np.ndarray, np.ndarray]:
    """(robots, 2) lowest and highest x, y of each robot's region [m]."""
    half = 0.5 * t.tile_size[:, None]
    return t.centre.min(axis=(1, 2)) - half, t.centre.max(axis=(1, 2)) + half


def test_the_regions_of_sixteen_sizes_are_packed_apart():
    """Regions (of 2 levels x 3 columns here) as tall as 0.18 m to 1.07 m robots: a gap between any two, all inside
    the grid, and the grid at most twice their area."""
    config = TerrainGridConfig(levels=2, columns=3, tile_size=2.0, cell=0.05, region_gap=0.5)
    heights = {f"r{i}": h for i, h in enumerate(np.linspace(0.18, 1.07, 16))}
    t = make_terrain_grid(config, heights)
    lo, hi = region_bounds(t)
    for a in range(16):
        for b in range(a):
            apart = (lo[a] >= hi[b] + config.region_gap - 1e-9) | (lo[b] >= hi[a] + config.region_gap - 1e-9)
            assert apart.any(), (a, b)
    rows, cols = t.grid.heights.shape
    assert np.all(lo >= t.grid.origin_x + config.region_gap - 1e-9)
    assert np.all(hi[:, 0] <= t.grid.origin_x + (cols - 1) * config.cell - config.region_gap + 1e-9)
    assert np.all(hi[:, 1] <= t.grid.origin_y + (rows - 1) * config.cell - config.region_gap + 1e-9)
    area = np.prod(hi - lo, axis=1).sum()
    assert (rows - 1) * (cols - 1) * config.cell**2 < 2.0 * area


def test_the_grid_is_deterministic_from_its_seed(stairs):
    again = make_terrain_grid(SMALL, HEIGHTS)
    np.testing.assert_array_equal(again.grid.heights, stairs.grid.heights)
    other = make_terrain_grid(dataclasses.replace(SMALL, seed=4), HEIGHTS)
    assert not np.array_equal(other.grid.heights, stairs.grid.heights)
    np.testing.assert_array_equal(tile(other, 0, 2, 1), tile(stairs, 0, 2, 1))  # stairs draw nothing


def test_make_terrain_grid_rejects_bad_heights():
    with pytest.raises(ValueError, match="standing height of 'x'"):
        make_terrain_grid(SMALL, {"x": 0.0})
    with pytest.raises(ValueError, match="empty"):
        make_terrain_grid(SMALL, {})


def test_the_mesh_is_the_heightfield_surface(stairs):
    vertices, indices = grid_mesh(stairs.grid)
    rows, cols = stairs.grid.heights.shape
    counts = surface_counts(stairs)
    assert (
        counts["mesh_triangles"] == indices.size // 3 == 2 * (rows - 1) * (cols - 1) == 2 * counts["heightfield_cells"]
    )
    assert counts["mesh_vertices"] == len(vertices) == rows * cols
    np.testing.assert_array_equal(vertices[:, 2], stairs.grid.heights.ravel())
    np.testing.assert_allclose(vertices[:, 0].reshape(rows, cols)[0], stairs.grid.xs, atol=1e-5)
    a, b, c = (vertices[indices.reshape(-1, 3)[:, k]].astype(np.float64) for k in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 2] > 0.0)  # every normal points up
    # The triangles' centroids lie on the bilinear surface where it is planar (away from risers and edges).
    centroid = (a + b + c) / 3.0
    flat = np.abs(centroid[:, 2] - stairs.grid.height_at(centroid[:, 0], centroid[:, 1])) < 1e-6
    assert flat.mean() > 0.8


def test_ground_callables_add_one_static_shape(stairs):
    for representation, geo in (("heightfield", newton.GeoType.HFIELD), ("mesh", newton.GeoType.MESH)):
        scene = newton.ModelBuilder()
        make_grid_ground(stairs, representation)(scene)
        assert scene.shape_type == [geo] and scene.shape_body == [-1]
    with pytest.raises(ValueError, match="representation"):
        make_grid_ground(stairs, "voxels")


def _rest(t: TerrainGrid, representation: str, mujoco_contacts: bool, x: float, y: float, z: float) -> np.ndarray:
    """x, y, z [m] of a sphere (radius 0.04 m) and a box (half side 0.04 m), dropped from rest with their centres at
    ``(x, y -/+ 0.15, z)``, after 0.4 s on the ground ``t``."""
    wp.init()
    builder = newton.ModelBuilder()
    sphere = builder.add_body(xform=wp.transform((x, y - 0.15, z), wp.quat_identity()))
    builder.add_shape_sphere(sphere, radius=0.04)
    box = builder.add_body(xform=wp.transform((x, y + 0.15, z), wp.quat_identity()))
    builder.add_shape_box(box, hx=0.04, hy=0.04, hz=0.04)
    (add_grid_heightfield if representation == "heightfield" else add_grid_mesh)(builder, t)
    model = builder.finalize(device="cpu")
    solver = newton.solvers.SolverMuJoCo(model, use_mujoco_contacts=mujoco_contacts)
    state_0, state_1, control = model.state(), model.state(), model.control()
    pipeline = None if mujoco_contacts else newton.CollisionPipeline(model)
    contacts = None if pipeline is None else pipeline.contacts()
    for _ in range(80):
        if pipeline is not None:
            pipeline.collide(state_0, contacts)
        solver.step(state_0, state_1, control, contacts, 0.005)
        state_0, state_1 = state_1, state_0
    return state_0.body_q.numpy()[:, :3].astype(np.float64)


@pytest.mark.parametrize(
    ("representation", "mujoco_contacts", "bodies"),
    [
        # MuJoCo's own heightfield contacts hold a sphere (a foot) but keep a box rocking: only the sphere is checked.
        ("heightfield", True, 1),
        ("heightfield", False, 2),
        ("mesh", False, 2),  # MuJoCo would collide with the mesh's convex hull: Newton's contacts only
    ],
)
def test_a_sphere_and_a_box_rest_on_a_stair_tread(representation, mujoco_contacts, bodies):
    """On the first tread below the pad of the top stairs-down tile, 0.64 m from the centre (the tread spans 0.55 to
    0.80 m), the tread one riser below the pad: the bodies come to rest on it, sphere and box 4 cm above it."""
    stairs = make_terrain_grid(STAIRS, {"big": 0.5})  # a small ground: the solver's set-up takes less time
    robot, level, column = 0, 2, 0
    x, y = stairs.centre[robot, level, column] + np.array([0.64, 0.0])
    tread = stairs.grid.height_at(x, y)
    step = 0.05 + 0.18 * level / STAIRS.levels
    assert tread == pytest.approx(stairs.pad_height[robot, level, column] - step, abs=1e-6)
    rest = _rest(stairs, representation, mujoco_contacts, float(x), float(y), float(tread) + 0.05)[:bodies]
    np.testing.assert_allclose(rest[:, 2], tread + 0.04, atol=3e-3)
    np.testing.assert_allclose(stairs.grid.height_at(rest[:, 0], rest[:, 1]), tread, atol=1e-6)  # still on it
