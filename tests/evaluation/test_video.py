"""``evaluation.video``: the env's rollout drawn by MuJoCo into an H.264 MP4 that decodes back, frames not blank and
the robot moving; one world's pose reproduced in the MJCF; a grid of two robots of two topology groups; the error
when no off-screen OpenGL works. CPU, the committed policy, small frames."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from manyquad.errors import ManyquadError
from manyquad.evaluation import video

POLICY = Path(__file__).resolve().parents[2] / "policies" / "paper.pt"
WIDTH, HEIGHT, FPS = 160, 120, 30

MIN_PIXEL_STD = 15.0
"""A frame's pixel standard deviation [0-255] above this is not blank: sky, checker floor and robot give ~50."""
MIN_ROBOT_FRACTION = 0.005
"""The robot's orange base covers at least this fraction of a tile (~4 % at this camera distance)."""
MIN_FRAME_CHANGE = 2.0
"""Mean absolute change [0-255] between consecutive frames: the legs swing and the floor slides by (~5)."""


def decode(path: Path) -> tuple[tuple[int, int], np.ndarray]:
    """(width, height) and the (frames, height, width, 3) uint8 frames of an MP4, as ffmpeg decodes it."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3) for f in reader]
    assert meta["codec"].startswith("h264"), meta["codec"]
    assert meta["pix_fmt"].startswith("yuv420p"), meta["pix_fmt"]
    return (width, height), np.stack(frames)


def robot_fraction(image: np.ndarray) -> float:
    """Fraction of the pixels in the robot base's orange (the floor is grey, the sky pale blue)."""
    r, g, b = (image[..., i].astype(int) for i in range(3))
    return float(np.mean((r > 120) & (r - b > 80) & (r > g)))


def check_frame(image: np.ndarray) -> None:
    """One tile shows a scene, not a blank, with the robot in it."""
    std = float(image.reshape(-1, 3).std(axis=0).mean())
    assert std > MIN_PIXEL_STD, f"blank frame: pixel std {std:.1f}"
    assert robot_fraction(image) > MIN_ROBOT_FRACTION, f"robot not visible: {robot_fraction(image):.4f}"


