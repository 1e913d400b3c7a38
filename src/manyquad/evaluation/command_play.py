"""``manyquad play`` of a commanded policy: build the env, run the commands, measure tracking (and the goal).

Modes (:class:`CommandPlan`): ``segments`` given (a fixed command, the zero command, a command file): the env holds
them (``env.set_command``); ``random``: the env draws its commands as in training (the checkpoint's ranges,
resampling time and zero fraction), seeded by the env's seed; ``goal``: issue 15's measurement, a run of random
commands drawn from the goal's ranges (no zero draws) and a run of the zero command, each from a fresh reset.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from manyquad.evaluation.commands import CommandSegment, command_per_step
from manyquad.evaluation.policy_env import make_policy_env
from manyquad.evaluation.progress import Progress
from manyquad.evaluation.tracking import GOAL, CommandRun, goal_env_overrides, goal_rows, run_commands, tracking_rows
from manyquad.policy.policy_file import load_policy_checkpoint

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
                f"issue 15's goal: random commands v_x in {list(g.lin_vel_x)} m/s, v_y in {list(g.lin_vel_y)} m/s, "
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
            " enabled = false), so it cannot follow --command / --command-file; train one with --config omni"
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
