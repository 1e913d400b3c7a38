"""``manyquad play``: a trained policy run deterministically (the actor's mean, through its observation
normalizer) and measured per robot; a commanded policy under commands, with the tracking goal's verdict; the text
and the JSON report of either.

Plain play (:func:`play`) reports velocity, tilt, heading change, falls and the CPG per robot. A commanded policy
(``[env.commands]``) is played under a :class:`CommandPlan` (:func:`play_commands`): ``segments`` given (a fixed
command, the zero command, a command file): the env holds them (``env.set_command``); ``random``: the env draws its
commands as in training (the checkpoint's ranges, resampling time and zero fraction), seeded by the env's seed;
``goal``: the tracking goal's measurement (``evaluation.tracking.TrackingGoal``), a run of random commands drawn from
the goal's ranges (no zero draws) and a run of the zero command, each from a fresh reset. :func:`run_play` is the
command: it picks the mode from the checkpoint and the request, runs it, and writes the text and the JSON.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from manyquad.errors import UsageError, as_user_error
from manyquad.evaluation.commands import (
    CommandError,
    CommandSegment,
    command_per_step,
    load_command_file,
    total_duration,
)
from manyquad.evaluation.policy_env import make_policy_env
from manyquad.evaluation.progress import Progress
from manyquad.evaluation.tracking import (
    GOAL,
    GOAL_COLUMNS,
    CommandRun,
    describe_fall,
    format_rows,
    goal_env_overrides,
    goal_rows,
    run_commands,
    tracking_rows,
)
from manyquad.files import write_text
from manyquad.policy.config import TrainConfig
from manyquad.policy.env_factory import resolve_env_factory
from manyquad.policy.policy_file import build_actor, evaluation_env_config, load_policy_checkpoint

# ----------------------------------------------------------------------------------------------
# Plain play

COLUMNS = (
    ("forward_velocity", "v_x[m/s]", "{:9.3f}"),
    ("tilt_deg", "tilt[deg]", "{:9.2f}"),
    ("heading_change_deg", "turned[deg]", "{:11.1f}"),
    ("falls", "falls", "{:6d}"),
    ("cpg_frequency", "f[Hz]", "{:7.3f}"),
    ("cpg_amplitude", "r", "{:7.3f}"),
    ("forward_velocity_sd", "sd(v_x)", "{:7.3f}"),
)
"""Table columns: row key, header, format."""
HEADING_FRAME_KEYS = ("lateral_velocity", "yaw_rate")
"""Metrics in the JSON rows but not the table: v_y [m/s] and yaw rate [rad/s] in the heading frame."""


def play(
    checkpoint: str | Path,
    *,
    robots: list[str] | None = None,
    seconds: float = 20.0,
    device: str = "cpu",
    env_factory: str | None = None,
    envs_per_robot: int = 8,
    seed: int | None = None,
    phase_coupling: float | None = None,
    coupling_gait: str | None = None,
    start_in_gait: bool = False,
) -> list[dict[str, Any]]:
    """Run the policy for ``seconds`` of simulated time on ``envs_per_robot`` envs per robot (each from its own
    random initial condition); one row of statistics per robot, means over its envs.

    Rows: ``robot``, mean ``forward_velocity`` [m/s], ``forward_velocity_sd`` (the spread of the envs' mean
    forward velocities [m/s]; 0 for one env), mean ``tilt_deg`` [deg], mean ``heading_change_deg`` (the
    absolute yaw turned since the episode's reset [deg]: how far the robot strays from walking along x), ``falls``
    (count), mean ``cpg_frequency`` [Hz] and mean ``cpg_amplitude`` (r) over the four legs. ``robots=None``: the
    robots the policy was trained on (any library robot may be named, e.g. the held-out ones). Where the env
    measures them (``ManyQuadrupedEnv``), rows also hold the mean ``lateral_velocity`` [m/s] and ``yaw_rate``
    [rad/s] in the heading frame. ``seed``: the env's seed instead of the checkpoint's (other initial conditions).
    A commanded policy (``[env.commands]``) is played by :func:`play_commands` instead.
    ``phase_coupling`` [rad/s] and ``coupling_gait``: the CPG's phase coupling (``CpgConfig``) instead of the one the
    policy was trained with, e.g. to try it on a policy trained without (docs/results.md, "paper_heading").
    ``start_in_gait``: start every episode's legs in the coupling gait's phases (``[env.reset] start_in_gait``) also
    where the policy was trained without, as a hardware controller may.
    """
    if not isinstance(envs_per_robot, int) or envs_per_robot < 1:
        raise ValueError(f"envs per robot must be a positive integer, got {envs_per_robot!r}")
    state, cfg = load_policy_checkpoint(checkpoint, device)
    names = robots or list(cfg.env.robots)
    overrides: dict[str, Any] = {} if seed is None else {"seed": seed}
    if phase_coupling is not None or coupling_gait is not None:
        cpg = cfg.env.cpg  # CpgConfig checks the values
        overrides["cpg"] = dataclasses.replace(
            cpg,
            phase_coupling=cpg.phase_coupling if phase_coupling is None else phase_coupling,
            coupling_gait=cpg.coupling_gait if coupling_gait is None else coupling_gait,
        )
    if start_in_gait:
        overrides["reset"] = dataclasses.replace(cfg.env.reset, start_in_gait=True)
    env_cfg = evaluation_env_config(cfg.env, names, envs_per_robot, device, **overrides)
    env = resolve_env_factory(env_factory)(env_cfg)
    obs = env.get_observations()
    actor = build_actor(state, obs, env.num_actions, device, source=str(checkpoint))
    steps = max(1, round(seconds / env_cfg.control_dt))
    measured = [key for key, _, _ in COLUMNS if key != "forward_velocity_sd"]  # the sd is over envs, below
    sums = {key: torch.zeros(env.num_envs, dtype=torch.float64, device=device) for key in measured}
    with torch.inference_mode():
        for _ in range(steps):
            obs, _, _, _ = env.step(actor(obs))
            m = env.metrics()
            sums["forward_velocity"] += m["forward_velocity"]
            sums["tilt_deg"] += torch.rad2deg(m["tilt"])
            sums["heading_change_deg"] += torch.rad2deg(m["yaw_since_reset"].abs())
            sums["falls"] += m["fell"].double()
            sums["cpg_frequency"] += m["cpg_frequency"].mean(dim=-1)
            sums["cpg_amplitude"] += m["cpg_amplitude"].mean(dim=-1)
            for key in HEADING_FRAME_KEYS:
                if key in m:  # the project's env measures them; a test env may not
                    sums.setdefault(key, torch.zeros_like(sums["falls"]))
                    sums[key] += m[key]
    env_robot = env.env_robot.to(device)
    rows = []
    for index, name in enumerate(env.robot_names):
        mask = env_robot == index
        row: dict[str, Any] = {"robot": name}
        for key in sums:
            total = sums[key][mask].sum().item()
            row[key] = round(total) if key == "falls" else total / (steps * int(mask.sum()))
        per_env = sums["forward_velocity"][mask] / steps
        row["forward_velocity_sd"] = per_env.std(correction=0).item()
        rows.append(row)
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a text table, one line per robot."""
    width = max([14, *(len(str(row["robot"])) for row in rows)])  # a robot given by its file's path is long
    lines = [f"{'robot':{width}s}" + "".join(f" {header:>{len(fmt.format(0))}s}" for _, header, fmt in COLUMNS)]
    for row in rows:
        lines.append(f"{row['robot']:{width}s}" + "".join(f" {fmt.format(row[key])}" for key, _, fmt in COLUMNS))
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Commanded play

ZERO = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CommandPlan:
    """What to command: ``mode`` ``fixed``, ``file`` or ``zero`` (with ``segments``), ``random`` or ``goal``."""

    mode: str
    segments: list[CommandSegment] | None = None
    source: str = ""
    """Where the commands come from, in words (the argument, or the file)."""

    def describe(self) -> str:
        if self.mode == "random":
            return "commands drawn by the env as in training (the checkpoint's ranges and resampling time)"
        if self.mode == "goal":
            g = GOAL
            return (
                f"the tracking goal: random commands v_x in {list(g.lin_vel_x)} m/s, v_y in {list(g.lin_vel_y)} m/s, "
                f"yaw rate in {list(g.yaw_rate)} rad/s, then the zero command, each run from a reset"
            )
        assert self.segments is not None
        parts = [f"({', '.join(f'{x:g}' for x in s.command)}) for {s.duration_s:g} s" for s in self.segments]
        return f"command {self.source}: " + ", then ".join(parts) if self.mode == "file" else f"command {parts[0]}"

    def title(self) -> str:
        """A one-line name of the plan, for a figure's title."""
        if self.mode in ("random", "goal"):
            return "random commands (training's draws)" if self.mode == "random" else "goal: random commands"
        assert self.segments is not None
        if self.mode == "file":
            seconds = sum(s.duration_s for s in self.segments)
            return f"command file {Path(self.source).name} ({len(self.segments)} segments, {seconds:g} s)"
        return f"command ({', '.join(f'{x:g}' for x in self.segments[0].command)})"

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"mode": self.mode, "source": self.source}
        if self.segments is not None:
            out["segments"] = [{"duration_s": s.duration_s, "command": list(s.command)} for s in self.segments]
        return out


