"""``manyquad robots ...``: author, list and check the robot USD files, and import robots from URDF/MJCF."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from manyquad.assets import ASSET_DIR, SPEC_DIR
from manyquad.cli.args import device, positive_float
from manyquad.errors import UsageError
from manyquad.files import write_text


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    robots = subparsers.add_parser("robots", help="author, list and check robot USD files")
    sub = robots.add_subparsers(dest="robots_command", required=True)

    author = sub.add_parser("author", help="write a robot spec (TOML) as a USD articulation")
    author.add_argument("spec", nargs="?", type=Path, help="robot spec, e.g. assets_usd/specs/a1.toml")
    author.add_argument("-o", "--output", type=Path, help="output .usda path")
    author.add_argument("--all", action="store_true", help=f"regenerate every {ASSET_DIR.name}/<name>.usda")
    author.set_defaults(func=_author)

    listing = sub.add_parser("list", help="print the robots read from their USD files")
    listing.add_argument("--dir", type=Path, default=ASSET_DIR, help="folder of .usda files")
    listing.add_argument("--json", action="store_true", help="print JSON instead of a table")
    listing.set_defaults(func=_list)

    check = sub.add_parser("check", help="stand one robot in its nominal pose and report")
    check.add_argument("usd", type=Path, help="robot .usda file")
    check.add_argument("--seconds", type=positive_float, default=2.0, help="simulated time [s]")
    check.add_argument("--control", choices=("torque", "drive"), default="torque", help="PD path")
    check.add_argument("--device", type=device, default="cpu", help="Warp device")
    check.set_defaults(func=_check)

    imp = sub.add_parser("import", help="read a URDF or MuJoCo MJCF robot file and write its robot spec (TOML)")
    imp.add_argument("robot", type=Path, help="robot file: ROBOT.urdf or MuJoCo ROBOT.xml")
    imp.add_argument("-o", "--output", type=Path, help="spec path (default NAME.toml); its stem is the robot's name")
    imp.add_argument("--name", help="robot name, a lower-case identifier (default: the output's or the file's stem)")
    imp.add_argument(
        "--joint-map",
        metavar="JSON_OR_FILE",
        help='what the file cannot tell, e.g. \'{"knee_front": "backward", "knee_hind": "forward"}\'; also '
        '"FL_abd": "<joint>" ... and "lock": [...] (docs/robots_import.md)',
    )
    imp.add_argument("--paper", metavar="KEY=VALUE,...", help="[paper] values instead of the rule's, e.g. h=0.3,kp=100")
    imp.add_argument(
        "--usd", type=Path, metavar="OUT.usda", help="also author the robot's USD file from the spec (as `author`)"
    )
    imp.set_defaults(func=_import)


def _author(args: argparse.Namespace) -> int:
    from manyquad.robots.authoring import write_usda
    from manyquad.robots.spec import load_all_specs, load_spec

    if args.all == (args.spec is not None):
        raise UsageError("author: give either SPEC.toml (with -o) or --all")
    if args.all:
        for name, spec in load_all_specs(SPEC_DIR).items():
            print(f"wrote {write_usda(spec, ASSET_DIR / f'{name}.usda')}")
        return 0
    spec = load_spec(args.spec)
    out = args.output or args.spec.with_suffix(".usda")
    print(f"wrote {write_usda(spec, out)}")
    return 0


def robot_rows(usd_dir: Path) -> list[dict]:
    """One row per robot USD file of a folder, read through the USD reader."""
    from manyquad.robots.usd_reader import read_robot_params

    paths = sorted(Path(usd_dir).glob("*.usda"))
    if not paths:
        raise UsageError(f"list: no .usda files in {usd_dir}")
    rows = []
    for path in paths:
        p = read_robot_params(path)
        rows.append(
            {
                "name": p.name,
                "display_name": p.display_name,
                "morphology": p.morphology,
                "dof": p.dof,
                "mass_kg": round(_usd_mass(path), 3),
                "h_m": p.paper.h,
                "kp": p.paper.kp,
                "kd": p.paper.kd,
                "path": str(path),
            }
        )
    return rows


def _usd_mass(path: Path) -> float:
    """Sum of the authored body masses (pxr only: listing must not need a physics import)."""
    from pxr import Usd, UsdPhysics

    stage = Usd.Stage.Open(str(path))
    return sum(
        UsdPhysics.MassAPI(p).GetMassAttr().Get() or 0.0 for p in stage.Traverse() if p.HasAPI(UsdPhysics.MassAPI)
    )


def _list(args: argparse.Namespace) -> int:
    rows = robot_rows(args.dir)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        print()
        return 0
    print(f"{'name':14s} {'morph':>5s} {'dof':>4s} {'mass[kg]':>9s} {'h[m]':>6s} {'Kp':>7s} {'Kd':>6s}")
    for r in rows:
        print(
            f"{r['name']:14s} {r['morphology']:5d} {r['dof']:4d} {r['mass_kg']:9.3f} {r['h_m']:6.3f} "
            f"{r['kp']:7.1f} {r['kd']:6.1f}"
        )
    return 0


def _check(args: argparse.Namespace) -> int:
    from manyquad.robots.usd_reader import load_robot_usd
    from manyquad.sim.groups import SimConfig, build_group
    from manyquad.sim.standing import hold_standing_pose

    asset = load_robot_usd(args.usd)
    name = asset.params.name
    group = build_group([name], {name: 1}, {name: asset}, args.device, SimConfig(control_mode=args.control))
    result = hold_standing_pose(group, args.seconds)[0]
    print(f"robot      {name} ({asset.params.display_name}), {asset.params.dof} joints, {asset.total_mass:.3f} kg")
    gains = f"Kp={asset.params.paper.kp}, Kd={asset.params.paper.kd}"
    print(f"held       nominal pose for {args.seconds:.1f} s with {gains} ({args.control})")
    ratio = result.base_z / result.expected_z
    print(f"base z     {result.base_z:.4f} m (expected {result.expected_z:.4f} m, {ratio:.1%})")
    print(f"tilt       {result.tilt_deg:.2f} deg")
    print(f"stood      {'yes' if result.stood else 'NO'}")
    from manyquad.robots.stride_check import describe, stride_reach

    print(f"stride     {describe(stride_reach(asset.geometry, asset.params.paper))}")
    return 0 if result.stood else 1


def _import(args: argparse.Namespace) -> int:
    from manyquad.cli.args import check_writable_file
    from manyquad.errors import ManyquadError
    from manyquad.robots.importer import default_name, import_robot, parse_joint_map, parse_paper_overrides

    if args.name and args.output and args.name != args.output.stem:
        raise ManyquadError(
            f"--name {args.name}: must match the output file's name {args.output.name} (or leave one out)"
        )
    name = args.name or (args.output.stem if args.output else default_name(args.robot))
    out = args.output or Path(f"{name}.toml")
    check_writable_file(out, "output")
    if args.usd is not None:
        check_writable_file(args.usd, "--usd")
    imported = import_robot(
        args.robot,
        name=name,
        joint_map=parse_joint_map(args.joint_map),
        paper=parse_paper_overrides(args.paper),
        spec_file=out.name,
    )
    spec = imported.spec
    print(
        f"robot      {spec.name} ({spec.display_name}), {spec.dof} joints, morphology {spec.morphology}, "
        f"{spec.total_mass:.3f} kg"
    )
    for leg in ("FL", "FR", "HL", "HR"):
        joints = ", ".join(f"{label[3:]}={joint}" for label, joint in imported.joints.items() if label[:2] == leg)
        print(f"leg {leg}     {joints}")
    print(f"knees      front {spec.joints.knee_front}, hind {spec.joints.knee_hind}")
    p = spec.paper
    print(
        f"paper      h={p.h:.3f} step={p.step_length:.3f} clearance={p.clearance:.3f} penetration={p.penetration:.4f} "
        f"x_offset={p.x_offset:.3f} kp={p.kp:.1f} kd={p.kd:.2f}"
    )
    for note in imported.notes:
        print(f"note       {note}")
    for item in spec.provenance.estimated:
        print(f"estimated  {item}")
    write_text(out, imported.toml)
    print(f"wrote      {out}")
    if args.usd is not None:
        from manyquad.robots.authoring import write_usda
        from manyquad.robots.spec import load_spec

        print(f"wrote      {write_usda(load_spec(out), args.usd)}")  # the written file, read as `author` reads it
    return 0
