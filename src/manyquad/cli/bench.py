"""``manyquad bench``: the parser here, the work in :mod:`manyquad.training.bench` (imported only when run)."""

from __future__ import annotations

import argparse

from manyquad.cli.args import device, positive_int
from manyquad.errors import as_user_error


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    bench = subparsers.add_parser("bench", help="env steps/s: bare physics vs the full env step, and their ratio")
    bench.add_argument("--device", type=device, default="cpu", help="cpu or cuda:N")
    bench.add_argument("--envs", type=positive_int, default=16, help="number of envs, spread over the 16 robots")
    bench.add_argument("--steps", type=positive_int, default=100, help="control steps timed per figure")
    bench.add_argument("--json", action="store_true", help="print JSON")
    bench.add_argument(
        "--kernels", action="store_true", help="also time our control kernels per substep against one solver step"
    )
    bench.add_argument(
        "--train",
        action="store_true",
        help="also time full PPO iterations (paper networks) and split their time: physics, our layer, act, update",
    )
    bench.add_argument(
        "--config",
        help="bench this training config's env (its observation, CPG, contacts, terrain; name or file), its robots "
        "replaced by --envs over the 16; with --train also its PPO, networks, steps per env and TF32 (default: the "
        "default env, and the paper's PPO at 24 steps per env)",
    )
    bench.set_defaults(func=_bench)


def _bench(args: argparse.Namespace) -> int:
    if args.config is not None:
        from manyquad.policy.config import ConfigError, load_config, resolve_config_path

        with as_user_error(ConfigError, FileNotFoundError):  # before any timing
            load_config(resolve_config_path(args.config))
    from manyquad.training.bench import bench_command

    return bench_command(args)