@dataclass
class CommandPlay:
    """The rows per robot and the recorded runs (``zero_run`` only for the goal)."""

    rows: list[dict[str, Any]]
    run: CommandRun
    seed: int
    zero_run: CommandRun | None = None
    zero_rows: list[dict[str, Any]] = field(default_factory=list)


def untrained_command_warning(
    commands: Sequence[tuple[float, float, float]], cfg: TrainConfig, source: str = "--command"
) -> str | None:
    """A one-line warning if any of ``commands`` (v_x, v_y, yaw rate; one, or a command file's segments) lies
    outside the ranges the policy was trained on (its ``[env.commands]`` ``lin_vel_x``, ``lin_vel_y``,
    ``yaw_rate``), else ``None``: it still plays. ``source`` names where the commands came from."""
    ranges = cfg.env.commands
    found = []
    for index, command in enumerate(commands):
        outside = [
            f"{name} {value:g} outside [{lo:g}, {hi:g}]"
            for name, value, (lo, hi) in zip(
                ("vx", "vy", "wz"), command, (ranges.lin_vel_x, ranges.lin_vel_y, ranges.yaw_rate), strict=True
            )
            if not lo <= value <= hi
        ]
        if outside:
            where = f"segment {index + 1} " if len(commands) > 1 else ""
            found.append(f"{where}{','.join(f'{x:g}' for x in command)}: {', '.join(outside)}")
    if not found:
        return None
    return (
        f"warning: {source} {'; '.join(found)}, the trained range ([env.commands] lin_vel_x, lin_vel_y, yaw_rate);"
        " playing it anyway"
    )


