"""``manyquad eval``, ``record``, ``compare``, ``experiment`` and ``export``: the parsers here, the work in the
modules they name (imported only when a command runs)."""

from __future__ import annotations

import argparse
from pathlib import Path

from manyquad.cli.args import (
    check_writable_dir,
    check_writable_file,
    checkpoint,
    device,
    figure_file,
    grid_count,
    load_list,
    non_negative_float,
    perturbation,
    positive_float,
    positive_int,
    roughness_list,
    velocity_command,
)
from manyquad.errors import ManyquadError, UsageError, as_user_error
from manyquad.files import write_text

HELDOUT_COLUMNS = (("trained", "trained", "{}"),)
HELDOUT_BASELINE_COLUMNS = (
    ("baseline_forward_velocity", "v baseline [m/s]", "{:.2f}"),
    ("velocity_ratio", "v / baseline", "{:.0%}"),
    ("baseline_falls", "falls baseline", "{}"),
)
PAYLOAD_COLUMNS = (("load_kg", "load [kg]", "{:.1f}"), ("load_fraction", "load/mass", "{:.0%}"))
TERRAIN_COLUMNS = (("ground", "ground", "{}"),)
OPEN_LOOP_COLUMNS = (
    ("cells", "cells", "{}"),
    ("forward_cells", "cells forward", "{}"),
    ("best_forward_velocity", "best v_x [m/s]", "{:.2f}"),
    ("best_amplitude_mu", "at mu", "{:.2f}"),
    ("best_frequency_hz", "at f [Hz]", "{:.2f}"),
    ("best_falls", "its falls", "{}"),
    ("falls", "falls (all cells)", "{}"),
)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the evaluation commands on the ``manyquad`` command line."""
    _add_eval(subparsers)
    _add_record(subparsers)
    _add_compare(subparsers)
    _add_experiments(subparsers)
    _add_export(subparsers)
    _add_sim2sim(subparsers)


def _add_eval(subparsers: argparse._SubParsersAction) -> None:
    """``eval``."""
    ev = subparsers.add_parser("eval", help="evaluate a policy per robot: Markdown/JSON reports and PNG figures")
    _checkpoint(ev)
    ev.add_argument("--robots", default=None, help="`all`, or names separated by commas (default: trained robots)")
    ev.add_argument("--seconds", type=positive_float, default=20.0, help="simulated time per robot [s]")
    ev.add_argument(
        "--warmup", type=non_negative_float, default=0.0, help="leave the first seconds out of the statistics [s]"
    )
    ev.add_argument("--out", type=Path, default=Path("eval"), help="folder for the reports and figures")
    _envs(ev)
    ev.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
    ev.set_defaults(func=_eval)


def _add_record(subparsers: argparse._SubParsersAction) -> None:
    """``record``."""
    rec = subparsers.add_parser(
        "record", help="a policy rollout as a USD animation (-o), an MP4 video (--mp4) and/or a PNG still (--still)"
    )
    _checkpoint(rec)
    rec.add_argument("--robot", help="robot name or .usda file (the USD animation takes one robot)")
    rec.add_argument("--robots", help="for --mp4/--still: `all`, or robots separated by commas (a grid)")
    rec.add_argument("--seconds", type=positive_float, default=10.0, help="simulated time [s]")
    rec.add_argument("-o", "--out", type=Path, help="output .usda file (time-sampled USD animation)")
    rec.add_argument("--mp4", type=Path, help="output .mp4 (H.264, rendered off-screen by MuJoCo from our env)")
    rec.add_argument("--still", type=Path, help="output .png: one frame at --still-at seconds")
    rec.add_argument("--still-at", type=non_negative_float, default=3.0, help="time of the still [s]")
    rec.add_argument("--fps", type=positive_int, help="frames per second (USD: divides 100, default 50; MP4: 30)")
    rec.add_argument("--width", type=positive_int, default=640, help="MP4/still frame width [px] (a grid shares it)")
    rec.add_argument("--height", type=positive_int, default=480, help="MP4/still frame height [px]")
    rec.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
    rec.set_defaults(func=_record)


def _add_compare(subparsers: argparse._SubParsersAction) -> None:
    """``compare``."""
    cmp = subparsers.add_parser(
        "compare", help="two `manyquad eval` reports side by side: velocity, falls, CPG spreads, the smooth goal"
    )
    cmp.add_argument("before", type=Path, help="the first evaluation: its report.json or the folder holding it")
    cmp.add_argument("after", type=Path, help="the second evaluation, the same way")
    cmp.add_argument("-o", "--out", type=Path, default=None, help="also write the comparison to this Markdown file")
    cmp.set_defaults(func=_compare)


def _add_experiments(subparsers: argparse._SubParsersAction) -> None:
    """``experiment`` and its subcommands."""
    ex = subparsers.add_parser("experiment", help="the paper's experiments: heldout, payload, terrain, zero-shot")
    which = ex.add_subparsers(dest="experiment", required=True)
    held = which.add_parser("heldout", help="the trained robots and the held-out hyq, dog3, b1")
    held.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="a policy trained on every robot (e.g. policies/forward_fast.pt): its figures on the same robots, and"
        " the velocity ratio",
    )
    zero = which.add_parser("zero-shot", help="robots the policy was not trained on (USD files or names), as heldout")
    zero.add_argument("--robots", required=True, help="robot .usda files and/or library names, separated by commas")
    payload = which.add_parser("payload", help="velocity and falls of one robot carrying loads on its base")
    payload.add_argument("--robot", default="a1", help="robot name")
    payload.add_argument("--loads", type=load_list, default="0,5,10,15", help="loads [kg], separated by commas")
    terrain = which.add_parser("terrain", help="flat ground vs random heightfields")
    terrain.add_argument(
        "--roughness", type=roughness_list, default="0.02", help="peak-to-peak bump heights [m], separated by commas"
    )
    terrain.add_argument("--robots", default=None, help="`all`, or names separated by commas (default: trained)")
    terrain.add_argument("--seed", type=int, default=0, help="seed of the heightfield")
    for p in (held, zero, terrain, payload):
        _envs(p)
        _checkpoint(p)
        p.add_argument("--seconds", type=positive_float, default=20.0, help="simulated time per robot [s]")
        p.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
        p.add_argument("--json", type=Path, help="also write the rows as JSON to this file")
    for p in (payload, terrain):
        p.add_argument(
            "--figure", type=figure_file, help="also plot velocity and falls against the load/roughness (PNG, PDF...)"
        )
    open_loop = which.add_parser(
        "open-loop",
        help="no policy: each robot under a grid of constant CPG commands (amplitude x frequency), from rest",
    )
    open_loop.add_argument("--config", required=True, help="training config (file, or a name in train/configs)")
    open_loop.add_argument("--robots", default=None, help="`all`, or names separated by commas (default: config's)")
    open_loop.add_argument(
        "--levels", type=grid_count, default=5, help="how many evenly spaced raw action values span [-1, 1] per axis"
    )
    open_loop.add_argument("--envs", type=positive_int, default=2, help="envs per grid cell (means)")
    open_loop.add_argument("--seconds", type=positive_float, default=5.0, help="simulated time [s]")
    open_loop.add_argument("--warmup", type=non_negative_float, default=1.0, help="seconds not averaged [s]")
    open_loop.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
    open_loop.add_argument("--json", type=Path, help="also write every cell's row as JSON to this file")
    open_loop.add_argument("--figure", type=figure_file, help="also draw a heat map of v_x per robot (PNG...)")
    open_loop.set_defaults(func=_open_loop)
    robust = which.add_parser(
        "robustness", help="each robot under one perturbation at a time (pushes, friction, payload, latency, ...)"
    )
    _checkpoint(robust)
    robust.add_argument("--baseline", type=checkpoint, help="another policy (a task or a file) under the same sweeps")
    robust.add_argument(
        "--sweeps",
        default=None,
        help=(
            "push, push_direction, friction, payload, latency, motor_strength, observation_noise (separated by"
            " commas; default: all)"
        ),
    )
    robust.add_argument("--robots", default=None, help="`all`, or names separated by commas (default: trained)")
    robust.add_argument("--envs", type=positive_int, default=4, help="envs per robot and level")
    robust.add_argument("--seconds", type=positive_float, default=10.0, help="simulated time per level [s]")
    robust.add_argument(
        "--command",
        dest="velocity_command",
        type=velocity_command,
        default=(1.0, 0.0, 0.0),
        help="VX,VY,WZ held by a policy that takes commands (default 1,0,0)",
    )
    robust.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
    robust.add_argument(
        "--jobs", type=positive_int, default=1, help="processes, each running one policy's sweep (CPU: one per core)"
    )
    robust.add_argument("--json", type=Path, help="also write every robot's row as JSON to this file")
    robust.add_argument("--figures", type=Path, help="also draw one figure per sweep into this folder (PNG)")
    robust.set_defaults(func=_robustness)
    held.set_defaults(func=_heldout)
    zero.set_defaults(func=_zero_shot)
    payload.set_defaults(func=_payload)
    terrain.set_defaults(func=_terrain)


def _add_export(subparsers: argparse._SubParsersAction) -> None:
    """``export``."""
    export = subparsers.add_parser(
        "export",
        help="export the policy as ONNX (normalizer + actor mean) or as a small .pt for policies/ (-o), and/or the"
        " robots as standalone MuJoCo MJCF files (--mjcf)",
    )
    export.add_argument(
        "--checkpoint", type=checkpoint, help="a task (its shipped policy) or a model_<n>.pt of a run (needed by -o)"
    )
    export.add_argument("-o", "--out", type=Path, help="output .onnx, or .pt (actor + infos only)")
    export.add_argument(
        "--mjcf",
        type=Path,
        metavar="OUT_DIR",
        help="write each robot of --robots as OUT_DIR/<robot>.xml: the env's Newton model and solver options,"
        " written by MuJoCo (no actuators: apply joint torques through qfrc_applied); needs no checkpoint",
    )
    export.add_argument("--robots", default="all", help="for --mjcf: `all`, or names separated by commas")
    export.set_defaults(func=_export)


def _add_sim2sim(subparsers: argparse._SubParsersAction) -> None:
    """``sim2sim``."""
    s2s = subparsers.add_parser(
        "sim2sim",
        help="the exported ONNX policy in native MuJoCo (CPU) against our env: velocity, falls, tilt (and velocity"
        " tracking under --command)",
    )
    s2s.add_argument(
        "--checkpoint",
        type=checkpoint,
        help="the policy's model_<n>.pt: runs our env too (and gives the ONNX if no --onnx)",
    )
    s2s.add_argument(
        "--onnx", type=Path, help="the exported policy (default: exported from --checkpoint; else give that one's)"
    )
    s2s.add_argument("--robots", default="all", help="`all`, or names separated by commas")
    s2s.add_argument("--seconds", type=positive_float, default=20.0, help="simulated time per robot [s]")
    s2s.add_argument(
        "--mjcf-dir", type=Path, help="folder of <robot>.xml from `manyquad export --mjcf` (default: exported now)"
    )
    s2s.add_argument(
        "--command",
        dest="velocity_command",  # args.command names the subcommand (cli.main's error line)
        type=velocity_command,
        metavar="VX,VY,WZ",
        help="velocity command both sides hold, v_x [m/s], v_y [m/s], yaw rate [rad/s] in the heading frame: required"
        " by a commanded policy (e.g. policies/velocity.pt), which is then also scored on tracking",
    )
    s2s.add_argument(
        "--perturb",
        action="append",
        type=perturbation,
        metavar="NAME=VALUE",
        help="a term of [env.perturbations] both sides apply, the others off (repeatable): a number is a"
        " fixed value, e.g. friction=0.6, base_mass_fraction=0.2, action_latency_steps=1, motor_strength=0.8,"
        " push_velocity=1, push_interval_s=[2,3], observation_noise.root_lin_vel_b=0.1",
    )
    s2s.add_argument("--json", type=Path, help="also write the rows as JSON to this file")
    s2s.set_defaults(func=_sim2sim)


def _envs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--envs", type=positive_int, default=8, help="envs per robot, each from its own initial state (means)"
    )


def _checkpoint(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--checkpoint", type=checkpoint, required=True, help="a task (its shipped policy) or a model_<n>.pt of a run"
    )


def _check(args: argparse.Namespace) -> None:
    """Checks that need no simulation, before any: the checkpoint exists, the outputs can be written."""
    if not args.checkpoint.is_file():
        raise UsageError(f"no checkpoint {args.checkpoint}")
    out = getattr(args, "out", None)
    if args.command == "eval":
        check_writable_dir(args.out, "--out")
        if args.warmup >= args.seconds:
            raise UsageError(f"--warmup ({args.warmup:g} s) must be shorter than --seconds ({args.seconds:g} s)")
    elif out is not None:
        check_writable_file(out, "-o")
    if getattr(args, "json", None) is not None:
        check_writable_file(args.json, "--json")
    if getattr(args, "figure", None) is not None:
        check_writable_file(args.figure, "--figure")


def _robots(args: argparse.Namespace) -> list[str] | None:
    from manyquad.evaluation.policy_env import resolve_robots

    return None if args.robots is None else resolve_robots(args.robots, [])


def _eval(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.evaluate import evaluate_checkpoint
    from manyquad.evaluation.report import EVAL_COLUMNS, text_table
    from manyquad.evaluation.smooth_goal import smooth_goal_summary

    with as_user_error(ValueError):
        result, paths = evaluate_checkpoint(
            args.checkpoint, _robots(args), seconds=args.seconds, warmup_s=args.warmup, out_dir=args.out,
            device=args.device, envs_per_robot=args.envs,
        )  # fmt: skip
    print(f"policy {args.checkpoint}, {args.seconds:g} s per robot, {args.envs} envs each, deterministic (actor mean)")
    print(text_table(result.rows, EVAL_COLUMNS))
    print(smooth_goal_summary(result.rows))
    print(f"wrote {len(paths)} files to {args.out}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from manyquad.evaluation.compare import compare_reports

    if args.out is not None:
        check_writable_file(args.out, "--out")
    markdown = compare_reports(args.before, args.after)
    print(markdown, end="")
    if args.out is not None:
        write_text(args.out, markdown)
        print(f"wrote {args.out}")
    return 0


def _record(args: argparse.Namespace) -> int:
    if args.out is None and args.mp4 is None and args.still is None:
        raise ManyquadError("give -o OUT.usda, --mp4 OUT.mp4 and/or --still OUT.png")
    if args.out is not None and args.robot is None:
        raise ManyquadError("-o (the USD animation) needs --robot")
    robots = args.robots or args.robot
    if (args.mp4 is not None or args.still is not None) and robots is None:
        raise ManyquadError("--mp4/--still need --robots (or --robot)")
    _check(args)
    for path, flag, suffix in ((args.mp4, "--mp4", ".mp4"), (args.still, "--still", ".png")):
        if path is not None:
            if path.suffix.lower() != suffix:
                raise ManyquadError(f"{flag} {path}: must end in {suffix}")
            check_writable_file(path, flag)
    if args.out is not None:
        from manyquad.evaluation.usd_recording import check_usd_fps, record_checkpoint
        from manyquad.policy.policy_file import load_policy_checkpoint

        with as_user_error(ValueError):
            check_usd_fps(args.fps or 50, load_policy_checkpoint(args.checkpoint, "cpu")[1].env.control_dt)
            info = record_checkpoint(args.checkpoint, args.robot, args.out, args.seconds, args.fps or 50, args.device)
        print(f"wrote {info.path}: {args.robot}, {info.seconds:g} s, {info.frames} frames at {info.fps} fps")
    if args.mp4 is not None or args.still is not None:
        _record_video(args, robots)
    return 0


def _record_video(args: argparse.Namespace, robots: str) -> None:
    from manyquad.evaluation.video import check_rendering, record_mp4, write_still

    check_rendering()
    size = {"width": args.width, "height": args.height, "device": args.device}
    with as_user_error(ValueError):  # an unknown robot
        if args.mp4 is not None:
            video = record_mp4(args.checkpoint, robots, args.mp4, seconds=args.seconds, fps=args.fps or 30, **size)
            print(
                f"wrote {video.path}: {', '.join(video.robots)}, {video.seconds:g} s, {video.frames} frames at"
                f" {video.fps} fps, {video.width}x{video.height}"
            )
        if args.still is not None:
            path = write_still(args.checkpoint, robots, args.still, at_seconds=args.still_at, **size)
            print(f"wrote {path}: {robots} at {args.still_at:g} s")


def _print_rows(
    args: argparse.Namespace, title: str, rows: list, extra: tuple, figure: tuple[str, str] | None = None
) -> int:
    """The table; with ``--json`` its rows; with ``--figure`` and ``figure = (row key, axis label)`` its plot."""
    import json

    from manyquad.evaluation.report import TABLE_COLUMNS, text_table

    print(title)
    print(text_table(rows, (*extra, *TABLE_COLUMNS)))
    if args.json:
        report = {"checkpoint": str(args.checkpoint), "seconds": args.seconds, "device": args.device, "rows": rows}
        write_text(args.json, json.dumps(report, indent=2, allow_nan=False) + "\n")
    if figure is not None and getattr(args, "figure", None) is not None:
        from manyquad.evaluation.experiment_figures import condition_figure

        path = condition_figure(rows, figure[0], figure[1], args.figure, title.split(":")[0])
        print(f"wrote {path}")
    return 0


def _open_loop(args: argparse.Namespace) -> int:
    import json
    import sys

    from manyquad.evaluation.open_loop import open_loop_grid, summary_rows
    from manyquad.evaluation.report import text_table
    from manyquad.policy.config import load_config, resolve_config_path

    for out, what in ((args.json, "--json"), (args.figure, "--figure")):
        if out is not None:
            check_writable_file(out, what)
    with as_user_error(ValueError):
        cfg = load_config(resolve_config_path(args.config))
        robots = _robots(args) or list(cfg.env.robots)
        rows = open_loop_grid(
            cfg.env, robots, levels=args.levels, envs_per_cell=args.envs, seconds=args.seconds,
            warmup_s=args.warmup, device=args.device, progress=lambda line: print(line, file=sys.stderr, flush=True),
        )  # fmt: skip
    print(
        f"constant CPG commands, no policy: config {args.config}, {args.levels}x{args.levels} cells x {args.envs}"
        f" envs, {args.seconds:g} s from rest (v_x after {args.warmup:g} s); a cell walks forward at >= 0.1 m/s"
        " without a fall"
    )
    print(text_table(summary_rows(rows), OPEN_LOOP_COLUMNS))
    if args.json:
        report = {"config": args.config, "seconds": args.seconds, "warmup_s": args.warmup, "rows": rows}
        write_text(args.json, json.dumps(report, indent=2, allow_nan=False) + "\n")
    if args.figure:
        from manyquad.evaluation.experiment_figures import open_loop_figure

        title = f"constant CPG commands from rest, no policy ({args.config}): v_x after {args.warmup:g} s"
        print(f"wrote {open_loop_figure(rows, args.figure, title)}")
    return 0


ROBUSTNESS_COLUMNS = (
    ("level", "level", "{:g}"),
    ("min_survival", "min survival", "{:.0%}"),
    ("worst_robot", "worst robot", "{}"),
    ("mean_survival", "mean survival", "{:.0%}"),
    ("falls", "falls", "{}"),
    ("falls_per_push", "falls/push", "{:.3f}"),
    ("mean_velocity", "mean v_x [m/s]", "{:.2f}"),
    ("max_error_ratio", "max err/nominal", "{:.2f}"),
)


def _robustness(args: argparse.Namespace) -> int:
    import json
    import sys

    from manyquad.evaluation.report import text_table
    from manyquad.evaluation.robustness import (
        SWEEPS,
        check_sweeps,
        robustness_figure,
        robustness_report,
        sweep_summary,
    )

    _check(args)
    if args.baseline is not None and not args.baseline.is_file():
        raise UsageError(f"--baseline {args.baseline}: no such file")
    names = list(SWEEPS) if args.sweeps is None else [name.strip() for name in args.sweeps.split(",") if name.strip()]
    try:
        check_sweeps(names)
    except ValueError as exc:
        raise UsageError(f"--sweeps {args.sweeps}: {exc}") from None
    if args.figures is not None:
        check_writable_dir(args.figures, "--figures")
    with as_user_error(ValueError):  # an unknown robot
        rows = robustness_report(
            args.checkpoint, args.baseline, sweeps=names, robots=_robots(args), seconds=args.seconds,
            envs_per_robot=args.envs, command=args.velocity_command, device=args.device, jobs=args.jobs,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
        )  # fmt: skip
    command = ",".join(f"{x:g}" for x in args.velocity_command)
    for policy, path in (("policy", args.checkpoint), ("baseline", args.baseline)):
        mine = [row for row in rows if row["policy"] == policy]
        if not mine:
            continue
        print(f"robustness of {policy} {path}: {args.envs} envs per robot and level, {args.seconds:g} s each,"
              f" command {command} where the policy takes one")  # fmt: skip
        for sweep in names:
            print(f"{sweep}:")
            print(
                text_table(sweep_summary([row for row in mine if row["sweep"] == sweep]), ROBUSTNESS_COLUMNS, "sweep")
            )
    if args.json:
        report = {"checkpoint": str(args.checkpoint), "baseline": args.baseline and str(args.baseline), "rows": rows}
        write_text(args.json, json.dumps(report, indent=2, allow_nan=False) + "\n")
    if args.figures is not None:
        for sweep in names:
            title = f"{sweep}: {args.checkpoint}" + (f" (dashed: {args.baseline})" if args.baseline else "")
            print(f"wrote {robustness_figure(rows, sweep, args.figures / f'robustness_{sweep}.png', title)}")
    return 0


def _heldout(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.experiments import heldout

    rows = heldout(
        args.checkpoint, seconds=args.seconds, device=args.device, envs_per_robot=args.envs, baseline=args.baseline
    )
    title = f"held-out robots: policy {args.checkpoint}, {args.seconds:g} s per robot"
    if args.baseline is None:
        return _print_rows(args, title, rows, HELDOUT_COLUMNS)
    title += f"; baseline (every robot trained) {args.baseline}"
    return _print_rows(args, title, rows, HELDOUT_COLUMNS + HELDOUT_BASELINE_COLUMNS)


def _payload(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.experiments import check_payload_loads, payload
    from manyquad.robots.usd_reader import check_robot_ref

    try:
        check_robot_ref(args.robot)
    except ValueError as exc:
        raise UsageError(f"--robot: {exc}") from None
    try:  # before the rollout
        check_payload_loads(args.robot, args.loads)
    except ValueError as exc:
        raise UsageError(f"--loads {','.join(f'{x:g}' for x in args.loads)}: {exc}") from None
    with as_user_error(ValueError):
        rows = payload(
            args.checkpoint, robot=args.robot, loads=args.loads, seconds=args.seconds, device=args.device,
            envs_per_load=args.envs,
        )  # fmt: skip
    title = f"payload on {args.robot}'s base: policy {args.checkpoint}, {args.seconds:g} s per load (CoT: mass + load)"
    return _print_rows(args, title, rows, PAYLOAD_COLUMNS, ("load_kg", "load on the base [kg]"))


def _terrain(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.experiments import terrain

    rows = terrain(
        args.checkpoint, _robots(args), roughness=args.roughness, seconds=args.seconds, device=args.device,
        seed=args.seed, envs_per_robot=args.envs,
    )  # fmt: skip
    levels = ", ".join(f"{r * 100:g}" for r in sorted(set(args.roughness)) if r > 0.0) or "none"
    title = (
        f"flat vs uneven ground (heightfields, {levels} cm peak to peak): policy {args.checkpoint},"
        f" {args.seconds:g} s per robot; duty on rough ground against the field's height"
    )
    return _print_rows(args, title, rows, TERRAIN_COLUMNS, ("roughness_m", "roughness, peak to peak [m]"))


def _zero_shot(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.experiments import zero_shot

    with as_user_error(ValueError):
        rows = zero_shot(
            args.checkpoint, _robots(args) or [], seconds=args.seconds, device=args.device, envs_per_robot=args.envs
        )
    title = f"zero-shot robots: policy {args.checkpoint}, {args.seconds:g} s per robot"
    return _print_rows(args, title, rows, HELDOUT_COLUMNS)


def _robot_refs(spec: str) -> list[str]:
    """``--robots``: ``all`` (the library), or library names and robot ``.usda`` files, separated by commas."""
    from manyquad.evaluation.policy_env import resolve_robots
    from manyquad.robots.usd_reader import check_robot_ref

    try:
        names = resolve_robots(spec, [])
        for name in names:
            check_robot_ref(name)
    except ValueError as exc:
        raise ManyquadError(f"--robots: {exc}") from None
    return names


def _export(args: argparse.Namespace) -> int:
    """The policy (``-o``, from ``--checkpoint``) and the robots' MJCF (``--mjcf``): either or both."""
    if args.out is None and args.mjcf is None:
        raise ManyquadError("give -o (with --checkpoint) for the policy, --mjcf OUT_DIR for the robots, or both")
    if args.out is not None:
        if args.checkpoint is None:
            raise ManyquadError("-o needs --checkpoint")
        _check(args)
        if args.out.suffix not in (".onnx", ".pt"):
            raise UsageError(f"-o must end in .onnx or .pt, got {args.out}")
    robots = []
    if args.mjcf is not None:
        check_writable_dir(args.mjcf, "--mjcf")
        robots = _robot_refs(args.robots)
    if args.out is not None:
        _export_policy(args.checkpoint, args.out)
    if robots:
        from manyquad.robots.usd_reader import robot_stem
        from manyquad.sim.mjcf_export import export_mjcf

        for name in robots:
            path = export_mjcf(name, args.mjcf / f"{robot_stem(name)}.xml")
            print(f"wrote {path}: MuJoCo MJCF of {name} on the ground plane (no actuators: torques via qfrc_applied)")
    return 0


