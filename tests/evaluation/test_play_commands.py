"""``manyquad play`` of a commanded policy: fixed commands, command files, the env's own draws and the
goal; the recorded velocities against the base's displacement, the errors recomputed from the recorded arrays."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from evaluation_helpers import run_cli

from manyquad.evaluation.commands import (
    CommandError,
    CommandSegment,
    command_per_step,
    load_command_file,
    parse_command,
)
from manyquad.evaluation.play import CommandPlan, play_commands
from manyquad.evaluation.policy_env import make_policy_env
from manyquad.evaluation.tracking import (
    FALL_LOOKBACK_S,
    GOAL,
    CommandRun,
    describe_fall,
    fall_events,
    goal_env_overrides,
    run_commands,
    step_change,
    tracking_rows,
    trailing_mean,
)

ROBOTS = ["a1", "dog1"]


def test_play_with_a_command_writes_the_issue_s_keys_and_a_figure(omni_checkpoint, tmp_path):
    report = tmp_path / "out.json"
    argv = ["play", "--checkpoint", omni_checkpoint, "--robots", "a1,dog1", "--command", "0,0.4,0"]
    out = run_cli([*argv, "--seconds", 0.3, "--envs", 2, "--json", report])
    assert "command (0, 0.4, 0)" in out and "err_v[m/s]" in out
    data = json.loads(report.read_text())
    assert data["command"]["mode"] == "fixed" and data["seed"] == 0 and data["envs_per_robot"] == 2
    assert [row["robot"] for row in data["robots"]] == ROBOTS
    for row in data["robots"]:
        for key in ("forward_velocity", "lateral_velocity", "yaw_rate", "tracking_error", "yaw_rate_error"):
            assert math.isfinite(row[key]), (key, row)
        assert row["tracking_error"] > 0.0 and row["command"] == pytest.approx([0.0, 0.4, 0.0])
    figure, cpg_figure = tmp_path / "out.png", tmp_path / "out_cpg.png"
    assert data["figure"] == str(figure) and figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["cpg_figure"] == str(cpg_figure) and cpg_figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


class _PoseRecorder:
    """The env, recording each world's base (x, y, yaw) before and after every step, and each oscillator's
    omega and r after it (the env's row order)."""

    def __init__(self, env):
        self._env, self.before, self.after, self.omega, self.r = env, [], [], [], []

    def __getattr__(self, name):
        return getattr(self._env, name)

    def _poses(self) -> np.ndarray:
        rows = []
        for rt in self._env._runtimes:
            g = rt.group
            q = g.state_0.joint_q.numpy().reshape(g.world_count, g.coord_stride).astype(np.float64)
            x, y, z, w = q[:, 3], q[:, 4], q[:, 5], q[:, 6]
            yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            rows.append(np.stack([q[:, 0], q[:, 1], yaw], axis=1))
        return np.concatenate(rows)

    def step(self, actions):
        self.before.append(self._poses())
        out = self._env.step(actions)
        self.after.append(self._poses())
        self.omega.append(np.concatenate([rt.controller.omega.numpy() for rt in self._env._runtimes]))
        self.r.append(np.concatenate([rt.controller.r.numpy() for rt in self._env._runtimes]))
        return out


def test_recorded_velocities_are_the_base_s_displacement_and_the_errors_their_means(omni_checkpoint):
    policy_env = make_policy_env(omni_checkpoint, ROBOTS, envs_per_robot=2)
    recorder = _PoseRecorder(policy_env.env)
    policy_env.env = recorder
    steps, dt = 40, policy_env.env_config.control_dt
    schedule = command_per_step(
        [CommandSegment(0.2, (0.3, -0.2, 0.5)), CommandSegment(1.0, (0.0, 0.0, 0.0))], steps, dt
    )
    run = run_commands(policy_env, steps, schedule)
    # The command each step saw is the schedule's (the env holds it as float32).
    np.testing.assert_allclose(run.command, np.broadcast_to(schedule[:, None], run.command.shape), atol=1e-7)
    assert (run.command[:20, :, 0] == np.float32(0.3)).all() and (run.command[20:] == 0.0).all()
    # Measured velocity: the displacement over the step in the heading frame of the step's middle.
    before, after = np.stack(recorder.before), np.stack(recorder.after)
    turned = (after[..., 2] - before[..., 2] + np.pi) % (2.0 * np.pi) - np.pi
    mid = before[..., 2] + 0.5 * turned
    dx, dy = after[..., 0] - before[..., 0], after[..., 1] - before[..., 1]
    v_h = np.stack([np.cos(mid) * dx + np.sin(mid) * dy, -np.sin(mid) * dx + np.cos(mid) * dy], axis=-1) / dt
    ok = ~run.fell  # a fall resets the pose
    assert ok.sum() > 0.9 * ok.size
    np.testing.assert_allclose(run.lin_vel_h[ok], v_h[ok], atol=2e-4)
    np.testing.assert_allclose(run.yaw_rate[ok], (turned / dt)[ok], atol=2e-4)
    # The rows: plain loops over the recorded arrays.
    for index, row in enumerate(tracking_rows(run)):
        envs = [e for e in range(run.env_robot.size) if run.env_robot[e] == index]
        lin, yaw = [], []
        for i in range(steps):
            for e in envs:
                c, v = run.command[i, e], run.lin_vel_h[i, e]
                lin.append(math.hypot(c[0] - v[0], c[1] - v[1]))
                yaw.append(abs(c[2] - run.yaw_rate[i, e]))
        assert row["tracking_error"] == pytest.approx(sum(lin) / len(lin), rel=1e-12)
        assert row["yaw_rate_error"] == pytest.approx(sum(yaw) / len(yaw), rel=1e-12)
        # The windowed errors: the differences averaged over the last 0.5 s (50 steps; here all steps so far).
        lin_w, yaw_w = [], []
        for i in range(steps):
            for e in envs:
                d = [run.command[j, e] - np.array([*run.lin_vel_h[j, e], run.yaw_rate[j, e]]) for j in range(i + 1)]
                mean = np.mean(np.array(d, dtype=np.float64)[-50:], axis=0)
                lin_w.append(math.hypot(mean[0], mean[1]))
                yaw_w.append(abs(mean[2]))
        assert row["tracking_error_windowed"] == pytest.approx(sum(lin_w) / len(lin_w), rel=1e-9)
        assert row["yaw_rate_error_windowed"] == pytest.approx(sum(yaw_w) / len(yaw_w), rel=1e-9)
        assert row["yaw_rate_error_windowed"] <= row["yaw_rate_error"] + 1e-12  # |mean| <= mean |.|
        assert row["falls"] == int(run.fell[:, envs].sum())
        assert row["forward_velocity"] == pytest.approx(np.mean(run.lin_vel_h[:, envs, 0]), rel=1e-12)
        # CPG statistics: from the oscillators' own state, over the steps, envs and 4 legs.
        f_hz = np.stack(recorder.omega)[:, envs].astype(np.float64) / (2.0 * np.pi)
        r = np.stack(recorder.r)[:, envs].astype(np.float64)
        assert row["cpg_frequency_hz"]["mean"] == pytest.approx(f_hz.mean(), rel=1e-6)
        assert row["cpg_frequency_hz"]["std"] == pytest.approx(f_hz.std(), rel=1e-5, abs=1e-7)
        assert row["cpg_amplitude"]["mean"] == pytest.approx(r.mean(), rel=1e-6)
        assert row["cpg_amplitude"]["std"] == pytest.approx(r.std(), rel=1e-5, abs=1e-7)
        # Step changes: plain loops over consecutive steps, none into or out of a reset.
        for block, x in (("cpg_frequency_hz", f_hz), ("cpg_amplitude", r)):
            changes = [
                abs(x[i, k, leg] - x[i - 1, k, leg])
                for i in range(1, steps)
                for k, e in enumerate(envs)
                if not (run.reset[i, e] or run.reset[i - 1, e])
                for leg in range(4)
            ]
            assert row[block]["step_change"] == pytest.approx(sum(changes) / len(changes), rel=1e-5, abs=1e-7)


def test_a_command_file_sets_each_segment_at_its_time(omni_checkpoint, tmp_path):
    path = tmp_path / "seq.toml"
    path.write_text("[[segment]]\nduration = 0.1\nvx = 0.5\n\n[[segment]]\nduration = 0.15\nwz = -0.8\n")
    segments = load_command_file(path)
    assert segments == [CommandSegment(0.1, (0.5, 0.0, 0.0)), CommandSegment(0.15, (0.0, 0.0, -0.8))]
    result = play_commands(
        omni_checkpoint, CommandPlan("file", segments, str(path)), robots=["a1"], seconds=0.25, envs_per_robot=1
    )
    command = result.run.command[:, 0]
    assert command.shape == (25, 3)
    np.testing.assert_allclose(command[:10], [[0.5, 0.0, 0.0]] * 10, atol=1e-7)
    np.testing.assert_allclose(command[10:], [[0.0, 0.0, -0.8]] * 15, atol=1e-7)
    out = run_cli(["play", "--checkpoint", omni_checkpoint, "--robots", "a1", "--envs", 1, "--command-file", path])
    assert "policy" in out and "0.25 s per robot" in out and "(0.5, 0, 0) for 0.1 s, then (0, 0, -0.8)" in out


def test_random_draws_from_the_checkpoint_s_ranges_and_are_seeded(omni_checkpoint):
    def draw(seed):
        return play_commands(
            omni_checkpoint, CommandPlan("random"), robots=ROBOTS, seconds=0.1, envs_per_robot=3, seed=seed
        ).run

    first, again, other = draw(5), draw(5), draw(6)
    np.testing.assert_array_equal(first.command, again.command)
    np.testing.assert_array_equal(first.lin_vel_h, again.lin_vel_h)
    assert not np.array_equal(first.command, other.command)
    c = first.command[0]
    nonzero = np.any(c != 0.0, axis=1)
    assert nonzero.any()
    assert ((-1.0 <= c[nonzero, 0]) & (c[nonzero, 0] <= 1.5)).all() and (np.abs(c[:, 1:]) <= 1.0).all()
    assert (first.command == first.command[:1]).all()  # 0.1 s: no resampling (every 5 s)


def test_goal_runs_random_then_zero_and_says_what_each_robot_misses(omni_checkpoint, tmp_path):
    report = tmp_path / "goal.json"
    argv = ["play", "--checkpoint", omni_checkpoint, "--robots", "a1,dog1", "--envs", 2, "--command", "goal"]
    out = run_cli([*argv, "--seconds", 0.2, "--json", report])
    assert "robots meet it" in out
    data = json.loads(report.read_text())
    assert data["goal"]["tracking_error"] == GOAL.tracking_error and data["goal"]["lin_vel_x"] == [-1.0, 1.5]
    zero = {row["robot"]: row for row in data["zero_command"]}
    for row in data["robots"]:
        assert (
            row["zero_speed"] == zero[row["robot"]]["speed"]
            and row["falls"] == row["random_falls"] + zero[row["robot"]]["falls"]
        )
        expect = row["tracking_error"] < 0.15 and row["yaw_rate_error"] < 0.2 and row["falls"] == 0
        expect = expect and row["zero_speed"] < 0.05
        assert row["meets_goal"] == expect and row["meets_goal"] == (not row["misses"])
        # The 0.5 s reading: the same bounds on the windowed errors and the zero command's windowed speed.
        assert row["zero_drift"] == zero[row["robot"]]["tracking_error_windowed"]
        windowed = row["tracking_error_windowed"] < 0.15 and row["yaw_rate_error_windowed"] < 0.2
        windowed = windowed and row["falls"] == 0 and row["zero_drift"] < 0.05
        assert row["meets_goal_windowed"] == windowed
        assert row["zero_cpg_frequency_hz"] == zero[row["robot"]]["cpg_frequency_hz"]  # does the robot stand?
        assert row["zero_cpg_frequency_hz"] != row["cpg_frequency_hz"]
        assert len(row["fall_events"]) == row["falls"]
        assert [e["run"] for e in row["fall_events"]].count("zero") == row["zero_falls"]
    assert data["goal"]["robots_meeting_it_windowed"] == sum(row["meets_goal_windowed"] for row in data["robots"])
    assert "over 0.5 s means" in out
    result = play_commands(omni_checkpoint, CommandPlan("goal"), robots=["a1"], seconds=0.1, envs_per_robot=4, seed=3)
    c = result.run.command[0]
    assert (np.abs(c) > 0.0).all(), "the goal's random run draws no zero command"
    assert ((-1.0 <= c[:, 0]) & (c[:, 0] <= 1.5)).all() and (np.abs(c[:, 1]) <= 0.5).all()
    assert result.zero_run is not None and (result.zero_run.command == 0.0).all()


def test_a_commanded_policy_without_a_command_draws_as_in_training(omni_checkpoint):
    out = run_cli(["play", "--checkpoint", omni_checkpoint, "--robots", "a1", "--envs", 1, "--seconds", 0.05])
    assert "no --command: the env draws commands as in training" in out and "err_wz[rad/s]" in out


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2", "three numbers"),
        ("1,2,3,4", "three numbers"),
        ("nan,0,0", "vx in 'nan,0,0': must be finite"),
        ("0,inf,0", "vy in '0,inf,0': must be finite"),
        ("0,0,fast", "wz in '0,0,fast': not a number"),
    ],
)
def test_a_malformed_command_is_named(text, message):
    with pytest.raises(CommandError, match=message):
        parse_command(text)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("[[segment]]\nduration = -1.0\nvx = 0.5\n", r"segment\[0\]\.duration: must be > 0"),
        ("[[segment]]\nduration = 1.0\n[[segment]]\nvx = 0.5\n", r"segment\[1\]\.duration: missing"),
        ("[[segment]]\nduration = 1.0\nvz = 0.5\n", r"segment\[0\]\.vz: unknown key"),
        ("[[segment]]\nduration = 1.0\nvx = nan\n", r"segment\[0\]\.vx: must be finite"),
        ("[[segment]]\nduration = 1.0\nvx = '1'\n", r"segment\[0\]\.vx: must be a number"),
        ("speed = 1\n", "unknown key 'speed'"),
        ("", r"no \[\[segment\]\]"),
        ("[[segment]\n", "not valid TOML"),
    ],
)
def test_a_malformed_command_file_is_named_with_its_field(tmp_path, body, message):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(CommandError, match=rf"bad\.toml: .*{message}|bad\.toml: {message}"):
        load_command_file(path)


