"""``manyquad experiment open-loop``: every robot under a grid of constant CPG commands, no policy."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from evaluation_helpers import run_cli

from manyquad.envs import ManyQuadrupedEnv
from manyquad.errors import ManyquadError
from manyquad.evaluation.experiment_figures import open_loop_figure
from manyquad.evaluation.open_loop import (
    _cell_of_env,
    amplitude_of_action,
    command_levels,
    frequency_of_action,
    open_loop_grid,
    summary_rows,
)
from manyquad.policy.config import load_config, resolve_config_path


def _env_config(name: str = "cpu"):
    return dataclasses.replace(load_config(resolve_config_path(name)).env, use_graph=False)


def test_every_env_runs_the_command_of_its_row():
    """Two robots of two topology groups (the env interleaves their envs): after the rollout, each env's CPG holds
    the amplitude and frequency its row says (no filter in ``cpu``), and every cell of each robot is one row."""
    built = []

    def factory(cfg):
        built.append(ManyQuadrupedEnv(cfg))
        return built[-1]

    rows = open_loop_grid(
        _env_config(), ["a1", "dog1"], levels=2, envs_per_cell=2, seconds=0.3, warmup_s=0.1, env_factory=factory
    )
    assert [(r["robot"], r["amplitude_action"], r["frequency_action"]) for r in rows] == [
        (robot, a, f) for robot in ("a1", "dog1") for a in (-1.0, 1.0) for f in (-1.0, 1.0)
    ]
    env = built[0]
    m = env.metrics()
    cells = _cell_of_env(env.env_robot, 2)
    for i in range(env.num_envs):
        row = rows[4 * int(env.env_robot[i]) + int(cells[i])]
        if m["fell"][i]:
            continue  # reset on this very step: the oscillators rest until the next one
        np.testing.assert_allclose(m["cpg_amplitude_command"][i].numpy(), row["amplitude_mu"], rtol=1e-6)
        np.testing.assert_allclose(m["cpg_frequency"][i].numpy(), row["frequency_hz"], rtol=1e-5, atol=1e-6)


def test_cells_follow_each_robots_own_env_order():
    env_robot = torch.tensor([0, 1, 0, 1, 1, 0, 0, 1, 2])
    assert _cell_of_env(env_robot, 2).tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 0]


def test_the_table_maps_actions_as_the_cpg_does():
    rng = np.random.default_rng()
    for a in [-1.0, 1.0, 0.0, -3.0, 2.5, *rng.uniform(-2.0, 2.0, 20)]:
        u = min(max(a, -1.0), 1.0)
        assert amplitude_of_action(a) == pytest.approx(0.5 + (u + 1.0) / 2.0 * 3.5)
        f_min = float(rng.uniform(0.0, 4.9))
        assert frequency_of_action(a, f_min) == pytest.approx(f_min + (u + 1.0) / 2.0 * (5.0 - f_min))
    np.testing.assert_allclose(command_levels(3), [-1.0, 0.0, 1.0])


def test_summary_picks_the_fastest_cell_without_a_fall():
    rows = [
        {"robot": "x", "forward_velocity": 0.9, "falls": 2, "amplitude_mu": 4.0, "frequency_hz": 5.0},
        {"robot": "x", "forward_velocity": 0.4, "falls": 0, "amplitude_mu": 2.25, "frequency_hz": 2.5},
        {"robot": "x", "forward_velocity": 0.05, "falls": 0, "amplitude_mu": 0.5, "frequency_hz": 0.0},
        {"robot": "y", "forward_velocity": -0.3, "falls": 1, "amplitude_mu": 0.5, "frequency_hz": 5.0},
    ]
    x, y = summary_rows(rows)
    assert (x["best_forward_velocity"], x["best_frequency_hz"], x["forward_cells"], x["falls"]) == (0.4, 2.5, 1, 2)
    assert (y["best_forward_velocity"], y["forward_cells"], y["best_falls"]) == (-0.3, 0, 1)  # every cell falls


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"levels": 1}, "levels must be an integer >= 2"),
        ({"envs_per_cell": 0}, "envs per cell must be a positive integer"),
        ({"seconds": 1.0, "warmup_s": 1.0}, "warm-up"),
    ],
)
def test_bad_grid_settings_are_refused_before_any_simulation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        open_loop_grid(_env_config(), ["a1"], **kwargs)


def test_the_command_writes_table_json_and_figure(tmp_path):
    out, png = tmp_path / "grid.json", tmp_path / "grid.png"
    argv = ["experiment", "open-loop", "--config", "cpu", "--robots", "solo", "--levels", 2, "--envs", 1]
    stdout = run_cli([*argv, "--seconds", 0.2, "--warmup", 0.1, "--json", out, "--figure", png])
    report = json.loads(out.read_text())
    assert len(report["rows"]) == 4 and {r["robot"] for r in report["rows"]} == {"solo"}
    assert "cells forward" in stdout and png.stat().st_size > 0


def test_the_command_names_a_bad_config(tmp_path, capsys):
    from manyquad.cli import main

    with pytest.raises(ManyquadError, match="no config 'nosuch'"):
        main(["--debug", "experiment", "open-loop", "--config", "nosuch"])


def test_the_figure_refuses_no_rows(tmp_path):
    with pytest.raises(ValueError, match="no rows"):
        open_loop_figure([], tmp_path / "x.png")


def test_long_grids_report_progress():
    lines = []
    open_loop_grid(_env_config(), ["solo"], levels=2, envs_per_cell=1, seconds=1.2, warmup_s=0.1, progress=lines.append)
    assert len(lines) == 1 and lines[0].startswith("open-loop: 1.0/1.2 s simulated, 4 envs") and "ETA" in lines[0]
