"""``manyquad curves``: a run's per-robot training curves, read back from its TensorBoard events and plotted."""

import json
import shutil

import numpy as np
import pytest
from training_helpers import run_cli

from manyquad.cli import main
from manyquad.errors import ManyquadError
from manyquad.training.curves import read_curves, robot_spread, smooth


def test_curves_of_the_quick_run_have_one_point_per_iteration_per_robot(quick_run, env_factory, tmp_path):
    run, _ = quick_run
    curves = read_curves(run)
    np.testing.assert_array_equal(curves.samples, [384, 768])  # 16 envs x 24 steps per iteration
    assert len(curves.robots) == 16
    for stats in curves.robots.values():
        expected = {"forward_velocity", "fall_rate"} | ({"episode_length"} if env_factory is None else set())
        assert expected <= set(stats)  # the fake env logs no episode lengths
        assert all(v.shape == (2,) and np.isfinite(v).all() for v in stats.values())
    out = run_cli(["curves", run, "-o", tmp_path / "c.png", "--window", 1, "--json", tmp_path / "c.json"])
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "2 iterations, 768 samples" in out
    last = json.loads((tmp_path / "c.json").read_text())
    a1 = curves.robots["a1"]["forward_velocity"][-1]
    assert last["samples"] == 768 and last["robots"]["a1"]["forward_velocity"] == pytest.approx(a1)


def test_smooth_is_a_trailing_mean_that_skips_nans():
    values = np.array([1.0, np.nan, 3.0, 5.0])
    np.testing.assert_allclose(smooth(values, 2), [1.0, 1.0, 3.0, 4.0])


def test_curves_of_a_folder_that_is_not_a_run_is_a_clear_error(tmp_path):
    with pytest.raises(ManyquadError, match=r"no config\.json"):
        main(["--debug", "curves", str(tmp_path), "-o", str(tmp_path / "c.png")])


def test_curves_of_two_runs_compare_their_mean_and_slowest_robot(quick_run, tmp_path):
    run, _ = quick_run
    curves = read_curves(run)
    mean, slowest = robot_spread(curves, "forward_velocity", window=1)
    velocities = np.stack([s["forward_velocity"] for s in curves.robots.values()])
    np.testing.assert_allclose(mean, velocities.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(slowest, velocities.min(axis=0), rtol=1e-6)
    other = shutil.copytree(run, tmp_path / "other", ignore=shutil.ignore_patterns("*.pt"))
    out = run_cli(["curves", run, other, "-o", tmp_path / "compare.png", "--window", 1])
    assert (tmp_path / "compare.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.count(f"mean {mean[-1]:+.2f} m/s, slowest {slowest[-1]:+.2f} m/s") == 2


def test_a_comparison_of_runs_with_and_without_commands_is_an_error_naming_them():
    from manyquad.training.curves import RunCurves, compared_statistic

    samples = np.array([100, 200])
    forward = RunCurves(samples, {"a1": {"forward_velocity": np.ones(2), "fall_rate": np.zeros(2)}})
    commanded = RunCurves(samples, {"a1": {"lin_vel_error": np.ones(2), "yaw_rate_error": np.ones(2)}})
    assert compared_statistic({"p": forward, "q": forward}) == "forward_velocity"
    assert compared_statistic({"o": commanded, "w": commanded}) == "lin_vel_error"
    with pytest.raises(ValueError, match=r"with velocity commands \(omni\) and without \(paper, fast\)"):
        compared_statistic({"paper": forward, "omni": commanded, "fast": forward})