def test_command_per_step_holds_the_last_segment_past_the_end():
    steps = command_per_step([CommandSegment(0.03, (1.0, 0.0, 0.0)), CommandSegment(0.02, (0.0, 1.0, 0.0))], 8, 0.01)
    assert steps[:, 0].tolist() == [1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert steps[:, 1].tolist() == [0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0]


def test_the_documented_tour_loads_and_lasts_20_s():
    from pathlib import Path

    segments = load_command_file(Path(__file__).resolve().parents[2] / "docs" / "commands_tour.toml")
    assert sum(s.duration_s for s in segments) == 20.0 and segments[-1].command == (0.0, 0.0, 0.0)
    assert {s.command for s in segments} >= {(1.0, 0.0, 0.0), (0.0, 0.4, 0.0), (0.0, 0.0, 0.8)}


@pytest.mark.parametrize("given", [[], ["--command", "0.5,0,0.2"], ["--command", "goal"]])
def test_play_s_command_option_leaves_the_subcommand_name_for_error_lines(given):
    from manyquad.cli import build_parser

    args = build_parser().parse_args(["play", "--checkpoint", "policy.pt", *given])
    assert args.command == "play"  # cli.main's error line: "manyquad play: ..."
    assert args.velocity_command == ({"0.5,0,0.2": (0.5, 0.0, 0.2), "goal": "goal"}[given[1]] if given else None)


def test_the_trailing_mean_averages_the_last_window_and_everything_before_it():
    rng = np.random.default_rng(11)
    x = rng.normal(size=(130, 3, 2))
    for steps in (1, 7, 50, 200):
        expected = np.stack([x[max(0, i - steps + 1) : i + 1].mean(axis=0) for i in range(x.shape[0])])
        np.testing.assert_allclose(trailing_mean(x, steps), expected, rtol=1e-12, atol=1e-12)
    sway = np.sin(np.arange(500) * 2.0 * np.pi / 25.0)  # a 4 Hz sway at 100 Hz around a perfect mean
    assert np.abs(sway).mean() > 0.6 and np.abs(trailing_mean(sway, 50))[50:].max() < 1e-12


def test_the_step_change_leaves_out_the_jumps_into_and_out_of_a_reset():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(60, 3, 4))
    reset = np.zeros((60, 3), dtype=bool)
    reset[20, 1] = True
    x[20, 1] = 1e6  # the new episode's initial state: no change of a command
    expected = np.mean(
        [
            abs(x[i, e, g] - x[i - 1, e, g])
            for i in range(1, 60)
            for e in range(3)
            if not (e == 1 and i in (20, 21))
            for g in range(4)
        ]
    )
    assert step_change(x, reset) == pytest.approx(expected, rel=1e-12)
    assert np.isnan(step_change(x[:1], reset[:1]))


