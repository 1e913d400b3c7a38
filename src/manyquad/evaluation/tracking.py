"""Velocity tracking of a commanded policy, and the tracking goal: run it under given or drawn commands, record
commanded and measured velocities per control step, and measure per robot how well it follows them, and against the
goal (:class:`TrackingGoal`).

Measured velocities are the env's (``ManyQuadrupedEnv.base_lin_vel_h``, ``base_yaw_rate``): the base's mean
velocity over each control step in its heading frame. The command recorded for a step is the one the policy saw
before it. Errors are means over every control step of every env of a robot, transients after a command change
and after a fall's reset included:

- ``tracking_error`` [m/s]: mean ``|(v_x, v_y)_cmd - (v_x, v_y)|`` (the norm of the horizontal difference);
- ``yaw_rate_error`` [rad/s]: mean ``|wz_cmd - wz|``;
- ``tracking_error_windowed`` [m/s], ``yaw_rate_error_windowed`` [rad/s]: the same errors of the differences
  averaged over the last ``ERROR_WINDOW_S`` (0.5 s) before each step (fewer steps at the start): what is left once
  the gait's step-to-step sway is averaged out. The goal counts the per-step errors; these tell a policy that
  follows the command on average but sways within each stride (the small robots' yaw) from one that does not
  follow it;
- ``speed`` [m/s]: mean ``|(v_x, v_y)|`` (under the zero command: how much the base drifts);
- ``cpg_frequency_hz`` / ``cpg_amplitude``: mean and std over the steps and the 4 legs of ``omega / 2 pi`` [Hz]
  and r [-] (as ``evaluation.metrics``), and ``step_change``: the mean ``|x_t - x_{t-1}|`` from one control step
  to the next (the changes across a reset left out). Under commands the std also counts the changes a new
  command asks for; ``step_change`` is what a hardware user feels: an oscillator that jumps between 1 and 5 Hz
  from step to step has a step change of several Hz, one behind a 0.2 s filter at most 0.24 Hz;
- ``fall_events``: each fall and what came before it (the function ``fall_events``), since a fall at a start, one
  just after a command change and one in steady walking ask for different mends.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from manyquad.evaluation.metrics import mean_std
from manyquad.evaluation.policy_env import PolicyEnv
from manyquad.evaluation.progress import Progress, RolloutProgress


@dataclass(frozen=True)
class TrackingGoal:
    """The tracking goal for a commanded policy."""

    lin_vel_x: tuple[float, float] = (-1.0, 1.5)
    """Range of the drawn forward commands [m/s]."""
    lin_vel_y: tuple[float, float] = (-0.5, 0.5)
    """Range of the drawn lateral commands [m/s]."""
    yaw_rate: tuple[float, float] = (-1.0, 1.0)
    """Range of the drawn yaw-rate commands [rad/s]."""
    seconds: float = 20.0
    """Length of the random-command run [s]."""
    resampling_time_s: float = 5.0
    """Time between the random run's command draws [s]: every policy is judged on as many command changes, whatever
    its own training drew (the omni configs' 5 s)."""
    tracking_error: float = 0.15
    """Largest mean linear tracking error [m/s]."""
    yaw_rate_error: float = 0.2
    """Largest mean yaw-rate error [rad/s]."""
    zero_speed: float = 0.05
    """Largest mean base speed under the zero command [m/s]."""


GOAL = TrackingGoal()
ERROR_WINDOW_S = 0.5
"""The window of ``tracking_error_windowed`` and ``yaw_rate_error_windowed`` [s] (module docstring): one stride at
2 Hz, two at 4 Hz (the trained omni policies step at about 3-4 Hz), half a stride at omni's 1 Hz floor."""


@dataclass
class CommandRun:
    """What one commanded rollout recorded, per control step and env (the env's row order)."""

    robots: list[str]
    """Robot names, in the env's order."""
    env_robot: np.ndarray
    """(envs,) index into ``robots`` of each env."""
    control_dt: float
    """Control period [s]: step ``i`` spans ``[i dt, (i + 1) dt]``."""
    command: np.ndarray
    """(steps, envs, 3) the command the policy saw before each step (v_x [m/s], v_y [m/s], yaw rate [rad/s])."""
    lin_vel_h: np.ndarray
    """(steps, envs, 2) measured (v_x, v_y) over each step, heading frame [m/s]."""
    yaw_rate: np.ndarray
    """(steps, envs) measured yaw rate over each step [rad/s]."""
    fell: np.ndarray
    """(steps, envs) True where the env fell in that step (and was reset)."""
    reset: np.ndarray
    """(steps, envs) True where the env was reset after that step (a fall or a time-out): its CPG state after the
    step is the new episode's initial state."""
    cpg_frequency: np.ndarray
    """(steps, envs, 4) each leg's oscillator frequency after the step [Hz]."""
    cpg_amplitude: np.ndarray
    """(steps, envs, 4) each leg's oscillator amplitude r after the step [-]."""

    @property
    def time_s(self) -> np.ndarray:
        """(steps,) the end of each step [s]."""
        return (np.arange(self.command.shape[0]) + 1) * self.control_dt


def goal_env_overrides(policy_cfg: Any, goal: TrackingGoal = GOAL) -> dict[str, Any]:
    """EnvConfig overrides that make the env draw the goal's commands: its ranges and resampling time, no zero draws
    (the zero command is a run of its own)."""
    commands = dataclasses.replace(
        policy_cfg.commands,
        lin_vel_x=list(goal.lin_vel_x),
        lin_vel_y=list(goal.lin_vel_y),
        yaw_rate=list(goal.yaw_rate),
        zero_fraction=0.0,
        resampling_time_s=goal.resampling_time_s,
    )
    return {"commands": commands}


def run_commands(
    policy_env: PolicyEnv,
    steps: int,
    schedule: np.ndarray | None = None,
    progress: Progress | None = None,
    label: str = "play",
) -> CommandRun:
    """``steps`` control steps of the policy's mean action. ``schedule`` (steps, 3): the command of each step, held
    (``env.set_command``); None: the env draws its commands as in training (its config's ranges and timer).
    ``progress``: called with a line (``label``, simulated time, env steps/s, ETA) about every 2 simulated s."""
    env, actor = policy_env.env, policy_env.actor
    if schedule is not None and schedule.shape != (steps, 3):
        raise ValueError(f"schedule must have shape ({steps}, 3), got {schedule.shape}")
    n = env.num_envs
    command = np.empty((steps, n, 3))
    lin_vel_h = np.empty((steps, n, 2))
    yaw_rate = np.empty((steps, n))
    fell = np.empty((steps, n), dtype=bool)
    reset = np.empty((steps, n), dtype=bool)
    cpg_frequency = np.empty((steps, n, 4))
    cpg_amplitude = np.empty((steps, n, 4))
    if schedule is None:
        env.resume_command_sampling()
    report = RolloutProgress(progress, label, steps, n, float(policy_env.env_config.control_dt), every_s=2.0)
    with torch.inference_mode():
        for i in range(steps):
            report.step(i)
            if schedule is not None and (i == 0 or not np.array_equal(schedule[i], schedule[i - 1])):
                env.set_command(torch.as_tensor(schedule[i], dtype=torch.float32))
            command[i] = env.commands.cpu().numpy()
            env.step(actor(env.get_observations()))
            m = env.metrics()
            lin_vel_h[i] = m["lin_vel_h"].cpu().numpy()
            yaw_rate[i] = m["yaw_rate"].cpu().numpy()
            fell[i] = m["fell"].cpu().numpy()
            reset[i] = m["reset"].cpu().numpy()
            cpg_frequency[i] = m["cpg_frequency"].cpu().numpy()
            cpg_amplitude[i] = m["cpg_amplitude"].cpu().numpy()
    return CommandRun(
        robots=list(env.robot_names),
        env_robot=env.env_robot.cpu().numpy().copy(),
        control_dt=float(policy_env.env_config.control_dt),
        command=command,
        lin_vel_h=lin_vel_h,
        yaw_rate=yaw_rate,
        fell=fell,
        reset=reset,
        cpg_frequency=cpg_frequency,
        cpg_amplitude=cpg_amplitude,
    )


def step_change(x: np.ndarray, reset: np.ndarray) -> float:
    """The mean ``|x_t - x_{t-1}|`` over the steps, envs and legs of ``x`` (steps, envs, legs), leaving out the
    changes into and out of a reset step (``reset`` (steps, envs): ``x`` there is the new episode's initial state);
    nan when no change is left."""
    change = np.abs(np.diff(x, axis=0))
    across_reset = reset[1:] | reset[:-1]
    kept = np.broadcast_to(~across_reset[..., None], change.shape)
    return float(change[kept].mean()) if kept.any() else float("nan")


def step_errors(command: np.ndarray, lin_vel_h: np.ndarray, yaw_rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per control step, the linear error ``|(v_x, v_y)_cmd - (v_x, v_y)|`` [m/s] and the yaw-rate error
    ``|wz_cmd - wz|`` [rad/s] (module docstring): ``command`` (..., 3), ``lin_vel_h`` (..., 2), ``yaw_rate`` (...)."""
    return np.linalg.norm(command[..., :2] - lin_vel_h, axis=-1), np.abs(command[..., 2] - yaw_rate)


def trailing_mean(x: np.ndarray, steps: int) -> np.ndarray:
    """The mean of ``x`` over its last ``steps`` entries along axis 0 at each index (over all of them before the
    ``steps``-th): ``x`` (steps_total, ...), the same shape back."""
    total = np.cumsum(x, axis=0, dtype=np.float64)
    total[steps:] = total[steps:] - total[:-steps]
    count = np.minimum(np.arange(1, x.shape[0] + 1), steps).reshape((-1,) + (1,) * (x.ndim - 1))
    return total / count


FALL_LOOKBACK_S = 0.5
"""How far back ``fall_events`` averages the measured velocity before a fall [s]."""


def fall_events(run: CommandRun, envs: np.ndarray) -> list[dict[str, Any]]:
    """Each fall of the envs ``envs`` (indices into the run's envs), in time order: ``env`` (its place in ``envs``),
    ``time_s`` (the end of the step it fell in) [s], ``command`` (v_x, v_y [m/s], yaw rate [rad/s]) it was
    following, ``command_held_s`` (how long that command had been held in this episode: since it was set or since
    the episode's reset, whichever is later) [s], and ``velocity_before`` (the measured v_x, v_y and yaw rate
    averaged over the last ``FALL_LOOKBACK_S`` of the episode up to the fall)."""
    window = max(1, round(FALL_LOOKBACK_S / run.control_dt))
    events = []
    for step, column in zip(*np.nonzero(run.fell[:, envs]), strict=True):
        env = envs[column]
        earlier_resets = np.flatnonzero(run.reset[:step, env])
        episode_start = earlier_resets[-1] + 1 if earlier_resets.size else 0
        command = run.command[episode_start : step + 1, env]
        changes = np.flatnonzero(np.any(command[1:] != command[:-1], axis=-1))
        held_from = episode_start + (changes[-1] + 1 if changes.size else 0)
        lookback = slice(max(episode_start, step + 1 - window), step + 1)
        events.append(
            {
                "env": int(column),
                "time_s": float((step + 1) * run.control_dt),
                "command": [float(x) for x in run.command[step, env]],
                "command_held_s": float((step + 1 - held_from) * run.control_dt),
                "velocity_before": [
                    *(float(x) for x in run.lin_vel_h[lookback, env].mean(axis=0)),
                    float(run.yaw_rate[lookback, env].mean()),
                ],
            }
        )
    return events


def describe_fall(event: dict[str, Any]) -> str:
    """One fall event in words, for a play's text output."""
    command = ", ".join(f"{x:g}" for x in np.round(event["command"], 2))
    v_x, v_y, yaw_rate = event["velocity_before"]
    return (
        f"env {event['env']} fell at {event['time_s']:.2f} s, {event['command_held_s']:.2f} s into the command"
        f" ({command}); over the {FALL_LOOKBACK_S:g} s before: v ({v_x:.2f}, {v_y:.2f}) m/s, wz {yaw_rate:.2f} rad/s"
    )


def tracking_rows(run: CommandRun) -> list[dict[str, Any]]:
    """One row per robot (means over its envs and steps): ``forward_velocity``, ``lateral_velocity`` [m/s] and
    ``yaw_rate`` [rad/s] measured in the heading frame, ``command`` (the mean command), ``tracking_error`` [m/s],
    ``yaw_rate_error`` [rad/s], their ``_windowed`` forms, ``speed`` [m/s], ``cpg_frequency_hz`` and
    ``cpg_amplitude`` (mean, std) (module docstring), ``falls`` (count) and ``fall_events`` (``fall_events``)."""
    linear_error, yaw_error = step_errors(run.command, run.lin_vel_h, run.yaw_rate)
    window = max(1, round(ERROR_WINDOW_S / run.control_dt))
    linear_windowed = np.linalg.norm(trailing_mean(run.command[..., :2] - run.lin_vel_h, window), axis=-1)
    yaw_windowed = np.abs(trailing_mean(run.command[..., 2] - run.yaw_rate, window))
    speed = np.linalg.norm(run.lin_vel_h, axis=-1)
    rows = []
    for index, name in enumerate(run.robots):
        mask = run.env_robot == index
        rows.append(
            {
                "robot": name,
                "forward_velocity": float(run.lin_vel_h[:, mask, 0].mean()),
                "lateral_velocity": float(run.lin_vel_h[:, mask, 1].mean()),
                "yaw_rate": float(run.yaw_rate[:, mask].mean()),
                "command": [float(x) for x in run.command[:, mask].mean(axis=(0, 1))],
                "tracking_error": float(linear_error[:, mask].mean()),
                "yaw_rate_error": float(yaw_error[:, mask].mean()),
                "tracking_error_windowed": float(linear_windowed[:, mask].mean()),
                "yaw_rate_error_windowed": float(yaw_windowed[:, mask].mean()),
                "speed": float(speed[:, mask].mean()),
                "falls": int(run.fell[:, mask].sum()),
                "fall_events": fall_events(run, np.flatnonzero(mask)),
                "cpg_frequency_hz": {
                    **mean_std(run.cpg_frequency[:, mask]),
                    "step_change": step_change(run.cpg_frequency[:, mask], run.reset[:, mask]),
                },
                "cpg_amplitude": {
                    **mean_std(run.cpg_amplitude[:, mask]),
                    "step_change": step_change(run.cpg_amplitude[:, mask], run.reset[:, mask]),
                },
            }
        )
    return rows


def goal_rows(random_rows: list[dict[str, Any]], zero_rows: list[dict[str, Any]], goal: TrackingGoal = GOAL):
    """Per robot, the goal's numbers and whether it is met: ``tracking_error``, ``yaw_rate_error``, ``falls`` (of
    both runs), ``zero_speed`` (mean speed under the zero command) [m/s], ``meets_goal`` and ``misses`` (what
    failed, in words). The same over 0.5 s means: ``zero_drift`` [m/s] (the zero command's
    ``tracking_error_windowed``: the base's speed averaged over 0.5 s windows, its sway within each stride left
    out) and ``meets_goal_windowed`` (the windowed errors and ``zero_drift`` against the same bounds, no falls).
    ``zero_cpg_frequency_hz``: the zero command run's ``cpg_frequency_hz`` (0 for legs that stand).
    ``fall_events``: both runs' (``fall_events``), each marked ``run`` ``random`` or ``zero``.
    The goal's verdict is ``meets_goal``; the windowed one says how much of a miss is the gait's sway."""
    zero = {row["robot"]: row for row in zero_rows}
    rows = []
    for row in random_rows:
        z = zero[row["robot"]]
        falls = row["falls"] + z["falls"]
        checks = {
            f"tracking_error {row['tracking_error']:.3f} >= {goal.tracking_error} m/s": row["tracking_error"]
            < goal.tracking_error,
            f"yaw_rate_error {row['yaw_rate_error']:.3f} >= {goal.yaw_rate_error} rad/s": row["yaw_rate_error"]
            < goal.yaw_rate_error,
            f"{falls} fall{'' if falls == 1 else 's'}": falls == 0,
            f"zero-command speed {z['speed']:.3f} >= {goal.zero_speed} m/s": z["speed"] < goal.zero_speed,
        }
        misses = [what for what, ok in checks.items() if not ok]
        zero_drift = z["tracking_error_windowed"]
        windowed = (
            row["tracking_error_windowed"] < goal.tracking_error
            and row["yaw_rate_error_windowed"] < goal.yaw_rate_error
            and falls == 0
            and zero_drift < goal.zero_speed
        )
        rows.append(
            {
                **row,
                "falls": falls,
                "random_falls": row["falls"],
                "zero_falls": z["falls"],
                "fall_events": [{**event, "run": "random"} for event in row["fall_events"]]
                + [{**event, "run": "zero"} for event in z["fall_events"]],
                "zero_speed": z["speed"],
                "zero_drift": zero_drift,
                "zero_cpg_frequency_hz": z["cpg_frequency_hz"],
                "meets_goal": not misses,
                "misses": misses,
                "meets_goal_windowed": windowed,
            }
        )
    return rows


TABLE_COLUMNS = (
    ("forward_velocity", "v_x[m/s]", "{:9.3f}"),
    ("lateral_velocity", "v_y[m/s]", "{:9.3f}"),
    ("yaw_rate", "wz[rad/s]", "{:10.3f}"),
    ("tracking_error", "err_v[m/s]", "{:11.3f}"),
    ("yaw_rate_error", "err_wz[rad/s]", "{:14.3f}"),
    ("speed", "|v|[m/s]", "{:9.3f}"),
    ("falls", "falls", "{:6d}"),
)
"""Table columns of a commanded run: row key, header, format."""
GOAL_COLUMNS = (
    *(column for column in TABLE_COLUMNS if column[0] != "speed"),
    ("zero_speed", "zero|v|[m/s]", "{:13.3f}"),
    ("meets_goal", "goal", "{!s:>6}"),
    ("tracking_error_windowed", "0.5s:err_v", "{:11.3f}"),
    ("yaw_rate_error_windowed", "err_wz", "{:7.3f}"),
    ("zero_drift", "zero|v|", "{:8.3f}"),
    ("meets_goal_windowed", "goal", "{!s:>6}"),
)
"""Table columns of a goal run."""


def format_rows(rows: list[dict[str, Any]], columns=TABLE_COLUMNS) -> str:
    """The rows as a text table, one line per robot."""
    width = max([14, *(len(str(row["robot"])) for row in rows)])
    header = f"{'robot':{width}s}" + "".join(f" {title:>{len(fmt.format(0))}s}" for _, title, fmt in columns)
    lines = [header]
    for row in rows:
        lines.append(f"{row['robot']:{width}s}" + "".join(f" {fmt.format(row[key])}" for key, _, fmt in columns))
    return "\n".join(lines)
