"""The ``manyquad`` command line."""

from __future__ import annotations

import argparse
import sys

from manyquad.envs import commands as env_commands
from manyquad.evaluation import commands as evaluation_commands
from manyquad.robots import commands as robot_commands
from manyquad.training import commands as training_commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="manyquad", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    robot_commands.add_parser(sub)
    training_commands.add_parser(sub)
    env_commands.add_parser(sub)
    evaluation_commands.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # Warp's start-up banner would mix with the command's own output
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
