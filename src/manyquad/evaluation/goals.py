"""Each task's goal as a named check: run the policy as the goal says, give each robot a verdict, and say
whether the policy meets it. ``manyquad goal <task>`` prints the table; ``--record`` keeps it beside the shipped
policy, where ``manyquad tasks`` reads it.

The goals:

- ``forward``: every robot at or above the paper's velocity (``evaluation.paper``) over 20 s from 8 initial
  states each, with no fall;
- ``tracking``: the velocity-command goal of :mod:`manyquad.evaluation.tracking` (random commands, then the zero
  command; 2 envs per robot, seed 0), met by every robot;
- ``smooth``: the smooth-CPG goal of :mod:`manyquad.evaluation.smooth_goal` (8 envs x 20 s, the first 2 s left
  out), met by every robot;
- ``heldout``: each robot the paper holds out of training at 80 % or more of its paper velocity, no fall (8 x 20 s);
- ``payload``: A1 carrying 15 kg (120 % of its mass) at 1 m/s or more, no fall (8 x 20 s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from manyquad.evaluation.paper import PAPER_FIGURE3_VELOCITY, PAPER_FORWARD_VELOCITY

Column = tuple[str, str, str]
"""(row key, header, format) of a goal table."""


@dataclass
class GoalResult:
    """A goal measured on one policy: per-robot rows, each with ``meets`` and what it ``misses``."""

    goal: str
    description: str
    columns: list[Column]
    rows: list[dict[str, Any]]
    notes: list[str] = field(default_factory=list)
    """Lines printed under the table (e.g. the falls' times)."""
    unit: str = "robots"
    """What a row is, for the verdict (``loads`` for the payload goal)."""

    @property
    def met(self) -> int:
        return sum(bool(row["meets"]) for row in self.rows)

    @property
    def meets(self) -> bool:
        return self.met == len(self.rows)

    @property
    def summary(self) -> str:
        return f"{'yes' if self.meets else 'no'}: {self.met} of {len(self.rows)} {self.unit}"

    def markdown(self) -> str:
        """The table in Markdown, then the verdict."""
        headers = ["robot", *(header for _, header, _ in self.columns), "meets"]
        lines = ["| " + " | ".join(headers) + " |", "|---|" + "---:|" * len(self.columns) + "---|"]
        for row in self.rows:
            cells = [row["robot"], *(fmt.format(row[key]) for key, _, fmt in self.columns), _verdict(row)]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join([*lines, "", f"{self.description}: **{self.summary}**"])

    def text(self) -> str:
        """The table as plain text, then the verdict and the notes."""
        table = [["robot", *(header for _, header, _ in self.columns), "meets"]]
        for row in self.rows:
            table.append([row["robot"], *(fmt.format(row[key]) for key, _, fmt in self.columns), _verdict(row)])
        widths = [max(len(line[i]) for line in table) for i in range(len(table[0]) - 1)]
        lines = [
            f"{line[0]:{widths[0]}s} "
            + " ".join(f"{c:>{w}s}" for c, w in zip(line[1:-1], widths[1:], strict=True))
            + f"  {line[-1]}"
            for line in table
        ]
        return "\n".join([*lines, f"{self.description}: {self.summary}", *self.notes])

    def as_json(self) -> dict[str, Any]:
        return {
            "goal": self.goal,
            "description": self.description,
            "meets": self.meets,
            "robots_meeting_it": self.met,
            "robots": len(self.rows),
            "summary": self.summary,
            "rows": self.rows,
            "notes": self.notes,
            "unit": self.unit,
        }


def result_from_json(data: dict[str, Any]) -> GoalResult:
    """A recorded result (``GoalResult.as_json``, e.g. ``policies/<task>.goal.json``) read back, in its goal's
    columns."""
    columns = GOAL_COLUMNS[data["goal"]]
    notes, unit = list(data.get("notes", [])), data.get("unit", "robots")
    return GoalResult(data["goal"], data["description"], columns, data["rows"], notes, unit)


def _verdict(row: dict[str, Any]) -> str:
    return "yes" if row["meets"] else "no: " + ", ".join(row["misses"])


FORWARD_COLUMNS: list[Column] = [
    ("forward_velocity", "v_x [m/s]", "{:.2f}"),
    ("paper_velocity", "paper [m/s]", "{:.2f}"),
    ("of_paper", "of paper", "{:.0%}"),
    ("heading_change_deg", "turned [deg]", "{:.1f}"),
    ("falls", "falls", "{:d}"),
]

TRACKING_COLUMNS: list[Column] = [
    ("tracking_error", "err_v [m/s]", "{:.3f}"),
    ("yaw_rate_error", "err_wz [rad/s]", "{:.3f}"),
    ("zero_speed", "zero-command speed [m/s]", "{:.3f}"),
    ("falls", "falls", "{:d}"),
]

SMOOTH_COLUMNS: list[Column] = [
    ("forward_velocity", "v_x [m/s]", "{:.2f}"),
    ("paper_velocity", "paper [m/s]", "{:.2f}"),
    ("frequency_std", "f std [Hz]", "{:.2f}"),
    ("amplitude_std", "r std", "{:.2f}"),
    ("falls", "falls", "{:d}"),
]

HELDOUT_COLUMNS: list[Column] = [
    ("forward_velocity", "v_x [m/s]", "{:.2f}"),
    ("paper_velocity", "paper [m/s]", "{:.2f}"),
    ("of_paper", "of paper", "{:.0%}"),
    ("falls", "falls", "{:d}"),
]

PAYLOAD_COLUMNS: list[Column] = [
    ("load_fraction", "load / mass", "{:.0%}"),
    ("forward_velocity", "v_x [m/s]", "{:.2f}"),
    ("falls", "falls", "{:d}"),
]


GOAL_COLUMNS = {
    "forward": FORWARD_COLUMNS,
    "tracking": TRACKING_COLUMNS,
    "smooth": SMOOTH_COLUMNS,
    "heldout": HELDOUT_COLUMNS,
    "payload": PAYLOAD_COLUMNS,
}
"""Each goal's table columns."""


def paper_velocity(robot: str) -> float:
    """The paper's forward velocity of ``robot`` [m/s]: its text's number, else what its Figure 3 shows."""
    return PAPER_FORWARD_VELOCITY.get(robot, PAPER_FIGURE3_VELOCITY)


def _judged(row: dict[str, Any], misses: list[str]) -> dict[str, Any]:
    return {**row, "meets": not misses, "misses": misses}


FORWARD_SECONDS, FORWARD_ENVS = 20.0, 8


def forward_goal(checkpoint: str | Path, device: str = "cpu") -> GoalResult:
    from manyquad.evaluation.play import play

    rows = []
    for row in play(checkpoint, seconds=FORWARD_SECONDS, device=device, envs_per_robot=FORWARD_ENVS):
        paper = paper_velocity(row["robot"])
        row = {**row, "paper_velocity": paper, "of_paper": row["forward_velocity"] / paper}
        misses = [f"v_x {row['forward_velocity']:.2f} < {paper:g}"] if row["forward_velocity"] < paper else []
        misses += [f"{row['falls']} falls"] if row["falls"] else []
        rows.append(_judged(row, misses))
    return GoalResult(
        "forward",
        f"every robot at or above the paper's velocity, no fall ({FORWARD_ENVS} envs x {FORWARD_SECONDS:g} s)",
        FORWARD_COLUMNS,
        rows,
    )


TRACKING_ENVS, TRACKING_SEED = 2, 0


def tracking_goal(checkpoint: str | Path, device: str = "cpu") -> GoalResult:
    from manyquad.evaluation.play import CommandPlan, play_commands
    from manyquad.evaluation.tracking import GOAL, describe_fall

    result = play_commands(
        checkpoint,
        CommandPlan("goal", source="goal"),
        robots=None,
        seconds=GOAL.seconds,
        device=device,
        envs_per_robot=TRACKING_ENVS,
        seed=TRACKING_SEED,
    )
    rows = [_judged(row, list(row["misses"])) for row in result.rows]
    notes = [f"  {row['robot']}: {describe_fall(event)}" for row in result.rows for event in row["fall_events"]]
    return GoalResult(
        "tracking",
        f"tracking error < {GOAL.tracking_error} m/s and {GOAL.yaw_rate_error} rad/s under random commands, no fall,"
        f" |v| < {GOAL.zero_speed} m/s at a zero command ({TRACKING_ENVS} envs x {GOAL.seconds:g} s each, seed"
        f" {TRACKING_SEED})",
        TRACKING_COLUMNS,
        rows,
        notes,
    )


SMOOTH_SECONDS, SMOOTH_WARMUP_S, SMOOTH_ENVS = 20.0, 2.0, 8


def smooth_goal(checkpoint: str | Path, device: str = "cpu") -> GoalResult:
    from manyquad.evaluation.evaluate import evaluate_checkpoint
    from manyquad.evaluation.smooth_goal import SMOOTH_GOAL, smooth_goal_misses

    evaluation, _ = evaluate_checkpoint(
        checkpoint, seconds=SMOOTH_SECONDS, warmup_s=SMOOTH_WARMUP_S, device=device, envs_per_robot=SMOOTH_ENVS
    )
    rows = []
    for row in evaluation.rows:
        flat = {
            "robot": row["robot"],
            "forward_velocity": row["forward_velocity"],
            "paper_velocity": paper_velocity(row["robot"]),
            "frequency_std": row["cpg_frequency_hz"]["std"],
            "amplitude_std": row["cpg_amplitude"]["std"],
            "falls": row["falls"],
        }
        rows.append(_judged(flat, smooth_goal_misses(row)))
    g = SMOOTH_GOAL
    return GoalResult(
        "smooth",
        f"CPG frequency std < {g.frequency_std_hz} Hz and amplitude std < {g.amplitude_std}, at the paper's velocity,"
        f" at most {g.max_falls} fall ({SMOOTH_ENVS} envs x {SMOOTH_SECONDS:g} s, the first {SMOOTH_WARMUP_S:g} s"
        " left out)",
        SMOOTH_COLUMNS,
        rows,
    )


HELDOUT_FRACTION = 0.8


def heldout_goal(checkpoint: str | Path, device: str = "cpu") -> GoalResult:
    from manyquad.evaluation.experiments import HELD_OUT, zero_shot

    rows = []
    for row in zero_shot(checkpoint, HELD_OUT, seconds=FORWARD_SECONDS, device=device, envs_per_robot=FORWARD_ENVS):
        paper = paper_velocity(row["robot"])
        row = {**row, "paper_velocity": paper, "of_paper": row["forward_velocity"] / paper}
        misses = [f"{row['trained']}: trained on it"] if row["trained"] == "yes" else []
        if row["of_paper"] < HELDOUT_FRACTION:
            misses.append(f"v_x {row['of_paper']:.0%} of paper")
        misses += [f"{row['falls']} falls"] if row["falls"] else []
        rows.append(_judged(row, misses))
    return GoalResult(
        "heldout",
        f"each held-out robot at {HELDOUT_FRACTION:.0%} or more of its paper velocity, no fall ({FORWARD_ENVS} envs"
        f" x {FORWARD_SECONDS:g} s)",
        HELDOUT_COLUMNS,
        rows,
    )


PAYLOAD_ROBOT, PAYLOAD_KG, PAYLOAD_VELOCITY = "a1", 15.0, 1.0


def payload_goal(checkpoint: str | Path, device: str = "cpu") -> GoalResult:
    from manyquad.evaluation.experiments import payload

    rows = []
    for row in payload(
        checkpoint,
        robot=PAYLOAD_ROBOT,
        loads=(0.0, PAYLOAD_KG),
        seconds=FORWARD_SECONDS,
        device=device,
        envs_per_load=FORWARD_ENVS,
    ):
        row = {**row, "robot": f"{row['robot']} + {row['load_kg']:g} kg"}
        misses = (
            [f"v_x {row['forward_velocity']:.2f} < {PAYLOAD_VELOCITY:g}"]
            if row["forward_velocity"] < PAYLOAD_VELOCITY
            else []
        )
        misses += [f"{row['falls']} falls"] if row["falls"] else []
        rows.append(_judged(row, misses))
    return GoalResult(
        "payload",
        f"{PAYLOAD_ROBOT} with and without {PAYLOAD_KG:g} kg at {PAYLOAD_VELOCITY:g} m/s or more, no fall"
        f" ({FORWARD_ENVS} envs x {FORWARD_SECONDS:g} s)",
        PAYLOAD_COLUMNS,
        rows,
        unit="loads",
    )


GOALS: dict[str, Callable[[str | Path, str], GoalResult]] = {
    "forward": forward_goal,
    "tracking": tracking_goal,
    "smooth": smooth_goal,
    "heldout": heldout_goal,
    "payload": payload_goal,
}
"""Every goal by name: a function of (checkpoint, device)."""