def _export_policy(checkpoint: Path, out: Path) -> None:
    from manyquad.policy.export import export_onnx, export_policy

    if out.suffix == ".pt":
        path = export_policy(checkpoint, out)
        print(f"wrote {path}: the actor with its normalizer and the run's infos ({path.stat().st_size:,} bytes)")
        return
    path, obs_size, actions = export_onnx(checkpoint, out)
    print(f"wrote {path}: input `obs` (batch, {obs_size}), output `actions` (batch, {actions}), normalizer included")


SIM2SIM_COLUMNS = (
    ("env.forward_velocity", "v_x ours", "{:.3f}"),
    ("native.forward_velocity", "v_x MuJoCo", "{:.3f}"),
    ("velocity_ratio", "MuJoCo/ours", "{:.3f}"),
    ("env.heading_velocity", "v_head ours", "{:.3f}"),
    ("native.heading_velocity", "v_head MuJoCo", "{:.3f}"),
    ("env.falls", "falls ours", "{:d}"),
    ("native.falls", "falls MuJoCo", "{:d}"),
    ("env.tilt_deg", "tilt ours", "{:.2f}"),
    ("native.tilt_deg", "tilt MuJoCo", "{:.2f}"),
    ("env.heading_change_deg", "turned ours", "{:.1f}"),
    ("native.heading_change_deg", "turned MuJoCo", "{:.1f}"),
    ("env.cpg_frequency_hz", "f ours", "{:.2f}"),
    ("native.cpg_frequency_hz", "f MuJoCo", "{:.2f}"),
)
"""The sim2sim table, per side: world-x velocity and its ratio, velocity along the heading [m/s], falls, tilt
[deg], heading change [deg], CPG frequency [Hz]."""
SIM2SIM_TRACKING_COLUMNS = tuple(
    (f"{side}.{key}", f"{title} {name}", fmt)
    for key, title, fmt in (
        ("forward_velocity_h", "v_x,h", "{:.3f}"),
        ("lateral_velocity_h", "v_y,h", "{:.3f}"),
        ("yaw_rate", "wz", "{:.3f}"),
        ("tracking_error", "err_v", "{:.3f}"),
        ("yaw_rate_error", "err_wz", "{:.3f}"),
    )
    for side, name in (("env", "ours"), ("native", "MuJoCo"))
)
"""The sim2sim tracking table under a command, per side: heading-frame v_x, v_y [m/s], yaw rate [rad/s], their
errors ``tracking_error`` [m/s] and ``yaw_rate_error`` [rad/s] (``evaluation.tracking``)."""