def check_tile(frames: np.ndarray) -> None:
    """Every frame of one tile shows the robot, and the picture changes over time."""
    for image in frames:
        check_frame(image)
    change = np.abs(np.diff(frames.astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
    assert change.mean() > MIN_FRAME_CHANGE, f"frames hardly change: {change.mean():.2f}"


def test_grid_and_tile_sizes():
    assert video.grid_shape(1) == (1, 1)
    assert video.grid_shape(2) == (1, 2)
    assert video.grid_shape(16) == (4, 4)
    assert video.grid_shape(5) == (2, 3)
    assert video.grid_shape(3, (3, 1)) == (3, 1)
    with pytest.raises(ManyquadError, match="cannot hold"):
        video.grid_shape(5, (2, 2))
    assert video.tile_size(640, 480, (4, 4)) == (160, 120)
    assert video.tile_size(161, 121, (1, 1)) == (160, 120)  # even, for yuv420p
    assert video.tile_size(300, 100, (1, 3)) == (100, 100)  # 3 * 100: even already
    assert video.tile_size(303, 100, (1, 3)) == (100, 100)  # 3 * 101 would be odd
    # 100 Hz control, 30 fps: the nearest control step to each frame's time.
    assert video.frame_steps([k / 30 for k in range(5)], 0.01) == [0, 3, 7, 10, 13]


def test_one_robot_mp4_decodes_to_moving_frames(tmp_path):
    out = tmp_path / "a1.mp4"
    info = video.record_mp4(POLICY, "a1", out, seconds=1.0, fps=FPS, width=WIDTH, height=HEIGHT)
    assert (info.frames, info.fps, info.width, info.height, info.grid) == (FPS, FPS, WIDTH, HEIGHT, (1, 1))
    assert info.robots == ("a1",)
    size, frames = decode(out)
    assert size == (WIDTH, HEIGHT)
    assert frames.shape == (FPS, HEIGHT, WIDTH, 3)
    check_tile(frames)


def test_view_poses_the_mjcf_as_our_env(tmp_path):
    """After some walking, every MuJoCo body sits where Newton's ``body_q`` has it (matched by name)."""
    import mujoco

    from manyquad.evaluation.policy_env import make_policy_env, run_policy
    from manyquad.sim.terrain_config import TerrainConfig

    policy_env = make_policy_env(POLICY, ["dog1"], terrain=TerrainConfig())  # 16 joints: ankles too
    run_policy(policy_env, 50)
    g = policy_env.env.groups[0]
    params = g.assets[0].params
    view = video.make_view(
        "dog1",
        policy_env.env_config.physics_dt,
        g.joint_count,
        float(params.nominal_base_z),
        (WIDTH, HEIGHT),
        g.q_index.numpy()[0],
        tmp_path,
    )
    try:
        view.set_state(g.state_0.joint_q.numpy().reshape(g.world_count, g.coord_stride)[0])
        body_q = g.state_0.body_q.numpy()
        model = view.robot.model
        assert np.linalg.norm(body_q[0, :2]) > 0.2  # it walked away from the origin
        for b, label in enumerate(g.model.body_label):
            index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, label.replace("/", "_"))
            assert index > 0, label
            np.testing.assert_allclose(view.data.xpos[index], body_q[b, :3], atol=1e-5, err_msg=label)
            xyzw = view.data.xquat[index][[1, 2, 3, 0]]
            assert abs(abs(float(xyzw @ body_q[b, 3:])) - 1.0) < 1e-5, label  # same rotation (q or -q)
        check_frame(view.render())
    finally:
        view.renderer.close()


def test_grid_of_two_robots_and_a_still(tmp_path):
    out = tmp_path / "grid.mp4"
    robots = ["a1", "dog1"]  # two topology groups (12 and 16 joints)
    info = video.record_mp4(POLICY, robots, out, seconds=0.5, fps=FPS, width=2 * WIDTH, height=HEIGHT)
    assert (info.grid, info.width, info.height, info.frames) == ((1, 2), 2 * WIDTH, HEIGHT, 15)
    size, frames = decode(out)
    assert size == (2 * WIDTH, HEIGHT) and len(frames) == 15
    left, right = frames[:, :, :WIDTH], frames[:, :, WIDTH:]
    check_tile(left)
    check_tile(right)
    assert np.abs(left.astype(int) - right.astype(int)).mean() > 5.0  # two different robots
    label = left[:, 2:12, 2:30]  # the name's dark box with white letters
    assert label.min() < 60 and label.max() > 200

    from PIL import Image

    still = video.write_still(POLICY, robots, tmp_path / "still.png", at_seconds=0.3, width=2 * WIDTH, height=HEIGHT)
    image = np.asarray(Image.open(still).convert("RGB"))
    assert image.shape == (HEIGHT, 2 * WIDTH, 3)
    check_frame(image[:, :WIDTH])
    check_frame(image[:, WIDTH:])


def test_no_off_screen_opengl_is_a_clear_error():
    """glfw without a display cannot render: the error names the backend and what to install."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = "glfw"
    code = (
        "from manyquad.evaluation.video import check_rendering\n"
        "from manyquad.errors import ManyquadError\n"
        "try:\n    check_rendering()\nexcept ManyquadError as exc:\n    print('ERROR', exc)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert "ERROR MuJoCo cannot render off-screen with MUJOCO_GL=glfw" in result.stdout, result.stdout + result.stderr
    assert "libegl1" in result.stdout and "MUJOCO_GL=osmesa" in result.stdout and "libosmesa6" in result.stdout


def test_record_command_writes_an_mp4_and_a_still(tmp_path):
    """``manyquad record --mp4 --still``: the command line over :func:`record_mp4` and :func:`write_still`."""
    from manyquad.cli import main

    mp4, png = tmp_path / "a1.mp4", tmp_path / "a1.png"
    argv = ["record", "--checkpoint", str(POLICY), "--robots", "a1", "--seconds", "0.5", "--width", str(WIDTH)]
    assert main([*argv, "--height", str(HEIGHT), "--mp4", str(mp4), "--still", str(png), "--still-at", "0.3"]) == 0
    size, frames = decode(mp4)
    assert size == (WIDTH, HEIGHT) and len(frames) == round(0.5 * FPS)
    check_tile(frames)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
