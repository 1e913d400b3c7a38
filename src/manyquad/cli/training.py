"""``manyquad train`` and ``manyquad play``."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from manyquad.cli.args import check_writable_file, device, play_command, positive_float, positive_int
from manyquad.policy.config import config_names, resolve_config_path

NO_CUDA_MESSAGE = "no CUDA device: running the CPU smoke config `quick` (not a real training run)"


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``train`` and ``play`` on the ``manyquad`` command line."""
    train = subparsers.add_parser("train", help="train a policy (PPO, rsl-rl) from a TOML config")
    source = train.add_mutually_exclusive_group(required=True)
    names = ", ".join(config_names()) or "none found"
    source.add_argument("--config", help=f"config file, or a name in train/configs ({names})")
    source.add_argument("--auto", action="store_true", help="`paper` on cuda:0 with CUDA, else `quick` on cpu")
    source.add_argument("--resume", type=Path, metavar="RUN_DIR", help="continue a run from its last checkpoint")
    train.add_argument("--device", type=device, help="override the config's device (cpu, cuda, cuda:N)")
    train.add_argument(
        "--max-iterations", type=positive_int, help="iterations of a new run, or iterations more on --resume"
    )
    train.add_argument(
        "--seed", type=int, help="override the config's [env].seed (resets and torch), e.g. to compare seeds"
    )
    train.add_argument("--run-dir", type=Path, help="run folder (default: runs/<config>-<timestamp>)")
    train.add_argument("--env-factory", help="env class as module.path:callable (default: manyquad.envs)")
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
        type=Path,
        metavar="CHECKPOINT",
        help="a new run starts from this policy's weights (a run's model_<n>.pt, or policies/*.pt: the critic fresh)",
    )
    train.add_argument(
        "--critic-warmup",
        type=positive_int,
        metavar="N",
        help="with --init-from: the first N updates train the critic only (for a policy file without a critic)",
    )
    train.set_defaults(func=_train)

    play = subparsers.add_parser("play", help="run a trained policy deterministically and report per robot")
    play.add_argument("--checkpoint", type=Path, required=True, help="a model_<n>.pt of a run")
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
        " `zero`; `random` (the env draws as in training, seeded); `goal` (issue 15's goal: random, then zero)",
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
        type=Path,
        help="commanded vs measured velocity per robot (PNG; default with --json: next to it, <json stem>.png)",
    )
    play.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
    play.add_argument("--env-factory", help="env class as module.path:callable (default: manyquad.envs)")
    play.set_defaults(func=_play)

    curves = subparsers.add_parser("curves", help="plot a run's per-robot training curves (velocity, falls, episodes)")
    curves.add_argument(
        "run_dir", type=Path, nargs="+", help="a run folder of `manyquad train` (several: compare them)"
    )
    curves.add_argument("-o", "--out", type=Path, required=True, help="output PNG")
    curves.add_argument("--window", type=int, default=10, help="moving mean over this many iterations")
    curves.add_argument("--json", type=Path, help="also write the last smoothed value of each curve as JSON")
    curves.set_defaults(func=_curves)


def _train(args: argparse.Namespace) -> int:
    from manyquad.policy.config import ConfigError, load_config
    from manyquad.training.train import default_run_dir, load_run_config, train

    if args.resume and args.seed is not None:
        raise SystemExit("train: --seed is for new runs; a resumed run keeps its config's seed")
    if args.resume and args.run_dir:
        raise SystemExit("train: --resume RUN_DIR is the run folder; --run-dir is for new runs")
    if args.resume and args.init_from:
        raise SystemExit("train: --init-from starts a new run; a resumed run continues from its own checkpoint")
    if args.critic_warmup and not args.init_from:
        raise SystemExit("train: --critic-warmup is for a run started with --init-from")
    device = args.device
    try:
        if args.resume:
            cfg = load_run_config(args.resume)
        elif args.auto:
            import torch

            if args.device:
                raise SystemExit("train: --auto picks the device itself; use --config with --device")
            if torch.cuda.is_available():
                cfg, device = load_config(resolve_config_path("paper")), "cuda:0"
            else:
                print(NO_CUDA_MESSAGE, flush=True)
                cfg, device = load_config(resolve_config_path("quick")), "cpu"
        else:
            cfg = load_config(resolve_config_path(args.config))
        if device:
            cfg = cfg.with_device(device)
        if args.seed is not None:
            cfg = cfg.with_seed(args.seed)
    except (ConfigError, FileNotFoundError) as exc:
        raise SystemExit(f"train: {exc}") from None
    if cfg.env.device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise SystemExit(
                f"train: {cfg.name} runs on {cfg.env.device}, but torch sees no CUDA device (--device cpu)"
            )
    if int(os.getenv("WORLD_SIZE", "1")) > 1 and not (args.resume or args.run_dir):
        raise SystemExit("train: under torchrun give --run-dir (every rank must name the same folder)")
    run_dir = args.resume or args.run_dir or default_run_dir(cfg)
    try:
        train(
            cfg,
            run_dir,
            resume=args.resume is not None,
            max_iterations=args.max_iterations,
            env_factory=args.env_factory,
            verbose=args.verbose,
            time_limit_s=args.time_limit,
            check_sync=args.check_sync,
            init_from=args.init_from,
            critic_warmup_iterations=args.critic_warmup or 0,
        )
    except ValueError as exc:  # e.g. a robot mix that cannot be split over the ranks; an --init-from of other sizes
        raise SystemExit(f"train: {exc}") from None
    return 0


