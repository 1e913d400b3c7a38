"""``manyquad record --mp4``: a rollout of our env (Newton physics, the checkpoint's policy) as an H.264 MP4 video.

MuJoCo only draws it. Each robot is exported as an MJCF (:func:`manyquad.sim.mjcf_export.export_mjcf`), its joints
are matched to our joint layout by name (:func:`manyquad.evaluation.native_mujoco.load_mjcf_robot`), and for every frame
its ``qpos`` is set from the env's ``joint_q`` (base pose, then the leg joints), ``mj_forward`` poses the bodies and
MuJoCo's off-screen renderer draws them: nothing is simulated in MuJoCo. Visual-only elements are added to the spec
before compiling (a skybox, a checker floor, a light that follows the robot, colours); they change no joint.

- **Frames:** frame ``k`` shows the state after control step ``round(k * control_rate / fps)`` (100 Hz control, so
  30 fps samples the nearest control step), the first the reset pose.
- **Camera:** per robot a free camera whose look-at point follows the base horizontally, at a fixed height and a
  distance proportional to the robot's size, from the front right. It does not turn with the robot: a robot whose
  heading drifts turns in the picture.
- **Several robots:** one env holds them all (one world each); the frame is a grid of tiles (default
  ``ceil(sqrt(n))`` columns), each with its own camera and the robot's name drawn in its top-left corner. A tile is
  ``width // cols`` by ``height // rows`` pixels, made even so that H.264's 4:2:0 chroma fits.
- **Ground:** our env's flat ground (``TerrainConfig()``, whatever the checkpoint trained on): the MJCF has only
  the plane at z = 0.
- **Rendering:** off-screen OpenGL through ``MUJOCO_GL``'s backend (egl, osmesa or glfw); we set ``egl`` if the
  user has set none. :class:`OffscreenRenderer` opens the context itself, so the choice holds even where mujoco
  was imported before; :func:`check_rendering` says what to install when it fails (``docs/video.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from manyquad.errors import ManyquadError
from manyquad.files import atomic_output, atomic_write

if TYPE_CHECKING:
    import mujoco

    from manyquad.evaluation.native_mujoco import MjcfRobot
    from manyquad.evaluation.policy_env import PolicyEnv

DEFAULT_GL = "egl"
"""``MUJOCO_GL`` when the user has set none: EGL renders off-screen without a display (Mesa's llvmpipe on a CPU)."""
GL_BACKENDS = ("egl", "osmesa", "glfw")
"""The ``MUJOCO_GL`` values we render with (glfw needs a display)."""

INSTALL_HINT = (
    "install EGL with Mesa's software renderer (Debian/Ubuntu: apt install libegl1 libegl-mesa0 libgl1"
    " libgl1-mesa-dri) and set MUJOCO_GL=egl, or OSMesa (apt install libosmesa6) and set MUJOCO_GL=osmesa;"
    " see docs/video.md"
)

CAMERA_DISTANCE = 3.5
"""Camera distance over the robot's size (the larger of its base length and nominal height) [-]."""
CAMERA_AZIMUTH, CAMERA_ELEVATION = 135.0, -18.0
"""[deg] from the front, on the robot's right (it walks along +x), slightly from above."""
CHECKER_CELL = 0.5
"""Side of a floor square [m]: its motion under the camera shows the walking speed."""

BASE_RGBA = (0.92, 0.55, 0.18, 1.0)
LEG_RGBA = (0.30, 0.33, 0.38, 1.0)
FOOT_RGBA = (0.10, 0.10, 0.10, 1.0)


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`record_mp4` wrote."""

    path: Path
    robots: tuple[str, ...]
    frames: int
    fps: int
    seconds: float
    """Length of the video, ``frames / fps`` [s]."""
    width: int
    height: int
    """Frame size [px] (the tiles' sizes times the grid: may be a few pixels under the request)."""
    grid: tuple[int, int]
    """(rows, cols) of tiles."""


def gl_backend() -> str:
    """The ``MUJOCO_GL`` backend we render with: the user's, else :data:`DEFAULT_GL` (which we then set, so that
    mujoco, if not imported yet, picks the same)."""
    backend = os.environ.setdefault("MUJOCO_GL", DEFAULT_GL).strip().lower()
    if backend not in GL_BACKENDS:
        raise ManyquadError(f"MUJOCO_GL={backend}: off-screen video needs one of {', '.join(GL_BACKENDS)}")
    return backend


class OffscreenRenderer:
    """MuJoCo's off-screen rendering of one model into an RGB array, in an OpenGL context of :func:`gl_backend`.

    Like ``mujoco.Renderer``, but the context's backend is ours to choose: ``mujoco.Renderer`` takes the one mujoco
    picked when first imported, which is glfw (a display) if something imported mujoco before ``MUJOCO_GL`` was set.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        import mujoco

        backend = gl_backend()
        self.model, self.width, self.height = model, width, height
        self._context: Any = None
        self._mjr: Any = None
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            elif backend == "osmesa":
                from mujoco.osmesa import GLContext
            else:
                from mujoco.glfw import GLContext
            self._context = GLContext(width, height)
            self._context.make_current()
            self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        except Exception as exc:  # each backend fails its own way: ImportError, OpenGL errors, mujoco.FatalError
            self.close()
            message = str(exc).strip().splitlines()[0].rstrip(".") if str(exc).strip() else ""
            raise ManyquadError(
                f"MuJoCo cannot render off-screen with MUJOCO_GL={backend} (the only backend tried: a process"
                f" cannot switch OpenGL platforms once one failed): {type(exc).__name__}: {message}. To fix,"
                f" {INSTALL_HINT}"
            ) from None
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._mjr)
        self._scene = mujoco.MjvScene(model, maxgeom=1000)
        self._option = mujoco.MjvOption()
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.zeros((height, width, 3), dtype=np.uint8)

    def render(self, data: mujoco.MjData, camera: mujoco.MjvCamera) -> np.ndarray:
        """(height, width, 3) uint8 image of ``data``'s poses (``mj_forward`` first) seen by ``camera``."""
        import mujoco

        self._context.make_current()  # each renderer has its own context
        mujoco.mjv_updateScene(self.model, data, self._option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return np.flipud(self._rgb).copy()  # OpenGL's rows start at the bottom

    def close(self) -> None:
        """Free the GL context now (its finalizer at interpreter exit prints errors)."""
        if self._mjr is not None:
            self._mjr.free()
            self._mjr = None
        if self._context is not None:
            self._context.free()
            self._context = None


def check_rendering() -> str:
    """The ``MUJOCO_GL`` backend, once a tiny off-screen renderer opened with it; :class:`ManyquadError` saying what
    to install or set if it cannot."""
    backend = gl_backend()  # before mujoco's import, which reads MUJOCO_GL too
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
    OffscreenRenderer(model, 8, 8).close()
    return backend


def grid_shape(count: int, grid: tuple[int, int] | None = None) -> tuple[int, int]:
    """(rows, cols) for ``count`` tiles: ``grid`` if given (it must hold them), else ``ceil(sqrt(count))`` columns."""
    if grid is not None:
        rows, cols = grid
        if rows < 1 or cols < 1 or rows * cols < count:
            raise ManyquadError(f"grid {rows}x{cols} cannot hold {count} robots")
        return rows, cols
    cols = math.ceil(math.sqrt(count))
    return math.ceil(count / cols), cols


def tile_size(width: int, height: int, grid: tuple[int, int]) -> tuple[int, int]:
    """(tile width, tile height) [px] of a ``width`` x ``height`` frame cut into ``grid`` (rows, cols), each made
    even when the frame would otherwise be odd (yuv420p halves the chroma both ways)."""
    rows, cols = grid
    tile_w, tile_h = width // cols, height // rows
    tile_w -= (tile_w * cols) % 2
    tile_h -= (tile_h * rows) % 2
    if tile_w < 2 or tile_h < 2:
        raise ManyquadError(f"a {width}x{height} frame is too small for a {rows}x{cols} grid")
    return tile_w, tile_h


def frame_steps(times: Sequence[float], control_dt: float) -> list[int]:
    """The control step whose state each frame at ``times`` [s] shows: the nearest (0: the reset pose)."""
    return [round(t / control_dt) for t in times]


def decorate_spec(spec: mujoco.MjSpec, robot: MjcfRobot, size: float, tile: tuple[int, int]) -> None:
    """Visual-only additions to an exported robot's spec: skybox, checker floor (infinite plane), a shadow-casting
    light that follows the base, robot colours, and an off-screen buffer of the ``tile`` (width, height) [px]."""
    import mujoco

    spec.visual.global_.offwidth, spec.visual.global_.offheight = tile
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    spec.visual.quality.shadowsize = 1024  # as sharp as 4096 at these sizes, and faster on a CPU
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.62, 0.76, 0.92],
        rgb2=[0.95, 0.97, 1.0],
        width=256,
        height=1536,
    )
    spec.add_texture(
        name="checker",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.78, 0.79, 0.80],
        rgb2=[0.60, 0.62, 0.64],
        width=256,
        height=256,
    )
    floor = spec.add_material(name="floor", texuniform=True, texrepeat=[0.5 / CHECKER_CELL] * 2)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "checker"

    model = robot.model
    planes = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    for g in planes:
        geom = spec.geom(model.geom(g).name)
        geom.size = [0.0, 0.0, 1.0]  # infinite: the robot may walk far
        geom.material, geom.rgba = "floor", [1.0, 1.0, 1.0, 1.0]
    feet = set(robot.foot_geoms.tolist())
    for g in range(model.ngeom):
        if g in planes:
            continue
        rgba = BASE_RGBA if g == robot.base_geom else FOOT_RGBA if g in feet else LEG_RGBA
        spec.geom(model.geom(g).name).rgba = list(rgba)

    base = spec.body(model.body(robot.base_body).name)
    # A spotlight above the base's centre of mass that follows it without turning, so that its shadow map stays on
    # the robot wherever it walks (a directional light's shadows came out speckled on Mesa's software renderer).
    base.add_light(
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
        type=mujoco.mjtLightType.mjLIGHT_SPOT,
        pos=[2.0 * size, -2.0 * size, 6.0 * size],
        dir=[-0.3, 0.3, -1.0],
        cutoff=60.0,
        diffuse=[0.6, 0.6, 0.6],
        specular=[0.2, 0.2, 0.2],
        castshadow=True,
    )


