"""``manyquad train`` and ``manyquad play``."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from manyquad.cli.args import (
    check_writable_file,
    checkpoint,
    device,
    env_factory,
    figure_file,
    play_command,
    positive_float,
    positive_int,
)
from manyquad.errors import UsageError, as_user_error
from manyquad.files import write_text
from manyquad.policy.config import TrainConfig, config_names, resolve_config_path

SMOKE_SECONDS = 300.0
"""How long ``train --auto`` trains on a machine without CUDA (a smoke run, unless ``--time-limit`` says otherwise)."""
NO_CUDA_MESSAGE = (
    "no CUDA device: a smoke run of the `cpu` task for {minutes:g} minutes on the CPU (not its whole run: that is"
    " `manyquad train --config cpu`, about 1 hour on 2 cores; the headline `forward` needs a GPU)"
)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``train`` and ``play`` on the ``manyquad`` command line."""
    _add_train(subparsers)
    _add_play(subparsers)
    _add_curves(subparsers)


def _add_train(subparsers: argparse._SubParsersAction) -> None:
    """``train``."""
    train = subparsers.add_parser("train", help="train a policy (PPO, rsl-rl) from a TOML config")
    source = train.add_mutually_exclusive_group(required=True)
    names = ", ".join(config_names()) or "none found"
    source.add_argument(
        "--config", help=f"a task ({names}), experiments/NAME (train/configs/experiments), or a config file"
    )
    source.add_argument(
        "--auto",
        action="store_true",
        help="the headline task `forward` on cuda:0 with CUDA, else a 5-minute smoke run of the `cpu` task on the CPU",
    )
    source.add_argument("--resume", type=Path, metavar="RUN_DIR", help="continue a run from its last checkpoint")
    train.add_argument("--device", type=device, help="override the config's device (cpu, cuda, cuda:N)")
    train.add_argument(
        "--max-iterations", type=positive_int, help="iterations of a new run, or iterations more on --resume"
    )
    train.add_argument(
        "--seed", type=int, help="override the config's [env].seed (resets and torch), e.g. to compare seeds"
    )
    train.add_argument("--run-dir", type=Path, help="run folder (default: runs/<config>-<timestamp>)")
    train.add_argument(
        "--env-factory", type=env_factory, help="env class as module.path:callable (default: manyquad.envs)"
    )
    train.add_argument("--verbose", action="store_true", help="also print rsl-rl's block per iteration")
    train.add_argument(
        "--time-limit",
        type=positive_float,
        metavar="SECONDS",
        help="stop, checkpointed, after this long (resume later)",
    )
    train.add_argument(
        "--check-sync", action="store_true", help="under torchrun: verify all ranks' parameters after each update"
    )
    train.add_argument(
        "--init-from",
        type=checkpoint,
        metavar="CHECKPOINT",
        help="a new run starts from this policy's weights (a run's model_<n>.pt, or a task's policy: the critic fresh)",
    )
    train.add_argument(
        "--critic-warmup",
        type=positive_int,
        metavar="N",
        help="with --init-from: the first N updates train the critic only (for a policy file without a critic)",
    )
    train.set_defaults(func=_train)


def _add_play(subparsers: argparse._SubParsersAction) -> None:
    """``play``."""
    play = subparsers.add_parser("play", help="run a trained policy deterministically and report per robot")
    play.add_argument(
        "--checkpoint", type=checkpoint, required=True, help="a task (its shipped policy) or a model_<n>.pt of a run"
    )
    play.add_argument("--robots", default=None, help="`all`, or names separated by commas (default: trained robots)")
    play.add_argument(
        "--seconds",
        type=positive_float,
        help="simulated time per robot [s] (default 20; with --command-file the file's length)",
    )
    play.add_argument(
        "--envs",
        type=positive_int,
        default=8,
        help="envs per robot, each from its own initial condition (means over them)",
    )
    commands = play.add_mutually_exclusive_group()
    commands.add_argument(
        "--command",
        dest="velocity_command",  # args.command names the subcommand (cli.main's error line)
        type=play_command,
        metavar="VX,VY,WZ|zero|random|goal",
        help="velocity command of a commanded policy: v_x [m/s], v_y [m/s], yaw rate [rad/s] in the heading frame;"
        " `zero`; `random` (the env draws as in training, seeded); `goal` (the tracking goal: random, then zero)",
    )
    commands.add_argument(
        "--command-file", type=Path, metavar="TOML", help="a timed sequence of commands ([[segment]] duration, vx...)"
    )
    play.add_argument("--seed", type=int, help="override the checkpoint's env seed (initial conditions, draws)")
    play.add_argument(
        "--phase-coupling",
        type=float,
        metavar="W",
        help="couple the CPG phases with weight W [rad/s] instead of the policy's ([env.cpg] phase_coupling)",
    )
    play.add_argument(
        "--coupling-gait", metavar="GAIT", help="the gait the coupling pulls towards (default: the policy's)"
    )
    play.add_argument(
        "--start-in-gait",
        action="store_true",
        help="start each episode's legs in the gait's phases ([env.reset] start_in_gait) even if the policy was"
        " trained without",
    )
    play.add_argument("--json", type=Path, help="also write the table as JSON to this file")
    play.add_argument(
        "--figure",
        type=figure_file,
        help="commanded vs measured velocity per robot (PNG; default with --json: next to it, <json stem>.png)",
    )
    play.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
    play.add_argument(
        "--env-factory", type=env_factory, help="env class as module.path:callable (default: manyquad.envs)"
    )
    play.set_defaults(func=_play)


