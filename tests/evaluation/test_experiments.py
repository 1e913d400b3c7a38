"""The paper's experiments as commands (short runs of the tiny policy) and the terrain they use."""

from __future__ import annotations

import json
import math

import newton
import numpy as np
import pytest
from evaluation_helpers import run_cli

from manyquad.envs import EnvConfig, ManyQuadrupedEnv, TerrainConfig
from manyquad.envs.env import FOOT_CONTACT_HEIGHT
from manyquad.evaluation.recorder import RolloutRecorder
from manyquad.evaluation.terrain import terrain_contact
from manyquad.sim.terrain import heightfield_grid


def test_heldout_table(checkpoint, tmp_path):
    out = tmp_path / "heldout.json"
    stdout = run_cli(["experiment", "heldout", "--checkpoint", checkpoint, "--seconds", 0.5, "--json", out])
    rows = json.loads(out.read_text())["rows"]
    assert {(row["robot"], row["trained"]) for row in rows} == {
        ("a1", "yes"), ("dog1", "yes"), ("hyq", "held out"), ("dog3", "held out"), ("b1", "held out"),
    }  # fmt: skip
    assert "held out" in stdout


def test_heldout_baseline_plays_the_same_initial_states(checkpoint, tmp_path):
    """The baseline policy plays the same robots from the same initial states: against itself, every ratio is 1."""
    out = tmp_path / "heldout.json"
    argv = ["experiment", "heldout", "--checkpoint", checkpoint, "--baseline", checkpoint, "--seconds", 0.3]
    stdout = run_cli([*argv, "--envs", 1, "--json", out])
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 5 and "v / baseline" in stdout
    for row in rows:
        assert row["baseline_forward_velocity"] == pytest.approx(row["forward_velocity"], abs=1e-9)
        assert row["baseline_falls"] == row["falls"]
        if abs(row["forward_velocity"]) > 1e-6:
            assert row["velocity_ratio"] == pytest.approx(1.0)


def test_payload_table(checkpoint, tmp_path):
    out = tmp_path / "payload.json"
    argv = ["experiment", "payload", "--checkpoint", checkpoint, "--loads", "0,15", "--seconds", 0.5, "--json", out]
    stdout = run_cli(argv)
    rows = json.loads(out.read_text())["rows"]
    assert [row["load_kg"] for row in rows] == [0.0, 15.0] and "load [kg]" in stdout
    assert rows[1]["mass_kg"] == rows[0]["mass_kg"] + 15.0  # CoT counts the load
    assert all(math.isfinite(row["forward_velocity"]) for row in rows)


def test_terrain_table(checkpoint, tmp_path):
    out = tmp_path / "terrain.json"
    argv = ["experiment", "terrain", "--checkpoint", checkpoint, "--robots", "a1", "--seconds", 0.5, "--json", out]
    run_cli(argv)
    rows = json.loads(out.read_text())["rows"]
    assert [row["ground"] for row in rows] == ["flat", "rough 2 cm"]


def test_zero_shot_table_takes_robot_files_and_plots_payload(checkpoint, tmp_path):
    import shutil

    from manyquad.assets import ASSET_DIR

    robot = tmp_path / "my_go1.usda"
    shutil.copy(ASSET_DIR / "go1.usda", robot)
    out = tmp_path / "zero.json"
    argv = ["experiment", "zero-shot", "--checkpoint", checkpoint, "--robots", f"{robot},a1", "--seconds", 0.3]
    stdout = run_cli([*argv, "--envs", 1, "--json", out])
    rows = json.loads(out.read_text())["rows"]
    assert {(row["robot"], row["trained"]) for row in rows} == {(str(robot), "held out"), ("a1", "yes")}
    assert str(robot) in stdout
    figure = tmp_path / "payload.png"
    argv = ["experiment", "payload", "--checkpoint", checkpoint, "--loads", "0,5", "--seconds", 0.3, "--envs", 1]
    run_cli([*argv, "--figure", figure])
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_terrain_levels_and_their_figure(checkpoint, tmp_path):
    from manyquad.evaluation.experiment_figures import condition_figure
    from manyquad.evaluation.experiments import terrain

    rows = terrain(checkpoint, ["a1"], roughness=[0.04, 0.02], seconds=0.3, envs_per_robot=1)
    assert [row["ground"] for row in rows] == ["flat", "rough 2 cm", "rough 4 cm"]
    assert [row["roughness_m"] for row in rows] == [0.0, 0.02, 0.04]
    path = condition_figure(rows, "roughness_m", "roughness [m]", tmp_path / "terrain.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    with pytest.raises(ValueError, match="no rows"):
        condition_figure([], "roughness_m", "roughness [m]", tmp_path / "none.png")


def test_terrain_heights():
    terrain = TerrainConfig(kind="heightfield", roughness=0.04, length=5.0, seed=3)
    field = heightfield_grid(terrain)
    z = field.heights.astype(np.float64)
    assert z.shape == (len(field.ys), len(field.xs))
    assert np.all(np.abs(z) <= 0.02) and np.ptp(z) > 0.03
    assert np.all(z[:, np.abs(field.xs) <= terrain.flat_x] == 0.0)  # the start is flat
    j, i = 40, 7
    assert math.isclose(float(field.height_at(field.xs[j], field.ys[i])), z[i, j], abs_tol=1e-12)
    mid = field.height_at(0.5 * (field.xs[j] + field.xs[j + 1]), field.ys[i])
    assert math.isclose(float(mid), 0.5 * (z[i, j] + z[i, j + 1]), abs_tol=1e-12)


def test_env_on_terrain_keeps_its_shape_layout_and_steps():
    terrain = TerrainConfig(kind="heightfield", roughness=0.03, length=5.0)
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 1, "go1": 1}, use_graph=False, terrain=terrain))
    field = env.ground_grid
    g = env.groups[0]
    shape_type, shape_world = g.model.shape_type.numpy(), g.model.shape_world.numpy()
    assert np.count_nonzero(shape_world == -1) == 1  # one global ground shape, as the env's indexing assumes
    assert shape_type[shape_world == -1][0] == newton.GeoType.HFIELD
    assert np.all(shape_type[g.foot_shape.numpy()] == newton.GeoType.SPHERE)
    recorder = RolloutRecorder(env)
    for _ in range(20):
        env.step(env._action_t.clone())
        recorder.record()
    rec = recorder.finish()
    assert np.all(np.isfinite(rec.data["foot_pos_w"])) and env.nan_resets == 0
    radius = np.array([a.params.foot_radius for a in g.assets])[None, :, None]
    contact = terrain_contact(field, rec.data["foot_pos_w"], radius, FOOT_CONTACT_HEIGHT)
    assert np.array_equal(contact, rec.data["foot_contact"])  # the env and the host test the same field
