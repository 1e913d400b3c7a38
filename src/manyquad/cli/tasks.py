"""``manyquad tasks`` (the table of tasks and their shipped policies) and ``manyquad goal`` (measure a task's goal)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from manyquad.cli.args import check_writable_file, checkpoint, device
from manyquad.files import write_text


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    tasks = subparsers.add_parser("tasks", help="the tasks: robots, sizes, shipped policy, goal, how to retrain")
    tasks.add_argument("--markdown", action="store_true", help="print the table as Markdown (the README's)")
    tasks.add_argument(
        "--write-docs",
        action="store_true",
        help="rewrite the generated tables of README.md and docs/results.md from the tasks and their recorded goals",
    )
    tasks.set_defaults(func=_tasks)

    goal = subparsers.add_parser("goal", help="measure a task's goal on its shipped policy (or --checkpoint)")
    goal.add_argument("task", help="a task name (manyquad tasks)")
    goal.add_argument("--checkpoint", type=checkpoint, help="measure this policy instead of the task's shipped one")
    goal.add_argument("--device", type=device, default="cpu", help="cpu or cuda:N")
    goal.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    goal.add_argument("--json", type=Path, help="also write the result as JSON")
    goal.add_argument(
        "--record", action="store_true", help="write the result beside the shipped policy (policies/<task>.goal.json)"
    )
    goal.set_defaults(func=_goal)


def _tasks(args: argparse.Namespace) -> int:
    from manyquad.policy.task_table import task_rows, task_table_markdown, task_table_text

    if args.write_docs:
        return _write_docs()
    rows = task_rows()
    print(task_table_markdown(rows) if args.markdown else task_table_text(rows))
    return 0


def _goal(args: argparse.Namespace) -> int:
    from manyquad.errors import ManyquadError
    from manyquad.evaluation.goals import GOALS
    from manyquad.policy.tasks import get_task

    task = get_task(args.task)
    if args.record and args.checkpoint is not None:
        raise ManyquadError("goal: --record keeps the shipped policy's result; it takes no --checkpoint")
    policy = args.checkpoint or task.policy_path
    if not Path(policy).is_file():
        raise ManyquadError(f"goal: no policy file {policy}")
    if args.json is not None:
        check_writable_file(args.json, "--json")
    result = GOALS[task.goal](policy, args.device)
    command = f"manyquad goal {task.name}" + (f" --checkpoint {args.checkpoint}" if args.checkpoint else "")
    print(f"{task.name}: goal {task.goal} of {policy} on {args.device}")
    print(result.markdown() if args.markdown else result.text())
    record = {"task": task.name, "policy": str(policy), "command": command, "device": args.device, **result.as_json()}
    for path in [args.json] + ([task.goal_record_path] if args.record else []):
        if path is not None:
            write_text(path, json.dumps(record, indent=2) + "\n")
            print(f"wrote {path}")
    return 0


def _write_docs() -> int:
    from manyquad.evaluation.goal_docs import updated_readme, updated_results
    from manyquad.policy.tasks import shipped_file

    for relative, update in ((Path("README.md"), updated_readme), (Path("docs/results.md"), updated_results)):
        path = shipped_file(relative)
        old = path.read_text()
        new = update(old)
        if new != old:
            write_text(path, new)
        print(f"{path}: {'updated' if new != old else 'up to date'}")
    return 0
