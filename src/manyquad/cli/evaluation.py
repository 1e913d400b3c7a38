"""``manyquad eval``, ``record``, ``experiment`` and ``export``: the parsers here, the work in the modules they name
(imported only when a command runs)."""

from __future__ import annotations

import argparse
from pathlib import Path

from manyquad.cli.args import (
    check_writable_dir,
    check_writable_file,
    device,
    load_list,
    non_negative_float,
    positive_float,
    positive_int,
)

HELDOUT_COLUMNS = (("trained", "trained", "{}"),)
PAYLOAD_COLUMNS = (("load_kg", "load [kg]", "{:.1f}"), ("load_fraction", "load/mass", "{:.0%}"))
TERRAIN_COLUMNS = (("ground", "ground", "{}"),)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the evaluation commands on the ``manyquad`` command line."""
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

    rec = subparsers.add_parser("record", help="write a policy rollout of one robot as a time-sampled USD animation")
    _checkpoint(rec)
    rec.add_argument("--robot", required=True, help="robot name")
    rec.add_argument("--seconds", type=positive_float, default=10.0, help="simulated time [s]")
    rec.add_argument("-o", "--out", type=Path, required=True, help="output .usda file")
    rec.add_argument("--fps", type=positive_int, default=50, help="frames per second (divides 100)")
    rec.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
    rec.set_defaults(func=_record)

    ex = subparsers.add_parser("experiment", help="the paper's experiments: heldout, payload, terrain")
    which = ex.add_subparsers(dest="experiment", required=True)
    held = which.add_parser("heldout", help="the trained robots and the held-out hyq, dog3, b1")
    payload = which.add_parser("payload", help="velocity and falls of one robot carrying loads on its base")
    payload.add_argument("--robot", default="a1", help="robot name")
    payload.add_argument("--loads", type=load_list, default="0,5,10,15", help="loads [kg], separated by commas")
    terrain = which.add_parser("terrain", help="flat ground vs a random heightfield")
    terrain.add_argument("--roughness", type=non_negative_float, default=0.02, help="peak-to-peak bump height [m]")
    terrain.add_argument("--robots", default=None, help="`all`, or names separated by commas (default: trained)")
    terrain.add_argument("--seed", type=int, default=0, help="seed of the heightfield")
    for p in (held, terrain, payload):
        _envs(p)
    for p in (held, payload, terrain):
        _checkpoint(p)
        p.add_argument("--seconds", type=positive_float, default=20.0, help="simulated time per robot [s]")
        p.add_argument("--device", type=device, default="cpu", help="device (cpu, cuda, cuda:N)")
        p.add_argument("--json", type=Path, help="also write the rows as JSON to this file")
    held.set_defaults(func=_heldout)
    payload.set_defaults(func=_payload)
    terrain.set_defaults(func=_terrain)

    export = subparsers.add_parser(
        "export", help="export the policy as ONNX (normalizer + actor mean), or as a small .pt for policies/"
    )
    _checkpoint(export)
    export.add_argument("-o", "--out", type=Path, required=True, help="output .onnx, or .pt (actor + infos only)")
    export.set_defaults(func=_export)


def _envs(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--envs", type=positive_int, default=8, help="envs per robot, each from its own initial state (means)"
    )


def _checkpoint(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", type=Path, required=True, help="a model_<n>.pt of a run")


def _check(args: argparse.Namespace) -> None:
    """Checks that need no simulation, before any: the checkpoint exists, the outputs can be written."""
    if not args.checkpoint.is_file():
        raise SystemExit(f"{args.command}: no checkpoint {args.checkpoint}")
    out = getattr(args, "out", None)
    if args.command == "eval":
        check_writable_dir(args.out, "--out")
        if args.warmup >= args.seconds:
            raise SystemExit(f"eval: --warmup ({args.warmup:g} s) must be shorter than --seconds ({args.seconds:g} s)")
    elif out is not None:
        check_writable_file(out, "-o")
    if getattr(args, "json", None) is not None:
        check_writable_file(args.json, "--json")


def _robots(args: argparse.Namespace) -> list[str] | None:
    from manyquad.evaluation.policy_env import resolve_robots

    return None if args.robots is None else resolve_robots(args.robots, [])


def _eval(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.evaluate import evaluate_checkpoint
    from manyquad.evaluation.report import text_table

    try:
        result, paths = evaluate_checkpoint(
            args.checkpoint, _robots(args), seconds=args.seconds, warmup_s=args.warmup, out_dir=args.out,
            device=args.device, envs_per_robot=args.envs,
        )  # fmt: skip
    except ValueError as exc:
        raise SystemExit(f"eval: {exc}") from None
    print(f"policy {args.checkpoint}, {args.seconds:g} s per robot, {args.envs} envs each, deterministic (actor mean)")
    print(text_table(result.rows))
    print(f"wrote {len(paths)} files to {args.out}")
    return 0


def _record(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.usd_recording import record_checkpoint

    try:
        info = record_checkpoint(args.checkpoint, args.robot, args.out, args.seconds, args.fps, args.device)
    except ValueError as exc:
        raise SystemExit(f"record: {exc}") from None
    print(f"wrote {info.path}: {args.robot}, {info.seconds:g} s, {info.frames} frames at {info.fps} fps")
    return 0


def _print_rows(args: argparse.Namespace, title: str, rows: list, extra: tuple) -> int:
    import json

    from manyquad.evaluation.report import TABLE_COLUMNS, text_table

    print(title)
    print(text_table(rows, (*extra, *TABLE_COLUMNS)))
    if args.json:
        report = {"checkpoint": str(args.checkpoint), "seconds": args.seconds, "device": args.device, "rows": rows}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
    return 0


def _heldout(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.experiments import heldout

    rows = heldout(args.checkpoint, seconds=args.seconds, device=args.device, envs_per_robot=args.envs)
    title = f"held-out robots: policy {args.checkpoint}, {args.seconds:g} s per robot"
    return _print_rows(args, title, rows, HELDOUT_COLUMNS)


def _payload(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.experiments import payload

    try:
        rows = payload(
            args.checkpoint, robot=args.robot, loads=args.loads, seconds=args.seconds, device=args.device,
            envs_per_load=args.envs,
        )  # fmt: skip
    except ValueError as exc:
        raise SystemExit(f"experiment payload: {exc}") from None
    title = f"payload on {args.robot}'s base: policy {args.checkpoint}, {args.seconds:g} s per load (CoT: mass + load)"
    return _print_rows(args, title, rows, PAYLOAD_COLUMNS)


def _terrain(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.experiments import terrain

    rows = terrain(
        args.checkpoint, _robots(args), roughness=args.roughness, seconds=args.seconds, device=args.device,
        seed=args.seed, envs_per_robot=args.envs,
    )  # fmt: skip
    title = (
        f"flat vs uneven ground (heightfield, {args.roughness * 100:g} cm peak to peak): policy {args.checkpoint},"
        f" {args.seconds:g} s per robot; duty on rough ground against the field's height"
    )
    return _print_rows(args, title, rows, TERRAIN_COLUMNS)


def _export(args: argparse.Namespace) -> int:
    _check(args)
    from manyquad.evaluation.export import export_onnx, export_policy

    if args.out.suffix == ".pt":
        path = export_policy(args.checkpoint, args.out)
        print(f"wrote {path}: the actor with its normalizer and the run's infos ({path.stat().st_size:,} bytes)")
        return 0
    if args.out.suffix != ".onnx":
        raise SystemExit(f"export: -o must end in .onnx or .pt, got {args.out}")
    path, obs_size, actions = export_onnx(args.checkpoint, args.out)
    print(f"wrote {path}: input `obs` (batch, {obs_size}), output `actions` (batch, {actions}), normalizer included")
    return 0
