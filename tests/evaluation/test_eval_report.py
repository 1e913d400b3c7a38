"""``manyquad eval``: reports (Markdown, JSON) and figures for a checkpoint; the summary statistics' definitions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from evaluation_helpers import run_cli

from manyquad.evaluation.metrics import GRAVITY, cpg_command_stats, robot_summary, stepping_frequency
from manyquad.evaluation.recorder import SERIES, Recording
from manyquad.evaluation.smooth_goal import smooth_goal_misses, smooth_goal_summary, with_smooth_goal

ROBOTS = ("a1", "dog1")
FIGURES = ("figure3.png", "gait.png", "foot_trajectory.png", "leg_frequencies.png")


def _numbers(value):
    if isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, list):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield value


def test_eval_writes_reports_and_figures(checkpoint, tmp_path):
    out = tmp_path / "eval"
    stdout = run_cli(["eval", "--checkpoint", checkpoint, "--robots", ",".join(ROBOTS), "--seconds", 2, "--out", out])
    assert all(name in stdout for name in ROBOTS)
    for name in ROBOTS:
        assert (out / f"{name}.md").read_text().startswith(f"# {name}: evaluation")
        assert json.loads((out / f"{name}.json").read_text())["robot"]["robot"] == name
    report = json.loads((out / "report.json").read_text())
    assert [row["robot"] for row in report["robots"]] == list(ROBOTS)
    for row in report["robots"]:
        assert all(math.isfinite(x) for x in _numbers(row)), row
        assert row["seconds"] == 2.0 and row["envs"] == 8 and row["mass_kg"] > 0  # the default: 8 envs per robot
        assert row["forward_velocity_env_sd"] > 0.0  # 8 initial conditions, 8 velocities
        assert (row["cost_of_transport"] is None) == (row["distance_m"] <= 0.0), row
        assert row["energy_j"] > 0.0 and 0.0 <= row["duty_factor"]["mean"] <= 1.0
        assert len(row["duty_factor"]["per_leg"]) == 4
        assert 0.0 <= row["cpg_frequency_hz"]["mean"] <= 5.0 and 0.5 <= row["cpg_amplitude"]["mean"] <= 4.0
    markdown = (out / "report.md").read_text()
    assert "| smooth goal |" in markdown and "| smooth per leg |" in markdown and "| smooth stepped |" in markdown
    assert "smooth-CPG goal: " in stdout and "; per leg over time: " in stdout and "; stepped: " in stdout
    for key in ("smooth_goal", "smooth_goal_over_time", "smooth_goal_stepped"):
        assert all(row[key] == "yes" or row[key].startswith("no: ") for row in report["robots"])
    for row in report["robots"]:  # each leg's spread over time is part of the pooled spread
        assert 0.0 <= row["cpg_frequency_hz"]["time_std"] <= row["cpg_frequency_hz"]["std"] + 1e-9
    for row in report["robots"]:  # uncoupled oscillators step at their commanded rates (1 step of 200 apart)
        f, stepped = row["cpg_frequency_hz"], row["stepping_frequency_hz"]
        assert stepped["mean"] == pytest.approx(f["mean"], abs=0.05) and stepped["leg_std"] >= 0.0
        assert stepped["per_leg"][1] == pytest.approx(f["fr_mean"], abs=0.05)
    assert "| f stepped |" in markdown and "| phase rate stepped [Hz]" in (out / "a1.md").read_text()
    for figure in FIGURES:
        data = (out / figure).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, figure
        assert f"({figure})" in markdown


def _recording(steps: int = 100) -> Recording:
    rec = Recording(robot_names=["a", "b"], env_robot=np.array([0, 1]), control_dt=0.01)
    rec.data = {key: np.zeros((steps, 2)) for key in SERIES}
    for key in ("cpg_frequency", "cpg_amplitude", "cpg_phase", "foot_contact"):
        rec.data[key] = np.zeros((steps, 2, 4))
    rec.data["forward_velocity"][:, 0] = 0.5  # robot a: 0.5 m/s for 1 s
    rec.data["energy"][:, 0] = np.linspace(0.2, 20.0, steps)  # cumulative joint work [J]
    rec.data["foot_contact"][::2, 0, :2] = 1.0  # front feet on the ground half the time, hind feet never
    rec.data["cpg_frequency"][:, 0] = [1.0, 2.0, 3.0, 4.0]
    rec.data["fell"][50, 1] = 1.0
    rec.data["yaw_since_reset"][:, 1] = np.where(np.arange(steps) % 2, -0.5, 0.3)  # robot b turns both ways
    rec.data["action_raw"] = np.zeros((steps, 2, 8))
    rec.data["action_raw"][:, 0, 0] = np.where(np.arange(steps) % 2, 3.0, -3.0)  # a: one output jumps past the clip
    rec.data["action_raw"][:, 1] = np.nan  # b: outputs not recorded
    rec.data["action"] = np.clip(np.nan_to_num(rec.data["action_raw"]), -1.0, 1.0)
    return rec


def test_summary_definitions():
    rec = _recording()
    a = robot_summary(rec, "a", mass=10.0)
    assert math.isclose(a["forward_velocity"], 0.5) and math.isclose(a["distance_m"], 0.5)
    assert math.isclose(a["cost_of_transport"], 20.0 / (10.0 * GRAVITY * 0.5))
    assert a["duty_factor"]["per_leg"] == [0.5, 0.5, 0.0, 0.0] and a["duty_factor"]["mean"] == 0.25
    assert a["cpg_frequency_hz"]["mean"] == 2.5 and a["cpg_frequency_hz"]["fr_mean"] == 2.0
    assert math.isclose(a["cpg_frequency_hz"]["std"], np.std([1.0, 2.0, 3.0, 4.0]))
    assert a["cpg_frequency_hz"]["time_std"] == 0.0 and a["cpg_frequency_hz"]["fr_time_std"] == 0.0  # steady legs
    b = robot_summary(rec, "b", mass=5.0)
    assert b["falls"] == 1 and b["cost_of_transport"] is None  # no forward distance
    assert math.isclose(b["heading_change_deg"], np.degrees(0.4)) and a["heading_change_deg"] == 0.0
    assert a["action"]["saturated_per_action"] == [1.0] + [0.0] * 7 and a["action"]["saturated"] == 1 / 8
    assert a["action"]["at_bound"] == 1 / 8 and math.isclose(a["action"]["step_change"], 2.0 / 8)
    assert a["action"]["raw_abs_median_per_action"] == [3.0] + [0.0] * 7
    assert b["action"]["saturated"] is None and b["action"]["raw_abs_median_per_action"] is None
    assert b["action"]["step_change"] == 0.0
    late = robot_summary(rec, "a", mass=10.0, warmup_s=0.5)  # energy counted from the warm-up's end
    assert math.isclose(late["seconds"], 0.5) and math.isclose(late["energy_j"], 20.0 - rec.data["energy"][49, 0])


@pytest.mark.slow
def test_eval_every_robot_of_the_library(checkpoint, tmp_path):
    from manyquad.robots.usd_reader import library_robot_names

    out = tmp_path / "eval"
    run_cli(["eval", "--checkpoint", checkpoint, "--robots", "all", "--seconds", 3, "--out", out])
    rows = json.loads((out / "report.json").read_text())["robots"]
    assert sorted(row["robot"] for row in rows) == library_robot_names()
    for row in rows:
        assert all(math.isfinite(x) for x in _numbers(row)), row


def test_cpg_spreads_over_time_match_a_float64_reference_on_random_series():
    """``time_std``: RMS over envs and legs of each leg's std over time; ``fr_time_std``: the front-right leg's."""
    rng = np.random.default_rng()
    steps, envs = 200, 3
    rec = Recording(robot_names=["a"], env_robot=np.zeros(envs, dtype=int), control_dt=0.01)
    rec.data = {key: np.zeros((steps, envs)) for key in SERIES}
    for key in ("cpg_frequency", "cpg_amplitude", "cpg_phase", "foot_contact"):
        rec.data[key] = np.zeros((steps, envs, 4))
    rec.data["action_raw"] = rec.data["action"] = np.zeros((steps, envs, 8))
    level = rng.uniform(0.0, 5.0, size=(1, envs, 4))
    wobble = rng.uniform(0.0, 1.0, size=(1, envs, 4))
    walk = level + wobble * rng.normal(size=(steps, envs, 4))
    rec.data["reset"] = (rng.uniform(size=(steps, envs)) < 0.05).astype(float)
    rec.data["reset"][-1] = 1.0  # the time-out at a full-length episode's last step
    rec.data["cpg_frequency"] = np.where(rec.data["reset"][..., None] == 1.0, 0.0, walk)  # restarted oscillators
    f = robot_summary(rec, "a", mass=1.0)["cpg_frequency_hz"]
    kept = rec.data["reset"] == 0.0
    assert f["mean"] == pytest.approx(walk[kept].mean(), rel=1e-12) and f["std"] == pytest.approx(walk[kept].std())
    per_leg_env = [np.std(walk[kept[:, e], e, leg]) for e in range(envs) for leg in range(4)]
    assert f["time_std"] == pytest.approx(math.sqrt(sum(x * x for x in per_leg_env) / len(per_leg_env)), rel=1e-12)
    front_right = [np.std(walk[kept[:, e], e, 1]) for e in range(envs)]
    assert f["fr_time_std"] == pytest.approx(math.sqrt(sum(x * x for x in front_right) / envs), rel=1e-12)
    assert f["fr_mean"] == pytest.approx(walk[..., 1][kept].mean(), rel=1e-12)
    with pytest.raises(ValueError, match="every recorded step is a reset"):
        cpg_command_stats(walk[:2], np.ones((2, envs)))
    assert f["std"] > f["time_std"]  # the legs' levels differ: the pooled std counts that too


def test_stepping_frequency_matches_a_float64_reference_on_random_phase_rates():
    """Phases integrated from random per-step rates, wrapped into [0, 2 pi), with random resets that jump them."""
    rng = np.random.default_rng()
    steps, envs, dt = 300, 3, 0.01
    rate_hz = rng.uniform(0.0, 7.0, size=(steps, envs, 4))
    phase = np.cumsum(2.0 * np.pi * rate_hz * dt, axis=0)
    reset = (rng.uniform(size=(steps, envs)) < 0.02).astype(float)
    reset[0] = 0.0
    phase = np.where(reset[..., None] == 1.0, rng.uniform(0.0, 2.0 * np.pi, size=phase.shape), phase)
    for t in range(1, steps):  # after a reset the phase runs on from its new value
        jumped = reset[t] == 1.0
        phase[t, ~jumped] = phase[t - 1, ~jumped] + 2.0 * np.pi * rate_hz[t, ~jumped] * dt
    got = stepping_frequency(np.mod(phase, 2.0 * np.pi), reset, dt)
    kept = reset[1:] == 0.0
    per_leg = [rate_hz[1:, :, leg][kept].mean() for leg in range(4)]
    assert got["per_leg"] == pytest.approx(per_leg, rel=1e-9)
    assert got["mean"] == pytest.approx(np.mean(per_leg), rel=1e-9)
    env_leg = np.array([[rate_hz[1:, e, leg][kept[:, e]].mean() for leg in range(4)] for e in range(envs)])
    assert got["leg_std"] == pytest.approx(math.sqrt(np.mean(np.std(env_leg, axis=1) ** 2)), rel=1e-9)
    env_leg_std = [np.std(rate_hz[1:, e, leg][kept[:, e]]) for e in range(envs) for leg in range(4)]
    assert got["time_std"] == pytest.approx(math.sqrt(np.mean(np.square(env_leg_std))), rel=1e-9)
    assert got["std"] == pytest.approx(np.std(rate_hz[1:][kept]), rel=1e-9)
    assert stepping_frequency(phase[:2], np.ones((2, envs)), dt)["mean"] is None  # every step a reset: no rate


def _goal_row(
    robot="a1", paper=None, v=1.6, falls=0, f_std=0.2, r_std=0.3, f_time_std=None, r_time_std=None, stepped_std=0.1
):
    return {
        "robot": robot,
        "paper_forward_velocity": paper,
        "forward_velocity": v,
        "falls": falls,
        "cpg_frequency_hz": {"mean": 4.0, "std": f_std, "time_std": f_std if f_time_std is None else f_time_std},
        "cpg_amplitude": {"mean": 2.5, "std": r_std, "time_std": r_std if r_time_std is None else r_time_std},
        "stepping_frequency_hz": {"mean": 4.0, "std": stepped_std},
    }


def test_smooth_goal_names_each_miss_and_takes_the_papers_velocity_where_it_states_one():
    assert smooth_goal_misses(_goal_row()) == []
    assert smooth_goal_misses(_goal_row(v=1.49)) == ["v_x 1.49 < 1.5"]  # no figure in the text: 1.5 (Figure 3)
    assert smooth_goal_misses(_goal_row(robot="little_dog", paper=0.8, v=0.81)) == []
    assert smooth_goal_misses(_goal_row(falls=1)) == []  # at most one fall in all envs
    assert smooth_goal_misses(_goal_row(falls=2, f_std=0.5, r_std=0.97)) == ["2 falls", "f std 0.50", "r std 0.97"]
    rows = with_smooth_goal([_goal_row(), _goal_row(robot="spot", paper=1.55, v=1.2), _goal_row(robot="dog2")])
    assert [row["smooth_goal"] for row in rows] == ["yes", "no: v_x 1.20 < 1.55", "yes"]
    assert smooth_goal_summary(rows) == (
        "smooth-CPG goal: 2 of 3 robots (a1, dog2); per leg over time: 2 of 3 robots (a1, dog2); "
        "stepped: 2 of 3 robots (a1, dog2)"
    )
    steady_legs = _goal_row(robot="dog3", f_std=0.92, f_time_std=0.22)  # hind legs at 5 Hz, front legs at 3.2
    assert smooth_goal_misses(steady_legs) == ["f std 0.92"]
    assert smooth_goal_misses(steady_legs, reading="per_leg") == []
    wobbly = _goal_row(f_std=0.7, f_time_std=0.6, r_std=0.4, r_time_std=0.55, stepped_std=0.65)
    assert smooth_goal_misses(wobbly, reading="per_leg") == ["f std/leg 0.60", "r std/leg 0.55"]
    assert smooth_goal_misses(wobbly, reading="stepped") == ["f std stepped 0.65"]  # the amplitude pooled
    (row,) = with_smooth_goal([steady_legs])
    assert (row["smooth_goal"], row["smooth_goal_over_time"], row["smooth_goal_stepped"]) == (
        "no: f std 0.92",
        "yes",
        "yes",
    )
    no_rate = _goal_row(stepped_std=None)
    assert smooth_goal_misses(no_rate, reading="stepped") == ["f std stepped n/a"]
    with pytest.raises(ValueError, match="reading must be one of"):
        smooth_goal_misses(no_rate, reading="stride")