def check_takes_commands(checkpoint: str | Path, device: str = "cpu") -> bool:
    """Whether the checkpoint's policy observes velocity commands (``[env.commands] enabled``)."""
    _, cfg = load_policy_checkpoint(checkpoint, device)
    return cfg.env.commands.enabled


def play_commands(
    checkpoint: str | Path,
    plan: CommandPlan,
    *,
    robots: list[str] | None,
    seconds: float,
    device: str = "cpu",
    env_factory: str | None = None,
    envs_per_robot: int = 8,
    seed: int | None = None,
    progress: Progress | None = None,
    start_in_gait: bool = False,
) -> CommandPlay:
    """Run the checkpoint's policy under ``plan`` for ``seconds`` [s] (each run of the goal that long);
    ValueError naming the checkpoint if its policy takes no commands. ``progress``: called with a line about every
    2 simulated seconds of each run. ``start_in_gait``: start every episode's legs in the coupling gait's phases
    (``[env.reset] start_in_gait``) also where the policy was trained without, as a hardware controller may."""
    _, cfg = load_policy_checkpoint(checkpoint, device)
    if not cfg.env.commands.enabled:
        raise ValueError(
            f"{checkpoint}: this policy was trained without velocity commands (config {cfg.name!r}: [env.commands]"
            " enabled = false), so it cannot follow --command / --command-file; train one with --config velocity"
        )
    overrides: dict[str, Any] = {} if seed is None else {"seed": seed}
    if plan.mode == "goal":
        overrides.update(goal_env_overrides(cfg.env))
    if start_in_gait:
        overrides["reset"] = dataclasses.replace(cfg.env.reset, start_in_gait=True)

    def build():
        return make_policy_env(
            checkpoint, robots, device=device, envs_per_robot=envs_per_robot, env_factory=env_factory, **overrides
        )

    policy_env = build()
    steps = max(1, round(seconds / policy_env.env_config.control_dt))
    dt = policy_env.env_config.control_dt
    schedule = None if plan.segments is None else command_per_step(plan.segments, steps, dt)
    label = "goal, random commands" if plan.mode == "goal" else "play"
    run = run_commands(policy_env, steps, schedule, progress=progress, label=label)
    rows = tracking_rows(run)
    used_seed = int(policy_env.env_config.seed)
    if plan.mode != "goal":
        return CommandPlay(rows=rows, run=run, seed=used_seed)
    del policy_env
    zero_env = build()
    zero_schedule = command_per_step([CommandSegment(seconds, ZERO)], steps, run.control_dt)
    zero_run = run_commands(zero_env, steps, zero_schedule, progress=progress, label="goal, zero command")
    zero_rows = tracking_rows(zero_run)
    return CommandPlay(rows=goal_rows(rows, zero_rows), run=run, seed=used_seed, zero_run=zero_run, zero_rows=zero_rows)