def _add_curves(subparsers: argparse._SubParsersAction) -> None:
    """``curves``."""
    curves = subparsers.add_parser("curves", help="plot a run's per-robot training curves (velocity, falls, episodes)")
    curves.add_argument(
        "run_dir", type=Path, nargs="+", help="a run folder of `manyquad train` (several: compare them)"
    )
    curves.add_argument("-o", "--out", type=figure_file, required=True, help="output figure (PNG, PDF, SVG...)")
    curves.add_argument("--window", type=int, default=10, help="moving mean over this many iterations")
    curves.add_argument("--json", type=Path, help="also write the last smoothed value of each curve as JSON")
    curves.set_defaults(func=_curves)


def _train(args: argparse.Namespace) -> int:
    from manyquad.training.train import default_run_dir, train

    _check_train_flags(args)
    cfg, time_limit = _train_config(args)
    if cfg.env.device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise UsageError(f"{cfg.name} runs on {cfg.env.device}, but torch sees no CUDA device (--device cpu)")
    if int(os.getenv("WORLD_SIZE", "1")) > 1 and not (args.resume or args.run_dir):
        raise UsageError("under torchrun give --run-dir (every rank must name the same folder)")
    run_dir = args.resume or args.run_dir or default_run_dir(cfg)
    # ValueError: e.g. a robot mix that cannot be split over the ranks; an --init-from of other sizes
    with as_user_error(ValueError):
        runner = train(
            cfg,
            run_dir,
            resume=args.resume is not None,
            max_iterations=args.max_iterations,
            env_factory=args.env_factory,
            verbose=args.verbose,
            time_limit_s=time_limit,
            check_sync=args.check_sync,
            init_from=args.init_from,
            critic_warmup_iterations=args.critic_warmup or 0,
        )
    if runner.stop_request.requested:
        print(f"resume with: manyquad train --resume {run_dir}", flush=True)
    return runner.stop_request.exit_status


def _check_train_flags(args: argparse.Namespace) -> None:
    """The flags that do not go together, before anything is read."""
    if args.resume and args.seed is not None:
        raise UsageError("--seed is for new runs; a resumed run keeps its config's seed")
    if args.resume and args.run_dir:
        raise UsageError("--resume RUN_DIR is the run folder; --run-dir is for new runs")
    if args.resume and args.init_from:
        raise UsageError("--init-from starts a new run; a resumed run continues from its own checkpoint")
    if args.critic_warmup and not args.init_from:
        raise UsageError("--critic-warmup is for a run started with --init-from")
    if args.auto and args.device:
        raise UsageError("--auto picks the device itself; use --config with --device")


