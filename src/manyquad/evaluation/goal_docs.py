"""The docs' generated tables: the README's tasks table and, in docs/results.md, each task's goal table, written
from the code's own output (``manyquad tasks --write-docs``) so that a number the docs state is the one measured.

A generated block sits between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``: ``tasks`` in the README,
``goal:<task>`` in the results (from the recorded ``policies/<task>.goal.json``, with the command that measured it).
"""

from __future__ import annotations

import re

from manyquad.errors import ManyquadError
from manyquad.evaluation.goals import result_from_json
from manyquad.policy.task_table import task_rows, task_table_markdown
from manyquad.policy.tasks import TASKS


class DocsBlockError(ManyquadError, ValueError):
    """A generated block's markers are missing from a doc."""


def block_pattern(name: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- {re.escape(name)}:begin -->\n)(.*?)(<!-- {re.escape(name)}:end -->)", re.S)


def read_block(text: str, name: str) -> str | None:
    """The body of the block ``name`` in ``text``, or None if it has none."""
    match = block_pattern(name).search(text)
    return match.group(2) if match else None


def replace_block(text: str, name: str, body: str, source: str) -> str:
    """``text`` with the block ``name``'s body replaced; a DocsBlockError naming ``source`` if it has no block."""
    pattern = block_pattern(name)
    if not pattern.search(text):
        raise DocsBlockError(f"{source}: no <!-- {name}:begin --> ... <!-- {name}:end --> block")
    return pattern.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(3), text, count=1)


def tasks_block() -> str:
    return task_table_markdown(task_rows())


def goal_block(task_name: str) -> str:
    """The task's recorded goal table, under the command that measured it; a note if none was recorded."""
    task = TASKS[task_name]
    record = task.goal_record()
    if record is None:
        return f"(not measured yet: `manyquad goal {task.name} --record`)"
    table = result_from_json(record).markdown()
    return f"`{record['command']}` (on the {record['device'].upper()}):\n\n{table}"


def updated_readme(text: str) -> str:
    return replace_block(text, "tasks", tasks_block(), "README.md")


def updated_results(text: str) -> str:
    for name in TASKS:
        text = replace_block(text, f"goal:{name}", goal_block(name), "docs/results.md")
    return text
