"""The env's terrain option: config checks, the ground-height kernel, and robots standing on a heightfield."""

import newton
import numpy as np
import pytest
import torch
import warp as wp

from manyquad.envs import EnvConfig, ManyQuadrupedEnv, ResetConfig, TerrainConfig
from manyquad.envs.env import FOOT_CONTACT_HEIGHT
from manyquad.evaluation.recorder import RolloutRecorder
from manyquad.evaluation.terrain import terrain_contact
from manyquad.kernels import env_step as k
from manyquad.sim.terrain import FLAT_GRID, HeightGrid, make_ground


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "stairs"}, "kind"),
        ({"kind": "heightfield", "roughness": -0.01}, "roughness"),
        ({"roughness": float("nan")}, "roughness"),
        ({"cell": 0.0}, "cell"),
        ({"flat_x": -1.0}, "flat_x"),
    ],
)
def test_terrain_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TerrainConfig(**kwargs)


def test_default_terrain_is_the_ground_plane():
    assert EnvConfig(robots={"a1": 1}).terrain == TerrainConfig(kind="flat")
    ground, grid = make_ground(TerrainConfig())
    assert grid is FLAT_GRID and grid.heights.shape == (1, 1) and not grid.heights.any()
    scene = newton.ModelBuilder()
    ground(scene)
    assert scene.shape_type == [newton.GeoType.PLANE]


def _bilinear_reference(z: np.ndarray, x0: float, y0: float, h: float, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """float64 bilinear interpolation of z (rows = y) at the points; 0 outside the grid."""
    out = np.zeros(len(x))
    rows, cols = z.shape
    for n, (px, py) in enumerate(zip(x, y, strict=True)):
        fx, fy = (px - x0) / h, (py - y0) / h
        if not (0.0 <= fx <= cols - 1 and 0.0 <= fy <= rows - 1):
            continue
        j, i = min(int(fx), cols - 2), min(int(fy), rows - 2)
        u, v = fx - j, fy - i
        out[n] = (1 - v) * (z[i, j] * (1 - u) + z[i, j + 1] * u) + v * (z[i + 1, j] * (1 - u) + z[i + 1, j + 1] * u)
    return out


def _kernel_heights(grid: HeightGrid, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    points = wp.array(np.stack([x, y], axis=1).astype(np.float32), dtype=wp.vec2, device="cpu")
    out = wp.zeros(len(x), dtype=float, device="cpu")
    inputs = [grid.to_device("cpu"), grid.origin_x, grid.origin_y, grid.spacing, points]
    wp.launch(k.sample_ground_height, dim=len(x), inputs=inputs, outputs=[out], device="cpu")
    return out.numpy()


def test_ground_height_kernel_matches_numpy_bilinear():
    rng = np.random.default_rng(7)
    grid = HeightGrid(
        heights=rng.uniform(-0.05, 0.05, (7, 11)).astype(np.float32), origin_x=-1.3, origin_y=0.4, spacing=0.25
    )
    # The grid spans x in [-1.3, 1.2], y in [0.4, 1.9]: sample inside it and a margin around it.
    x = rng.uniform(-1.8, 1.7, 2000).astype(np.float32).astype(np.float64)
    y = rng.uniform(0.0, 2.3, 2000).astype(np.float32).astype(np.float64)
    x[:3], y[:3] = [-1.3, 1.2 - 1e-4, 0.0], [0.4, 1.9 - 1e-4, 1.9 - 1e-4]  # a corner and near the far edges
    reference = _bilinear_reference(grid.heights.astype(np.float64), -1.3, 0.4, 0.25, x, y)
    inside = (x >= -1.3) & (x <= 1.2) & (y >= 0.4) & (y <= 1.9)
    assert 0.3 < inside.mean() < 0.9  # both cases well sampled
    np.testing.assert_allclose(_kernel_heights(grid, x, y), reference, rtol=0, atol=2e-6)
    assert np.all(_kernel_heights(grid, x[~inside], y[~inside]) == 0.0)
    np.testing.assert_allclose(grid.height_at(x, y), reference, rtol=0, atol=1e-12)
    assert np.all(_kernel_heights(FLAT_GRID, x, y) == 0.0)


def test_standing_on_a_heightfield_reads_contact_on_the_bumps():
    reset = ResetConfig(yaw_range=0.0, joint_noise=0.0, random_phase=False)
    # No flat pad: every foot stands on the bumps (seed 1: all 12 feet reach the ground).
    terrain = TerrainConfig(kind="heightfield", roughness=0.04, flat_x=0.0, ramp=0.05, length=5.0, seed=1)
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 1, "anymal_c": 1, "dog2": 1}, reset=reset, terrain=terrain))
    g = env.groups[0]
    assert newton.GeoType.HFIELD in g.model.shape_type.numpy()[g.model.shape_world.numpy() == -1]
    recorder = RolloutRecorder(env)
    hold = torch.full((env.num_envs, 8), -1.0)  # mu = 0.5, f = 0: a standing robot
    for _ in range(100):  # 1 s
        obs, _, dones, _ = env.step(hold)
        recorder.record()
        assert not dones.any()
    assert torch.isfinite(obs["policy"]).all() and env.nan_resets == 0
    foot_pos = recorder.finish().data["foot_pos_w"][-1]  # (envs, 4, 3) [m]
    radius = np.array([a.params.foot_radius for grp in env.groups for a in grp.assets])[:, None]
    flags = env.metrics()["foot_contact"].numpy()
    c0 = sum(size for name, size in k.OBS_LAYOUT[:3])
    np.testing.assert_array_equal(obs["policy"][:, c0 : c0 + 4].numpy(), flags)
    assert np.all(flags == 1.0)
    np.testing.assert_array_equal(flags, terrain_contact(env.ground_grid, foot_pos, radius, FOOT_CONTACT_HEIGHT))
    above_plane = foot_pos[..., 2] - radius < FOOT_CONTACT_HEIGHT
    assert np.any(flags != above_plane)  # a foot on a bump: the z = 0 test would miss its contact