def _play(args: argparse.Namespace) -> int:
    from manyquad.evaluation.command_play import check_takes_commands

    robots = None
    if args.robots == "all":
        from manyquad.robots.usd_reader import library_robot_names

        robots = library_robot_names()
    elif args.robots:
        robots = [name.strip() for name in args.robots.split(",") if name.strip()]
    if not args.checkpoint.is_file():
        raise SystemExit(f"play: no checkpoint {args.checkpoint}")
    for path, flag in ((args.json, "--json"), (args.figure, "--figure")):
        if path is not None:
            check_writable_file(path, flag)
    segments = None
    if args.command_file is not None:  # the file's mistakes first: they are the caller's whatever the policy
        from manyquad.evaluation.commands import CommandError, load_command_file

        try:
            segments = load_command_file(args.command_file)
        except CommandError as exc:
            raise SystemExit(f"play: --command-file: {exc}") from None
    try:
        commanded = check_takes_commands(args.checkpoint, args.device)
    except ValueError as exc:  # a file that is not a manyquad checkpoint
        raise SystemExit(f"play: {exc}") from None
    if commanded or args.velocity_command is not None or args.command_file is not None:
        return _play_commands(args, robots, commanded, segments)
    if args.figure is not None:
        raise SystemExit(f"play: --figure plots commanded velocities; {args.checkpoint} takes no commands")
    return _play_plain(args, robots)


def _start_note(args: argparse.Namespace) -> str:
    return ", every episode started in the gait (--start-in-gait)" if args.start_in_gait else ""