def _train_config(args: argparse.Namespace) -> tuple[TrainConfig, float | None]:
    """The run's config: the resumed run's, ``--auto``'s (the headline task on CUDA, else the ``cpu`` task for
    :data:`SMOKE_SECONDS`) or ``--config``'s, with ``--device`` and ``--seed`` laid over it; and its time limit."""
    from manyquad.policy.config import ConfigError, load_config
    from manyquad.policy.tasks import HEADLINE
    from manyquad.training.train import load_run_config

    device, time_limit = args.device, args.time_limit
    with as_user_error(ConfigError, FileNotFoundError):
        if args.resume:
            cfg = load_run_config(args.resume)
        elif args.auto:
            import torch

            if torch.cuda.is_available():
                cfg, device = load_config(resolve_config_path(HEADLINE)), "cuda:0"
            else:
                time_limit = time_limit or SMOKE_SECONDS
                print(NO_CUDA_MESSAGE.format(minutes=time_limit / 60), flush=True)
                cfg, device = load_config(resolve_config_path("cpu")), "cpu"
        else:
            cfg = load_config(resolve_config_path(args.config))
        if device:
            cfg = cfg.with_device(device)
        if args.seed is not None:
            cfg = cfg.with_seed(args.seed)
    return cfg, time_limit


def _play(args: argparse.Namespace) -> int:
    from manyquad.evaluation.play import PlayRequest, run_play

    robots = None
    if args.robots == "all":
        from manyquad.robots.usd_reader import library_robot_names

        robots = library_robot_names()
    elif args.robots:
        robots = [name.strip() for name in args.robots.split(",") if name.strip()]
    if not args.checkpoint.is_file():
        raise UsageError(f"no checkpoint {args.checkpoint}")
    for path, flag in ((args.json, "--json"), (args.figure, "--figure")):
        if path is not None:
            check_writable_file(path, flag)
    request = PlayRequest(
        checkpoint=args.checkpoint,
        robots=robots,
        seconds=args.seconds,
        envs_per_robot=args.envs,
        device=args.device,
        env_factory=args.env_factory,
        seed=args.seed,
        phase_coupling=args.phase_coupling,
        coupling_gait=args.coupling_gait,
        start_in_gait=args.start_in_gait,
        command=args.velocity_command,
        command_file=args.command_file,
        json=args.json,
        figure=args.figure,
    )
    run_play(request, out=print, progress=lambda line: print(line, file=sys.stderr, flush=True))
    return 0


def _curves(args: argparse.Namespace) -> int:
    from manyquad.training.curves import (
        COMPARED,
        compared_statistic,
        plot_comparison,
        plot_curves,
        read_curves,
        robot_spread,
        smooth,
    )

    if args.window < 1:
        raise UsageError(f"--window must be >= 1, got {args.window}")
    check_writable_file(args.out, "-o")
    if args.json is not None:
        check_writable_file(args.json, "--json")
    with as_user_error(FileNotFoundError, ValueError):
        names = [run_dir.resolve().name for run_dir in args.run_dir]
        labels = names if len(set(names)) == len(names) else [str(run_dir) for run_dir in args.run_dir]
        runs = {label: read_curves(run_dir) for label, run_dir in zip(labels, args.run_dir, strict=True)}
    if len(runs) > 1:
        if args.json:
            raise UsageError("--json is for one run")
        with as_user_error(ValueError):
            stat = compared_statistic(runs)
        path = plot_comparison(runs, args.out, window=args.window)
        shown = COMPARED[stat]
        print(f"{path}: {shown.title} of {len(runs)} runs (last {args.window} iterations)")
        for label, curves in runs.items():
            mean, extreme = robot_spread(curves, stat, args.window)
            sign = "+" if stat == "forward_velocity" else ""  # a velocity has a sign, an error does not
            summary = f"mean {mean[-1]:{sign}.2f} m/s, {shown.worst} {extreme[-1]:{sign}.2f} m/s"
            print(f"  {label}: {curves.samples[-1]:,} samples, {summary}")
        return 0
    curves = next(iter(runs.values()))
    path = plot_curves(curves, args.out, window=args.window)
    last = {
        name: {stat: float(smooth(v, args.window)[-1]) for stat, v in stats.items()}
        for name, stats in sorted(curves.robots.items())
    }
    print(f"{path}: {len(curves.samples)} iterations, {curves.samples[-1]:,} samples, {len(last)} robots")
    for name, stats in last.items():
        nan = float("nan")
        if "lin_vel_error" in stats:  # velocity commands: the forward velocity averages to about 0
            figures = f"err_v {stats['lin_vel_error']:.2f} m/s, err_yaw {stats.get('yaw_rate_error', nan):.2f} rad/s"
        else:
            figures = f"v_x {stats.get('forward_velocity', nan):+.2f} m/s"
        print(f"  {name:14s} {figures} (last {args.window} iterations)")
    if args.json:
        write_text(args.json, json.dumps({"samples": int(curves.samples[-1]), "robots": last}, indent=2) + "\n")
    return 0
