"""The tasks table (``manyquad tasks``): what each task trains, its shipped policy, how it was trained, whether it
meets its goal and the command that retrains it. Every figure is read from the shipped files: the robots, sizes
and samples from the policy and its run config, the goal's verdict from its recorded measurement."""

from __future__ import annotations

from typing import Any

from manyquad.policy.tasks import TASKS, Task

COLUMNS = (
    ("task", "task"),
    ("robots", "robots"),
    ("sizes", "obs / actions"),
    ("policy", "shipped policy"),
    ("trained_on", "trained on"),
    ("goal", "goal met"),
    ("retrain", "retrain"),
)
"""(row key, header) of the table."""


def _samples(task: Task, derived: dict[str, Any]) -> str:
    """Samples the shipped policy trained on: its iterations (recorded in the file) x the batch; for a policy
    fine-tuned from another, those of its own run."""
    from manyquad.policy.policy_file import read_checkpoint

    infos = read_checkpoint(task.policy_path)["infos"]
    samples = float(infos.get("iterations", derived["max_iterations"]) * derived["samples_per_update"])
    return _format_samples(samples) + (" samples in its last run" if infos.get("init_from") else " samples")


def _format_samples(samples: float) -> str:
    """``1.4e8``: two significant digits, the exponent without its plus and zeros."""
    mantissa, exponent = f"{samples:.1e}".split("e")
    return f"{mantissa.removesuffix('.0')}e{int(exponent)}"


def task_row(task: Task) -> dict[str, Any]:
    """One task's row of the table, as plain values (``manyquad tasks --json`` would print these)."""
    derived = task.policy_config()["derived"]
    robots = derived["robot_names"]
    record = task.goal_record()
    met = "not measured" if record is None else record["summary"]
    return {
        "task": task.name,
        "purpose": task.purpose,
        "robots": str(len(robots)),
        "sizes": f"{derived['obs_dims']['policy']} / {derived['num_actions']}",
        "policy": f"policies/{task.name}.pt",
        "trained_on": f"{task.card}, {_samples(task, derived)}, {task.wall_clock}",
        "goal": f"{task.goal}: {met}",
        "retrain": task.retrain_command,
        "note": task.note,
    }


def task_rows() -> list[dict[str, Any]]:
    return [task_row(task) for task in TASKS.values()]


def task_table_markdown(rows: list[dict[str, Any]]) -> str:
    """The table as Markdown, each task's purpose (and note) under its name."""
    lines = ["| " + " | ".join(header for _, header in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in rows:
        cells = [f"**{row['task']}**: {row['purpose']}" + (f" ({row['note']})" if row["note"] else "")]
        cells += [f"`{row[key]}`" if key in ("policy", "retrain") else row[key] for key, _ in COLUMNS[1:]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def task_table_text(rows: list[dict[str, Any]]) -> str:
    """The table as plain text: one block per task."""
    blocks = []
    for row in rows:
        lines = [f"{row['task']}: {row['purpose']}"]
        lines += [f"  {header:14s} {row[key]}" for key, header in COLUMNS[1:]]
        if row["note"]:
            lines.append(f"  {'note':14s} {row['note']}")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)
