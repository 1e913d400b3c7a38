"""The ``manyquad`` command line: one module per group of commands (``robots``, ``training``, ``bench``,
``evaluation``), each a parser and thin handlers that import the work only when a command runs, and one error
boundary here (:func:`main`)."""

from __future__ import annotations

import argparse
import sys

from manyquad.cli import bench as env_commands
from manyquad.cli import evaluation as evaluation_commands
from manyquad.cli import robots as robot_commands
from manyquad.cli import tasks as task_commands
from manyquad.cli import training as training_commands
from manyquad.errors import ManyquadError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="manyquad", description=__doc__)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    task_commands.add_parser(sub)
    robot_commands.add_parser(sub)
    training_commands.add_parser(sub)
    env_commands.add_parser(sub)
    evaluation_commands.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command. Bad input (the project's own errors, and files that cannot be read or written) ends it
    with a one-line message naming the file, field or argument, and exit status 2; ``--debug`` raises instead."""
    args = build_parser().parse_args(argv)
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # Warp's start-up banner would mix with the command's own output
    try:
        return args.func(args)
    except (ManyquadError, OSError) as exc:
        if args.debug:
            raise
        print(f"manyquad {args.command}: {_message(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a second Ctrl-C in training, or one before it started: nothing half-written stays
        if args.debug:
            raise
        print(f"manyquad {args.command}: interrupted", file=sys.stderr)
        return 130


def _message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc)
