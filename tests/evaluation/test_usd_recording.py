"""``manyquad record``: the rollout as a time-sampled USD animation that opens with pxr."""

from __future__ import annotations

from evaluation_helpers import run_cli
from pxr import Usd, UsdGeom

from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

ROBOT = "a1"
SECONDS, FPS = 1.0, 50


def test_record_writes_a_time_sampled_usd_animation(checkpoint, tmp_path):
    out = tmp_path / f"{ROBOT}.usda"
    argv = ["record", "--checkpoint", checkpoint, "--robot", ROBOT, "--seconds", SECONDS, "--fps", FPS, "-o", out]
    assert "51 frames" in run_cli(argv)
    frames = round(SECONDS * FPS) + 1  # the initial pose, then one per 1 / FPS s

    stage = Usd.Stage.Open(str(out))
    assert stage is not None
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, frames - 1)
    assert stage.GetTimeCodesPerSecond() == FPS
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z

    instances = [p for p in stage.Traverse() if p.GetName().startswith("instance_")]
    shape_count = load_robot_usd(robot_usd_path(ROBOT)).builder.shape_count
    assert len(instances) == shape_count + 1  # the robot's collision shapes and the ground
    kinds = {p.GetTypeName() for p in instances}
    assert {"Sphere", "Capsule"} <= kinds  # feet, links (the base box is an Xform over a Cube)
    assert any(p.GetChild("geom").IsA(UsdGeom.Cube) for p in instances if p.GetTypeName() == "Xform")

    moving = 0
    for prim in instances:
        translate = prim.GetAttribute("xformOp:translate")
        if prim.GetTypeName() == "Mesh":  # the ground
            continue
        assert translate.GetNumTimeSamples() == frames, prim.GetPath()
        assert prim.GetAttribute("xformOp:orient").GetNumTimeSamples() == frames
        moving += translate.Get(0) != translate.Get(frames - 1)
    assert moving == shape_count  # every body moved during the rollout