def _sim2sim(args: argparse.Namespace) -> int:
    import json

    from manyquad.evaluation.report import text_table
    from manyquad.evaluation.sim2sim import SUMMARY_KEYS, TRACKING_KEYS, check_command, check_onnx_policy, sim2sim

    if args.onnx is None and args.checkpoint is None:
        raise ManyquadError("give --onnx (native MuJoCo only) or --checkpoint (our env too), or both")
    if args.checkpoint is not None and not args.checkpoint.is_file():
        raise ManyquadError(f"--checkpoint {args.checkpoint}: no such file")
    if args.onnx is not None:
        check_command(args.onnx, check_onnx_policy(args.onnx), args.velocity_command)
    if args.json is not None:
        check_writable_file(args.json, "--json")
    robots = _robot_refs(args.robots)
    if args.mjcf_dir is not None:
        from manyquad.robots.usd_reader import robot_stem

        for name in robots:
            if not (args.mjcf_dir / f"{robot_stem(name)}.xml").is_file():
                raise ManyquadError(
                    f"--mjcf-dir {args.mjcf_dir}: no {robot_stem(name)}.xml (`manyquad export --mjcf` writes it)"
                )
    rows = sim2sim(
        robots, onnx=args.onnx, checkpoint=args.checkpoint, seconds=args.seconds, mjcf_dir=args.mjcf_dir,
        command=args.velocity_command, perturb=args.perturb or (),
        progress=lambda line: print(line, flush=True),
    )  # fmt: skip
    policy = args.onnx or args.checkpoint
    print(f"sim2sim: policy {policy}, {args.seconds:g} s per robot; native MuJoCo {_mujoco_version()} vs our env")
    if args.perturb:
        terms = ", ".join(f"{name}={value}" for term in args.perturb for name, value in term.items())
        print(f"perturbed on both sides: {terms}")
    table_rows = [{**row, "env": row["env"] or dict.fromkeys(SUMMARY_KEYS + TRACKING_KEYS)} for row in rows]
    print(text_table(table_rows, SIM2SIM_COLUMNS))
    if args.velocity_command is not None:
        print(f"velocity tracking under the command ({', '.join(f'{x:g}' for x in args.velocity_command)}):")
        print(text_table(table_rows, SIM2SIM_TRACKING_COLUMNS))
    if args.json is not None:
        report = {
            "onnx": None if args.onnx is None else str(args.onnx),
            "checkpoint": None if args.checkpoint is None else str(args.checkpoint),
            "seconds": args.seconds,
            "command": None if args.velocity_command is None else list(args.velocity_command),
            "mjcf_dir": None if args.mjcf_dir is None else str(args.mjcf_dir),
            "perturb": args.perturb or [],
            "rows": rows,
        }
        write_text(args.json, json.dumps(report, indent=2, allow_nan=False) + "\n")
    return 0


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__