@dataclass
class RobotView:
    """One robot's MuJoCo model as a visualizer of one world of our env: :meth:`render` draws its state."""

    name: str
    robot: MjcfRobot
    data: mujoco.MjData
    renderer: OffscreenRenderer
    camera: mujoco.MjvCamera
    q_cols: np.ndarray
    """(J,) columns of the leg joints in the world's ``joint_q`` row (our joint layout, as ``robot.joint_qpos``)."""
    lookat_z: float
    """Height of the camera's look-at point [m]."""

    def set_state(self, joint_q: np.ndarray) -> None:
        """Pose the model from one world's ``joint_q`` row: base px py pz qx qy qz qw, then the coordinates."""
        import mujoco

        r, qpos = self.robot, self.data.qpos
        qpos[r.base_qpos : r.base_qpos + 3] = joint_q[:3]
        qpos[r.base_qpos + 3 : r.base_qpos + 7] = joint_q[[6, 3, 4, 5]]  # MuJoCo: w, x, y, z
        qpos[r.joint_qpos] = joint_q[self.q_cols]
        mujoco.mj_forward(r.model, self.data)

    def render(self) -> np.ndarray:
        """(height, width, 3) uint8 image of the current pose."""
        r = self.robot
        self.camera.lookat[:] = [*self.data.qpos[r.base_qpos : r.base_qpos + 2], self.lookat_z]
        return self.renderer.render(self.data, self.camera)