def test_the_goal_draws_its_own_ranges_every_5_s_whatever_the_policy_was_trained_with():
    from manyquad.envs.config import CommandConfig, EnvConfig

    trained = EnvConfig(commands=CommandConfig(enabled=True, resampling_time_s=2.5, lin_vel_x=[0.0, 0.5]))
    goal = goal_env_overrides(trained)["commands"]
    assert goal.resampling_time_s == GOAL.resampling_time_s == 5.0 and goal.enabled
    assert goal.lin_vel_x == [-1.0, 1.5] and goal.lin_vel_y == [-0.5, 0.5] and goal.yaw_rate == [-1.0, 1.0]
    assert goal.zero_fraction == 0.0


def _expected_fall(run: CommandRun, step: int, env: int) -> tuple[float, list[float]]:
    """How long the command had been held at a fall and the velocity over the lookback, by walking back step by
    step from the fall to the command's change or the episode's start."""
    first = step
    while first > 0 and not run.reset[first - 1, env] and (run.command[first - 1, env] == run.command[step, env]).all():
        first -= 1
    episode_start = first
    while episode_start > 0 and not run.reset[episode_start - 1, env]:
        episode_start -= 1
    lookback = [j for j in range(step + 1) if j >= episode_start and step - j < FALL_LOOKBACK_S / run.control_dt]
    velocity = [*run.lin_vel_h[lookback, env].mean(axis=0), run.yaw_rate[lookback, env].mean()]
    return (step + 1 - first) * run.control_dt, velocity