# ----------------------------------------------------------------------------------------------
# The command: a request, its mode, its text and its JSON report


@dataclass(frozen=True)
class PlayRequest:
    """What ``manyquad play`` is asked to do (the command line's arguments)."""

    checkpoint: Path
    robots: list[str] | None = None
    """Robot names or files; None: the robots the policy was trained on."""
    seconds: float | None = None
    """Simulated time per robot [s]; None: 20 s, a command file's length, or the tracking goal's."""
    envs_per_robot: int = 8
    device: str = "cpu"
    env_factory: str | None = None
    seed: int | None = None
    """The env's seed instead of the checkpoint's."""
    phase_coupling: float | None = None
    """[rad/s]: the CPG's phase coupling instead of the policy's (plain play only)."""
    coupling_gait: str | None = None
    """The gait of ``phase_coupling`` (plain play only)."""
    start_in_gait: bool = False
    command: tuple[float, float, float] | str | None = None
    """(v_x [m/s], v_y [m/s], yaw rate [rad/s]), or ``zero``, ``random``, ``goal`` (a commanded policy only)."""
    command_file: Path | None = None
    """A timed sequence of commands (``evaluation.commands.load_command_file``)."""
    json: Path | None = None
    """Also write the report as JSON here."""
    figure: Path | None = None
    """A commanded run's tracking figure (default with ``json``: next to it, ``<json stem>.png``)."""

    def envs_note(self) -> str:
        return f", means over {self.envs_per_robot} envs per robot" if self.envs_per_robot > 1 else ""

    def start_note(self) -> str:
        return ", every episode started in the gait (--start-in-gait)" if self.start_in_gait else ""


def run_play(request: PlayRequest, out: Callable[[str], None] = print, progress: Progress | None = None) -> None:
    """Play the request's checkpoint: plain, or under commands where the policy takes them or the request gives any.
    ``out`` gets each line of the text report; ``progress`` a line about every 2 simulated seconds of a commanded
    run. :class:`UsageError` (one line) for a request that does not fit the checkpoint."""
    segments = None
    if request.command_file is not None:  # the file's mistakes first: they are the caller's whatever the policy
        try:
            segments = load_command_file(request.command_file)
        except CommandError as exc:
            raise UsageError(f"--command-file: {exc}") from exc
    with as_user_error(ValueError):  # a file that is not a manyquad checkpoint
        commanded = check_takes_commands(request.checkpoint, request.device)
    if commanded or request.command is not None or request.command_file is not None:
        _play_commanded(request, commanded, segments, out, progress)
        return
    if request.figure is not None:
        raise UsageError(f"--figure plots commanded velocities; {request.checkpoint} takes no commands")
    _play_plain(request, out)