def make_view(
    name: str, physics_dt: float, dof: int, nominal_height: float, tile: tuple[int, int], q_cols: np.ndarray, tmp: Path
) -> RobotView:
    """Export ``name`` to an MJCF in ``tmp``, map its joints (sim2sim's loader), decorate and compile it, and open
    its renderer of ``tile`` (width, height) [px]."""
    import mujoco

    from manyquad.evaluation.native_mujoco import load_mjcf_robot
    from manyquad.robots.usd_reader import robot_stem
    from manyquad.sim.mjcf_export import export_mjcf

    path = export_mjcf(name, tmp / f"{robot_stem(name)}.xml", physics_dt=physics_dt)
    robot = load_mjcf_robot(path, dof, physics_dt)
    box_half = robot.model.geom_size[robot.base_geom]
    size = max(2.0 * float(box_half[0]), nominal_height)
    spec = mujoco.MjSpec.from_file(str(path))
    decorate_spec(spec, robot, size, tile)
    model = spec.compile()
    assert model.nq == robot.model.nq and model.ngeom == robot.model.ngeom  # only visual elements were added
    robot = dataclasses.replace(robot, model=model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.azimuth, camera.elevation = CAMERA_DISTANCE * size, CAMERA_AZIMUTH, CAMERA_ELEVATION
    return RobotView(
        name=name,
        robot=robot,
        data=mujoco.MjData(model),
        renderer=OffscreenRenderer(model, *tile),
        camera=camera,
        q_cols=np.asarray(q_cols),
        lookat_z=0.6 * nominal_height,  # about the middle of the robot, feet to base
    )


@functools.cache
def _font(size: int) -> Any:
    from PIL import ImageFont

    return ImageFont.load_default(size=size)  # Pillow's own scalable font: nothing to find on the system


def draw_label(image: np.ndarray, text: str) -> np.ndarray:
    """``text`` in white on a dark box in the image's top-left corner (MuJoCo's off-screen renderer has no text
    overlay of its own)."""
    from PIL import Image, ImageDraw

    height = image.shape[0]
    font = _font(max(9, height // 14))
    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    pad = max(2, height // 60)
    left, top, right, bottom = draw.textbbox((2 * pad, 2 * pad), text, font=font)
    draw.rectangle((left - pad, top - pad, right + pad, bottom + pad), fill=(30, 30, 30))
    draw.text((2 * pad, 2 * pad), text, font=font, fill=(255, 255, 255))
    return np.asarray(picture)


class GridRenderer:
    """Every world of a policy env (one per robot) drawn into one frame of tiles, in the order of ``names``."""

    def __init__(
        self,
        policy_env: PolicyEnv,
        names: Sequence[str],
        width: int,
        height: int,
        grid: tuple[int, int] | None,
        labels: bool,
        tmp: Path,
    ):
        env = policy_env.env
        self.groups, self.labels = env.groups, labels
        self.grid = grid_shape(len(names), grid)
        self.tile = tile_size(width, height, self.grid)
        self.size = (self.tile[0] * self.grid[1], self.tile[1] * self.grid[0])  # (width, height) of a frame [px]
        self.views: list[tuple[int, int, RobotView]] = []  # (group index, world, view) per tile, as ``names``
        try:
            for gi, g in enumerate(self.groups):
                q_index = g.q_index.numpy()
                for name, asset in zip(g.robots, g.assets, strict=True):
                    (world,) = g.worlds_of(name)
                    height_m = float(asset.params.nominal_base_z)
                    args = (policy_env.env_config.physics_dt, g.joint_count, height_m, self.tile, q_index[world], tmp)
                    self.views.append((gi, int(world), make_view(name, *args)))
        except BaseException:
            self.close()
            raise
        self.views.sort(key=lambda v: list(names).index(v[2].name))

    def frame(self) -> np.ndarray:
        """(height, width, 3) uint8: every robot's tile of the env's current state."""
        joint_q = [g.state_0.joint_q.numpy().reshape(g.world_count, g.coord_stride) for g in self.groups]
        (tile_w, tile_h), cols = self.tile, self.grid[1]
        canvas = np.full((self.size[1], self.size[0], 3), 40, dtype=np.uint8)  # empty tiles stay dark
        for tile, (gi, world, view) in enumerate(self.views):
            view.set_state(joint_q[gi][world])
            image = view.render()
            if self.labels:
                image = draw_label(image, view.name)
            r, c = divmod(tile, cols)
            canvas[r * tile_h : (r + 1) * tile_h, c * tile_w : (c + 1) * tile_w] = image
        return canvas

    def close(self) -> None:
        """Free the GL contexts now (their finalizers at interpreter exit print errors)."""
        for _, _, view in self.views:
            view.renderer.close()
        self.views.clear()


def _resolve(robots: str | Sequence[str]) -> list[str]:
    from manyquad.evaluation.policy_env import resolve_robots

    names = resolve_robots(robots, []) if isinstance(robots, str) else list(robots)
    if not names:
        raise ManyquadError("no robot to record")
    if len(set(names)) != len(names):
        raise ManyquadError(f"a robot is named twice in {names}")
    return names


def _rollout(
    checkpoint: str | Path,
    robots: str | Sequence[str],
    times: Sequence[float],
    *,
    width: int,
    height: int,
    device: str,
    grid: tuple[int, int] | None,
    labels: bool,
    on_frame: Callable[[np.ndarray], None],
) -> tuple[list[str], tuple[int, int], tuple[int, int]]:
    """Run the policy on flat ground to the last of ``times`` [s], handing ``on_frame`` the frame of each; the
    robots, the frame's (width, height) [px] and the grid's (rows, cols)."""
    from manyquad.evaluation.policy_env import make_policy_env, run_policy
    from manyquad.sim.terrain_config import TerrainConfig

    names = _resolve(robots)
    check_rendering()  # before the env: fail in a second, not after building it
    policy_env = make_policy_env(checkpoint, names, device=device, terrain=TerrainConfig())
    steps = frame_steps(times, policy_env.env_config.control_dt)
    frames_at: dict[int, int] = {}
    for step in steps:
        frames_at[step] = frames_at.get(step, 0) + 1
    with tempfile.TemporaryDirectory(prefix="manyquad_video_") as tmp:  # the MJCFs, until compiled
        renderer = GridRenderer(policy_env, names, width, height, grid, labels, Path(tmp))
    try:

        def emit(step: int) -> None:
            if step in frames_at:
                image = renderer.frame()
                for _ in range(frames_at[step]):  # fps above the control rate repeats a state
                    on_frame(image)

        emit(0)
        run_policy(policy_env, max(steps), after_step=lambda i, _: emit(i + 1))
    finally:
        renderer.close()
    return names, renderer.size, renderer.grid


def record_mp4(
    checkpoint: str | Path,
    robots: str | Sequence[str],
    out_path: str | Path,
    *,
    seconds: float = 5.0,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    device: str = "cpu",
    grid: tuple[int, int] | None = None,
    labels: bool = True,
) -> VideoInfo:
    """Record ``seconds`` of the checkpoint's policy in our env as an H.264 MP4 (libx264, yuv420p) at ``fps``.

    ``robots``: a name, names separated by commas, ``"all"`` (the library), or a list. One robot: one tracking
    view of ``width`` x ``height`` [px]; several: a grid of tiles (``grid`` = (rows, cols), default about square)
    in a frame of that size, labelled with the robots' names unless ``labels`` is False.
    """
    import imageio_ffmpeg

    if fps < 1 or seconds <= 0:
        raise ManyquadError(f"need fps >= 1 and seconds > 0, got fps {fps}, seconds {seconds:g}")
    frames = max(1, round(seconds * fps))
    out_path = Path(out_path)
    writer: Any = None

    def write(image: np.ndarray) -> None:
        nonlocal writer
        if writer is None:  # the frame size is known once the grid is laid out
            writer = imageio_ffmpeg.write_frames(
                str(tmp_path),
                (image.shape[1], image.shape[0]),
                fps=fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=None,  # -crf below instead
                macro_block_size=1,  # our sizes are even already: no rescaling
                ffmpeg_log_level="error",
                # One encoder thread: x264's threads slowed the policy's torch threads 6x on 2 cores, for no gain
                # (rendering is the bottleneck). +faststart: browsers play it before it is fully loaded.
                output_params=["-crf", "20", "-preset", "medium", "-threads", "1", "-movflags", "+faststart"],
            )
            writer.send(None)  # start the generator
        writer.send(np.ascontiguousarray(image))

    with atomic_output(out_path) as tmp_path:
        try:
            names, size, grid_used = _rollout(
                checkpoint,
                robots,
                [k / fps for k in range(frames)],
                width=width,
                height=height,
                device=device,
                grid=grid,
                labels=labels,
                on_frame=write,
            )
        finally:
            if writer is not None:
                writer.close()
    return VideoInfo(
        path=out_path,
        robots=tuple(names),
        frames=frames,
        fps=fps,
        seconds=frames / fps,
        width=size[0],
        height=size[1],
        grid=grid_used,
    )


def write_still(
    checkpoint: str | Path,
    robots: str | Sequence[str],
    out_path: str | Path,
    *,
    at_seconds: float = 3.0,
    width: int = 1280,
    height: int = 960,
    device: str = "cpu",
    grid: tuple[int, int] | None = None,
    labels: bool = True,
) -> Path:
    """One frame of :func:`record_mp4`'s video, the state after ``at_seconds`` [s], as a PNG at ``out_path``."""
    from PIL import Image

    if at_seconds < 0:
        raise ManyquadError(f"at_seconds must be >= 0, got {at_seconds:g}")
    images: list[np.ndarray] = []
    _rollout(
        checkpoint,
        robots,
        [at_seconds],
        width=width,
        height=height,
        device=device,
        grid=grid,
        labels=labels,
        on_frame=images.append,
    )
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(out_path, lambda f: Image.fromarray(images[0]).save(f, format="PNG", optimize=True))