def test_fall_events_say_how_long_the_command_was_held_and_how_the_base_moved_before():
    rng = np.random.default_rng(17)
    steps, envs, dt = 200, 3, 0.02
    command = np.repeat(rng.uniform(-1.0, 1.0, size=(1, envs, 3)), steps, axis=0)
    command[60:, 0] = (1.5, 0.4, 0.0)  # env 0's command changes at step 60
    fell = np.zeros((steps, envs), dtype=bool)
    fell[90, 0] = fell[150, 0] = fell[45, 1] = True  # env 0: 31 steps after its change, then 60 into an episode
    reset = fell.copy()
    reset[40, 1] = True  # env 1 times out at step 40 and falls 5 steps into its next episode
    run = CommandRun(
        robots=["a1", "dog1"],
        env_robot=np.array([0, 0, 1]),
        control_dt=dt,
        command=command,
        lin_vel_h=rng.normal(size=(steps, envs, 2)),
        yaw_rate=rng.normal(size=(steps, envs)),
        fell=fell,
        reset=reset,
        cpg_frequency=np.zeros((steps, envs, 4)),
        cpg_amplitude=np.zeros((steps, envs, 4)),
    )
    events = fall_events(run, np.array([0, 1]))
    assert [(e["env"], e["time_s"]) for e in events] == [(1, 46 * dt), (0, 91 * dt), (0, 151 * dt)]
    for event, (step, env) in zip(events, [(45, 1), (90, 0), (150, 0)], strict=True):
        held, velocity = _expected_fall(run, step, env)
        assert event["command"] == pytest.approx(command[step, env].tolist(), abs=0.0)
        assert event["command_held_s"] == pytest.approx(held, rel=1e-12)
        assert event["velocity_before"] == pytest.approx(velocity, rel=1e-12)
    assert [round(e["command_held_s"] / dt) for e in events] == [5, 31, 60]
    assert "fell at 1.82 s, 0.62 s into the command (1.5, 0.4, 0)" in describe_fall(events[1])
    assert fall_events(run, np.array([2])) == []
    rows = tracking_rows(run)
    assert [len(row["fall_events"]) for row in rows] == [row["falls"] for row in rows] == [3, 0]