def _play_plain(request: PlayRequest, out: Callable[[str], None]) -> None:
    seconds = request.seconds or 20.0
    if request.coupling_gait is not None and request.phase_coupling is None:
        raise UsageError("--coupling-gait needs --phase-coupling W (the coupling's weight)")
    with as_user_error(ValueError):  # an unknown robot, a bad coupling
        rows = play(
            request.checkpoint,
            robots=request.robots,
            seconds=seconds,
            device=request.device,
            env_factory=request.env_factory,
            envs_per_robot=request.envs_per_robot,
            seed=request.seed,
            phase_coupling=request.phase_coupling,
            coupling_gait=request.coupling_gait,
            start_in_gait=request.start_in_gait,
        )
    coupling = ""
    if request.phase_coupling is not None:
        gait = request.coupling_gait or "the trained gait"
        coupling = f", phases coupled: w = {request.phase_coupling} rad/s, {gait}"
    notes = request.envs_note() + coupling + request.start_note()
    out(f"policy {request.checkpoint}, {seconds:g} s per robot, deterministic (actor mean){notes}")
    out(format_table(rows))
    if request.json:
        report = {
            "checkpoint": str(request.checkpoint),
            "seconds": seconds,
            "envs_per_robot": request.envs_per_robot,
            "device": request.device,
            "phase_coupling": request.phase_coupling,
            "coupling_gait": request.coupling_gait,
            "start_in_gait": request.start_in_gait,
            "robots": rows,
        }
        _write_json(request.json, report)


def command_plan(
    request: PlayRequest, segments: list[CommandSegment] | None, out: Callable[[str], None] = print
) -> tuple[CommandPlan, float]:
    """The request's plan and its seconds per run: a command file's segments, ``random`` (also when no command is
    given, said on ``out``), the goal, the zero command or a fixed one."""
    seconds = request.seconds
    command = request.command
    if segments is not None:
        plan = CommandPlan("file", segments, source=str(request.command_file))
        seconds = seconds or total_duration(segments)
    elif command is None or command == "random":
        plan = CommandPlan("random", source="random" if command else "none given")
        if command is None:
            out("no --command: the env draws commands as in training (as --command random)")
    elif command == "goal":
        plan = CommandPlan("goal", source="goal")
        seconds = seconds or GOAL.seconds
    elif command == "zero":
        plan = CommandPlan("zero", [CommandSegment(seconds or 20.0, ZERO)], source=_command_text(ZERO))
    else:
        assert not isinstance(command, str), f"unknown command word {command!r}"
        plan = CommandPlan("fixed", [CommandSegment(seconds or 20.0, command)], source=_command_text(command))
    return plan, seconds or 20.0


def _command_text(command: tuple[float, float, float]) -> str:
    return ",".join(f"{x:g}" for x in command)


def _play_commanded(
    request: PlayRequest,
    commanded: bool,
    segments: list[CommandSegment] | None,
    out: Callable[[str], None],
    progress: Progress | None,
) -> None:
    if request.phase_coupling is not None or request.coupling_gait is not None:
        raise UsageError("--phase-coupling and --coupling-gait are for policies without velocity commands")
    if not commanded:
        flag = "--command" if request.command is not None else "--command-file"
        raise UsageError(
            f"{flag}: {request.checkpoint} was trained without velocity commands ([env.commands] enabled ="
            " false): it cannot follow one (train a commanded policy, e.g. --config velocity)"
        )
    warning = None
    if isinstance(request.command, tuple):
        cfg = load_policy_checkpoint(request.checkpoint, "cpu")[1]
        warning = untrained_command_warning([request.command], cfg)
    elif segments is not None:
        cfg = load_policy_checkpoint(request.checkpoint, "cpu")[1]
        warning = untrained_command_warning(
            [segment.command for segment in segments], cfg, f"--command-file {request.command_file}:"
        )
    if warning is not None:
        print(warning, file=sys.stderr, flush=True)
    plan, seconds = command_plan(request, segments, out)
    with as_user_error(ValueError):  # an unknown robot
        result = play_commands(
            request.checkpoint,
            plan,
            robots=request.robots,
            seconds=seconds,
            device=request.device,
            env_factory=request.env_factory,
            envs_per_robot=request.envs_per_robot,
            seed=request.seed,
            progress=progress,
            start_in_gait=request.start_in_gait,
        )
    notes = request.envs_note() + f", seed {result.seed}" + request.start_note()
    out(f"policy {request.checkpoint}, {seconds:g} s per robot, deterministic (actor mean){notes}")
    out(plan.describe())
    for line in command_summary(plan, result):
        out(line)
    figure, cpg_figure = _command_figures(request, plan, result)
    if figure is not None:
        out(f"figures {figure}, {cpg_figure}")
    if request.json:
        _write_json(request.json, command_report(request, seconds, plan, result, figure, cpg_figure))