def _play_plain(args: argparse.Namespace, robots: list[str] | None) -> int:
    from manyquad.training.play import format_table, play

    seconds = args.seconds or 20.0
    if args.coupling_gait is not None and args.phase_coupling is None:
        raise SystemExit("play: --coupling-gait needs --phase-coupling W (the coupling's weight)")
    try:
        rows = play(
            args.checkpoint,
            robots=robots,
            seconds=seconds,
            device=args.device,
            env_factory=args.env_factory,
            envs_per_robot=args.envs,
            seed=args.seed,
            phase_coupling=args.phase_coupling,
            coupling_gait=args.coupling_gait,
            start_in_gait=args.start_in_gait,
        )
    except ValueError as exc:  # an unknown robot, a bad coupling
        raise SystemExit(f"play: {exc}") from None
    envs = f", means over {args.envs} envs per robot" if args.envs > 1 else ""
    coupled = args.phase_coupling is not None
    gait = args.coupling_gait or "the trained gait"
    coupling = f", phases coupled: w = {args.phase_coupling} rad/s, {gait}" if coupled else ""
    coupling += _start_note(args)
    print(f"policy {args.checkpoint}, {seconds:g} s per robot, deterministic (actor mean){envs}{coupling}")
    print(format_table(rows))
    if args.json:
        report = {
            "checkpoint": str(args.checkpoint),
            "seconds": seconds,
            "envs_per_robot": args.envs,
            "device": args.device,
            "phase_coupling": args.phase_coupling,
            "coupling_gait": args.coupling_gait,
            "start_in_gait": args.start_in_gait,
            "robots": rows,
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
    return 0


def _play_commands(args: argparse.Namespace, robots: list[str] | None, commanded: bool, segments: list | None) -> int:
    from manyquad.evaluation.command_play import CommandPlan, play_commands
    from manyquad.evaluation.commands import CommandSegment, total_duration
    from manyquad.evaluation.tracking import GOAL, GOAL_COLUMNS, describe_fall, format_rows
    from manyquad.evaluation.tracking_figure import cpg_figure_path, plot_cpg, plot_tracking

    if args.phase_coupling is not None or args.coupling_gait is not None:
        raise SystemExit("play: --phase-coupling and --coupling-gait are for policies without velocity commands")
    if not commanded:
        flag = "--command" if args.velocity_command is not None else "--command-file"
        raise SystemExit(
            f"play: {flag}: {args.checkpoint} was trained without velocity commands ([env.commands] enabled ="
            " false): it cannot follow one (train a commanded policy, e.g. --config omni)"
        )
    seconds = args.seconds
    if segments is not None:
        plan = CommandPlan("file", segments, source=str(args.command_file))
        seconds = seconds or total_duration(segments)
    elif args.velocity_command is None or args.velocity_command == "random":
        plan = CommandPlan("random", source="random" if args.velocity_command else "none given")
        if args.velocity_command is None:
            print("no --command: the env draws commands as in training (as --command random)")
    elif args.velocity_command == "goal":
        plan = CommandPlan("goal", source="goal")
        seconds = seconds or GOAL.seconds
    else:
        mode, value = ("zero", (0.0, 0.0, 0.0)) if args.velocity_command == "zero" else ("fixed", args.velocity_command)
        plan = CommandPlan(mode, [CommandSegment(seconds or 20.0, value)], source=",".join(f"{x:g}" for x in value))
    seconds = seconds or 20.0
    try:
        result = play_commands(
            args.checkpoint,
            plan,
            robots=robots,
            seconds=seconds,
            device=args.device,
            env_factory=args.env_factory,
            envs_per_robot=args.envs,
            seed=args.seed,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
            start_in_gait=args.start_in_gait,
        )
    except ValueError as exc:  # an unknown robot
        raise SystemExit(f"play: {exc}") from None
    envs = f", means over {args.envs} envs per robot" if args.envs > 1 else ""
    print(
        f"policy {args.checkpoint}, {seconds:g} s per robot, deterministic (actor mean){envs}, seed {result.seed}"
        + _start_note(args)
    )
    print(plan.describe())
    if plan.mode == "goal":
        print(format_rows(result.rows, GOAL_COLUMNS))
        met = sum(row["meets_goal"] for row in result.rows)
        print(
            f"goal (err_v < {GOAL.tracking_error} m/s, err_wz < {GOAL.yaw_rate_error} rad/s, no falls, zero-command"
            f" |v| < {GOAL.zero_speed} m/s): {met} of {len(result.rows)} robots meet it"
        )
        met_windowed = sum(row["meets_goal_windowed"] for row in result.rows)
        print(
            f"over 0.5 s means (the 0.5s: columns, each stride's sway averaged out): {met_windowed} of"
            f" {len(result.rows)}; the goal's verdict is the per-step one above"
        )
        for row in result.rows:
            if row["misses"]:
                print(f"  {row['robot']}: " + "; ".join(row["misses"]))
    else:
        print(format_rows(result.rows))
    for row in result.rows:
        for event in row["fall_events"]:
            where = {"random": " under random commands", "zero": " under the zero command"}.get(event.get("run"), "")
            print(f"  {row['robot']}{where}: {describe_fall(event)}")
    figure = args.figure or (args.json.with_suffix(".png") if args.json else None)
    cpg_figure = None
    if figure is not None:
        title = f"{args.checkpoint.name}: {plan.title()}, seed {result.seed}"
        plot_tracking(result.run, figure, title=title)
        cpg_figure = plot_cpg(result.run, cpg_figure_path(figure), title=f"{title}: CPG commands")
        print(f"figures {figure}, {cpg_figure}")
    if args.json:
        report = {
            "checkpoint": str(args.checkpoint),
            "seconds": seconds,
            "envs_per_robot": args.envs,
            "device": args.device,
            "seed": result.seed,
            "start_in_gait": args.start_in_gait,
            "command": plan.as_json(),
            "figure": str(figure),
            "cpg_figure": str(cpg_figure),
            "robots": result.rows,
        }
        if plan.mode == "goal":
            report["goal"] = {
                **{k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(GOAL).items()},
                "robots_meeting_it": sum(row["meets_goal"] for row in result.rows),
                "robots_meeting_it_windowed": sum(row["meets_goal_windowed"] for row in result.rows),
            }
            report["zero_command"] = result.zero_rows
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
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
        raise SystemExit(f"curves: --window must be >= 1, got {args.window}")
    try:
        names = [run_dir.resolve().name for run_dir in args.run_dir]
        labels = names if len(set(names)) == len(names) else [str(run_dir) for run_dir in args.run_dir]
        runs = {label: read_curves(run_dir) for label, run_dir in zip(labels, args.run_dir, strict=True)}
    except (FileNotFoundError, ValueError) as exc:
        raise SystemExit(f"curves: {exc}") from None
    if len(runs) > 1:
        if args.json:
            raise SystemExit("curves: --json is for one run")
        try:
            stat = compared_statistic(runs)
        except ValueError as exc:
            raise SystemExit(f"curves: {exc}") from None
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
        args.json.write_text(json.dumps({"samples": int(curves.samples[-1]), "robots": last}, indent=2) + "\n")
    return 0