def _phases_at_construction(started: list[np.ndarray]):
    """The project's env factory, recording each built env's oscillator phases right after its first reset."""
    from manyquad.policy.env_factory import resolve_env_factory

    build = resolve_env_factory(None)

    def factory(cfg):
        env = build(cfg)
        started.append(np.concatenate([rt.controller.theta.numpy() for rt in env._runtimes]).astype(np.float64))
        return env

    return factory


def test_start_in_gait_starts_a_policy_trained_without_it_in_the_trot(omni_checkpoint, tmp_path):
    from manyquad.control.numpy_control import gait_phase_offsets
    from manyquad.evaluation.play import play

    trot = gait_phase_offsets("trot")
    plan = CommandPlan("fixed", [CommandSegment(0.05, (0.5, 0.0, 0.0))], source="0.5,0,0")
    for start_in_gait in (False, True):
        started: list[np.ndarray] = []
        factory = _phases_at_construction(started)
        play_commands(
            omni_checkpoint,
            plan,
            robots=ROBOTS,
            seconds=0.05,
            envs_per_robot=2,
            env_factory=factory,
            start_in_gait=start_in_gait,
        )
        play(
            omni_checkpoint,
            robots=ROBOTS,
            seconds=0.05,
            envs_per_robot=2,
            env_factory=factory,
            start_in_gait=start_in_gait,
        )
        assert len(started) == 2
        for theta in started:
            in_trot = np.allclose(np.mod(theta - theta[:, :1] - trot + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-5)
            assert in_trot == start_in_gait, (start_in_gait, theta)
    report = tmp_path / "out.json"
    argv = ["play", "--checkpoint", omni_checkpoint, "--robots", "a1", "--command", "0.5,0,0", "--start-in-gait"]
    out = run_cli([*argv, "--seconds", 0.05, "--envs", 1, "--json", report])
    assert "every episode started in the gait" in out and json.loads(report.read_text())["start_in_gait"] is True