def command_summary(plan: CommandPlan, result: CommandPlay) -> list[str]:
    """The text of a commanded run after its header: the table, the goal's verdict (for the goal), each fall."""
    rows = result.rows
    lines = []
    if plan.mode == "goal":
        lines.append(format_rows(rows, GOAL_COLUMNS))
        lines.append(
            f"goal (err_v < {GOAL.tracking_error} m/s, err_wz < {GOAL.yaw_rate_error} rad/s, no falls, zero-command"
            f" |v| < {GOAL.zero_speed} m/s): {_meeting(rows, 'meets_goal')} of {len(rows)} robots meet it"
        )
        windowed = _meeting(rows, "meets_goal_windowed")
        lines.append(
            f"over 0.5 s means (the 0.5s: columns, each stride's sway averaged out): {windowed} of {len(rows)}; the"
            " goal's verdict is the per-step one above"
        )
        lines += [f"  {row['robot']}: " + "; ".join(row["misses"]) for row in rows if row["misses"]]
    else:
        lines.append(format_rows(rows))
    for row in rows:
        for event in row["fall_events"]:
            where = {"random": " under random commands", "zero": " under the zero command"}.get(event.get("run"), "")
            lines.append(f"  {row['robot']}{where}: {describe_fall(event)}")
    return lines


def _meeting(rows: list[dict[str, Any]], verdict: str) -> int:
    """How many robots' rows hold ``verdict`` (``meets_goal`` or ``meets_goal_windowed``)."""
    return sum(row[verdict] for row in rows)


def _command_figures(request: PlayRequest, plan: CommandPlan, result: CommandPlay) -> tuple[Path | None, Path | None]:
    """The tracking figure and its CPG figure, where asked (``figure``, or next to ``json``)."""
    from manyquad.evaluation.tracking_figure import cpg_figure_path, plot_cpg, plot_tracking

    figure = request.figure or (request.json.with_suffix(".png") if request.json else None)
    if figure is None:
        return None, None
    title = f"{request.checkpoint.name}: {plan.title()}, seed {result.seed}"
    plot_tracking(result.run, figure, title=title)
    return figure, plot_cpg(result.run, cpg_figure_path(figure), title=f"{title}: CPG commands")


def command_report(
    request: PlayRequest,
    seconds: float,
    plan: CommandPlan,
    result: CommandPlay,
    figure: Path | None,
    cpg_figure: Path | None,
) -> dict[str, Any]:
    """A commanded run's JSON report: the request, the plan, the figures' paths and the rows; for the goal also the
    goal's bounds, how many robots meet it and the zero command's rows."""
    report: dict[str, Any] = {
        "checkpoint": str(request.checkpoint),
        "seconds": seconds,
        "envs_per_robot": request.envs_per_robot,
        "device": request.device,
        "seed": result.seed,
        "start_in_gait": request.start_in_gait,
        "command": plan.as_json(),
        "figure": str(figure),
        "cpg_figure": str(cpg_figure),
        "robots": result.rows,
    }
    if plan.mode == "goal":
        report["goal"] = {
            **{k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(GOAL).items()},
            "robots_meeting_it": _meeting(result.rows, "meets_goal"),
            "robots_meeting_it_windowed": _meeting(result.rows, "meets_goal_windowed"),
        }
        report["zero_command"] = result.zero_rows
    return report


def _write_json(path: Path, report: dict[str, Any]) -> None:
    write_text(path, json.dumps(report, indent=2) + "\n")
