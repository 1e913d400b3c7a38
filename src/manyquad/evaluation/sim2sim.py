"""``manyquad sim2sim``: the exported ONNX policy in native MuJoCo (C, CPU), against our env for the same policy.

Per robot, the native side is :class:`~manyquad.evaluation.native_mujoco.NativeLoop`: the MJCF file of
:mod:`manyquad.sim.mjcf_export` stepped by MuJoCo, closed by the numpy deployment controller with onnxruntime, with
nothing from Warp or Newton in the loop (Newton only imports the robot's USD for its parameters, and writes the MJCF
when no ``--mjcf-dir`` is given). How that loop reproduces our env is in its module.

Each side reports per robot ``forward_velocity`` (mean world-x velocity [m/s]), ``falls``, ``tilt_deg`` (mean),
``heading_change_deg`` (mean absolute yaw since reset), and the CPG frequency and duty factor, as
``evaluation.metrics`` defines them, and ``heading_velocity`` (:func:`heading_velocity`: along the robot's own
heading); the env side runs one env per robot with its reset noise off (``yaw_range``, ``joint_noise`` 0,
``random_phase`` False) and full-length episodes (``spread_time_outs`` False) on flat ground, so both start alike.

Under perturbations (``manyquad sim2sim --perturb NAME=VALUE``, terms of ``PerturbationConfig``; the checkpoint's
own ``[env.perturbations]`` trained it and is not evaluated) both sides apply them, the native loop with the env's
own draws for the robot (``native_perturbations``): a fixed value (``friction=0.6``, the range [0.6, 0.6]) is the
same on both sides, and so are the draws of a range, as long as both sides reset at the same steps.

A policy that observes a velocity command (``deploy.OPTIONAL_BLOCKS``) runs under one fixed ``command`` (``manyquad
sim2sim --command VX,VY,WZ``; required for such a policy, refused for another): the native controller holds it
(``DeploymentController.set_command``), our env holds it as ``play --command`` does (``env.set_command``). Each side
then reports too the :data:`TRACKING_KEYS`: the heading-frame forward and lateral velocity and the yaw rate
measured over each control step as the env measures them (``native_mujoco.heading_frame_motion``), and
``tracking_error``, ``yaw_rate_error`` as ``evaluation.tracking`` defines them (:func:`tracking_summary`).

How far the two can agree: the physics agree step by step (``tests/evaluation/test_sim2sim.py``: 1e-4 over a 0.3 s
sweep into the joint limits) and the first observations to 1e-5, but a walking robot is chaotic: such differences
grow to different actions within about 0.3 s, and the heading drifts its own way on each side. The world-x
velocity pays for that drift (cos of the heading): with the committed policy (``policies/paper.pt``), 20 s from
the one start, it differed by more than 10 % on ANYmal-B (-24 %), B1 (+24 %) and LittleDog (-17 %) where the
heading velocity agreed within 2.2 % on all 16 robots; our env alone, from the 8 starts of its default reset noise,
spreads ANYmal-B's world-x velocity over 1.25-1.62 m/s (native MuJoCo from 4 such starts: 1.49-1.63 m/s).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from manyquad.envs.perturbation_config import PerturbationConfig, with_terms
from manyquad.envs.perturbation_draws import world_seed_key
from manyquad.errors import ManyquadError
from manyquad.evaluation.native_mujoco import (
    Command,
    LoopSettings,
    MjcfRobot,
    NativeLoop,
    load_mjcf_robot,
)
from manyquad.policy.deploy import PolicyLayout, pd_gain_scale_from_metadata, policy_layout

if TYPE_CHECKING:
    from manyquad.robots.usd_reader import RobotAsset

SUMMARY_KEYS = (
    "forward_velocity",
    "heading_velocity",
    "falls",
    "tilt_deg",
    "heading_change_deg",
    "cpg_frequency_hz",
    "duty_factor",
)
"""What each side reports per robot (:func:`heading_velocity`; CPG frequency and duty factor: means over time and
legs)."""
TRACKING_KEYS = (
    "command",
    "forward_velocity_h",
    "lateral_velocity_h",
    "yaw_rate",
    "tracking_error",
    "yaw_rate_error",
)
"""What each side reports besides, under a velocity command (:func:`tracking_summary`)."""


def tracking_summary(command: np.ndarray, lin_vel_h: np.ndarray, yaw_rate: np.ndarray) -> dict[str, Any]:
    """:data:`TRACKING_KEYS` of one robot's control steps, as ``evaluation.tracking`` defines them (means over the
    steps, resets included): ``command`` (steps, 3) the command before each step, ``lin_vel_h`` (steps, 2) [m/s] and
    ``yaw_rate`` (steps,) [rad/s] measured over each; ``forward_velocity_h``, ``lateral_velocity_h`` [m/s] and
    ``yaw_rate`` [rad/s] are the measured means in the heading frame, ``command`` the mean command."""
    from manyquad.evaluation.tracking import step_errors  # here: the native-only path stays without torch and Warp

    linear_error, yaw_error = step_errors(command, lin_vel_h, yaw_rate)
    return {
        "command": [float(x) for x in np.mean(command, axis=0)],
        "forward_velocity_h": float(np.mean(lin_vel_h[:, 0])),
        "lateral_velocity_h": float(np.mean(lin_vel_h[:, 1])),
        "yaw_rate": float(np.mean(yaw_rate)),
        "tracking_error": float(np.mean(linear_error)),
        "yaw_rate_error": float(np.mean(yaw_error)),
    }


def heading_velocity(base_xy: np.ndarray, yaw: np.ndarray, done: np.ndarray, control_dt: float) -> float:
    """Mean velocity of the base along its heading [m/s]: per control step, its horizontal displacement projected
    on the direction of its yaw at the step's start, over ``control_dt`` [s]. Unlike the world-x velocity it does
    not depend on how far the robot drifted off the x axis, which the policy (no heading in its observation) does
    not control. ``base_xy`` (steps, 2) [m] and ``yaw`` (steps,) [rad] after each step (after a reset, if
    ``done``, whose steps are left out); each episode starts at the origin with yaw 0."""
    start_xy = np.vstack([np.zeros((1, 2)), base_xy[:-1]])
    start_yaw = np.concatenate([[0.0], yaw[:-1]])
    step = base_xy - start_xy
    along = (step[:, 0] * np.cos(start_yaw) + step[:, 1] * np.sin(start_yaw)) / control_dt
    kept = ~done.astype(bool)
    return float(np.mean(along[kept])) if kept.any() else 0.0


def episode_ends(fell: np.ndarray, episode_steps: int) -> np.ndarray:
    """Which control steps ended an episode (a fall, or the time-out ``episode_steps`` after the last reset), as
    the env decides them without spread time-outs."""
    done = np.zeros(len(fell), dtype=bool)
    length = 0
    for t, f in enumerate(fell):
        length += 1
        done[t] = bool(f) or length >= episode_steps
        length = 0 if done[t] else length
    return done


def native_series(loop: NativeLoop, seconds: float) -> dict[str, np.ndarray]:
    """``seconds`` [s] of control steps of the loop: each key of :meth:`NativeLoop.control_step` as an array
    (steps, ...), float64."""
    steps = [loop.control_step() for _ in range(max(1, round(seconds / loop.settings.control_dt)))]
    return {key: np.array([step[key] for step in steps], dtype=np.float64) for key in steps[0]}


def native_summary(series: dict[str, np.ndarray], control_dt: float, command: Command | None = None) -> dict[str, Any]:
    """The :data:`SUMMARY_KEYS` of :func:`native_series`' arrays, and with ``command`` the :data:`TRACKING_KEYS`."""
    summary = {
        "forward_velocity": float(np.mean(series["forward_velocity"])),
        "heading_velocity": heading_velocity(series["base_xy"], series["yaw"], series["done"], control_dt),
        "falls": int(np.sum(series["fell"])),
        "tilt_deg": math.degrees(float(np.mean(series["tilt"]))),
        "heading_change_deg": math.degrees(float(np.mean(np.abs(series["yaw"])))),
        "cpg_frequency_hz": float(np.mean(series["omega"]) / (2.0 * math.pi)),
        "duty_factor": float(np.mean(series["contact"])),
    }
    if command is not None:
        held = np.broadcast_to(np.asarray(command, dtype=np.float64), (len(series["yaw_rate"]), 3))
        summary |= tracking_summary(held, series["lin_vel_h"], series["yaw_rate"])
    return summary


def run_native(
    robot: MjcfRobot,
    asset: RobotAsset,
    onnx_path: str | Path,
    seconds: float,
    settings: LoopSettings,
    command: Command | None = None,
    seed_key: int | None = None,
) -> dict[str, Any]:
    """``seconds`` of the policy on one robot in native MuJoCo (module docstring), under ``command`` if given and
    ``settings.perturbations`` drawn with the robot's ``seed_key`` (``NativeLoop``); its summary
    (:func:`native_summary`)."""
    loop = NativeLoop(robot, asset, onnx_path, settings, command, seed_key)
    return native_summary(native_series(loop, seconds), settings.control_dt, command)


def env_summaries(
    checkpoint: str | Path,
    robots: Sequence[str],
    seconds: float,
    device: str = "cpu",
    command: Command | None = None,
    perturbations: PerturbationConfig | None = None,
) -> dict[str, dict[str, Any]]:
    """Our env for the checkpoint's policy: one env per robot, reset noise off, flat ground, under ``perturbations``
    (default: the checkpoint's); per robot the :data:`SUMMARY_KEYS` of ``evaluation.metrics``, and with ``command``
    (held by the env, as ``play --command``) the :data:`TRACKING_KEYS` of the env's own measures."""
    import torch

    from manyquad.evaluation.evaluate import evaluate
    from manyquad.evaluation.policy_env import make_policy_env
    from manyquad.policy.policy_file import load_policy_checkpoint
    from manyquad.sim.terrain_config import TerrainConfig

    _, cfg = load_policy_checkpoint(checkpoint, device)
    reset = dataclasses.replace(
        cfg.env.reset, yaw_range=0.0, joint_noise=0.0, random_phase=False, spread_time_outs=False
    )  # every episode the full length, as the native loop's (and evaluation_env_config's, which this replaces)
    overrides: dict[str, Any] = {} if perturbations is None else {"perturbations": perturbations}
    policy_env = make_policy_env(checkpoint, robots, device=device, reset=reset, terrain=TerrainConfig(), **overrides)
    if command is not None:
        policy_env.env.set_command(torch.as_tensor(command, dtype=torch.float32))
    result = evaluate(policy_env, seconds)
    rec, episode_steps = result.recording, policy_env.env_config.max_episode_length
    summaries = {}
    for row in result.rows:
        (env,) = rec.rows_of(row["robot"])
        done = episode_ends(rec.data["fell"][:, env], episode_steps)
        base_xy, yaw = rec.data["base_pos_w"][:, env, :2], rec.data["yaw_since_reset"][:, env]  # yaw at reset: 0
        summaries[row["robot"]] = {
            "forward_velocity": row["forward_velocity"],
            "heading_velocity": heading_velocity(base_xy, yaw, done, rec.control_dt),
            **{key: row[key] for key in ("falls", "tilt_deg", "heading_change_deg")},
            "cpg_frequency_hz": row["cpg_frequency_hz"]["mean"],
            "duty_factor": row["duty_factor"]["mean"],
        }
        if command is not None:
            measured = (rec.data[key][:, env] for key in ("command", "lin_vel_h", "yaw_rate"))
            summaries[row["robot"]] |= tracking_summary(*measured)
    return summaries


def check_onnx_policy(path: str | Path) -> PolicyLayout:
    """The layout of the ONNX policy ``path`` (what it observes); :class:`ManyquadError` (one line, naming the file)
    unless it is one that onnxruntime loads and the deployment controller drives (``deploy.policy_layout``)."""
    import onnxruntime

    path = Path(path)
    if not path.is_file():
        raise ManyquadError(f"{path}: no such ONNX file")
    try:
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for unreadable or invalid models
        raise ManyquadError(f"{path}: not an ONNX model onnxruntime can load: {str(exc).splitlines()[0]}") from None
    try:
        return policy_layout(session, path)
    except ValueError as exc:
        raise ManyquadError(str(exc)) from None


def onnx_pd_gain_scale(path: str | Path) -> dict[str, float]:
    """The PD gain factors the ONNX policy ``path`` (one :func:`check_onnx_policy` took) records
    (``deploy.PD_GAIN_SCALE_METADATA``; empty: the robot files' gains); :class:`ManyquadError` naming the file if a
    recorded factor is not a finite positive number."""
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    try:
        return pd_gain_scale_from_metadata(session.get_modelmeta().custom_metadata_map, source=str(path))
    except ValueError as exc:
        raise ManyquadError(str(exc)) from None


def check_command(policy: str | Path, layout: PolicyLayout, command: Command | None) -> None:
    """:class:`ManyquadError` naming the policy if it observes a velocity command and none is given, or is given
    one that it does not observe."""
    if layout.observes_command and command is None:
        raise ManyquadError(
            f"{policy}: the policy observes a velocity command (trained with [env.commands]); pass --command VX,VY,WZ"
            " (v_x [m/s], v_y [m/s], yaw rate [rad/s]), e.g. --command 0.5,0,0"
        )
    if command is not None and not layout.observes_command:
        raise ManyquadError(
            f"--command: {policy} observes no velocity command (trained without [env.commands]): it cannot follow one"
        )


def sim2sim(
    robots: Sequence[str],
    *,
    onnx: str | Path | None = None,
    checkpoint: str | Path | None = None,
    seconds: float = 20.0,
    mjcf_dir: str | Path | None = None,
    command: Command | None = None,
    perturb: Sequence[Mapping[str, Any]] = (),
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Per robot: ``native`` (MuJoCo) and ``env`` (ours; None without a checkpoint) summaries and the ratio
    ``velocity_ratio`` = native / ours of the forward velocity.

    ``onnx``: the policy (default: the checkpoint's actor, exported to a temporary file). ``checkpoint``: runs our
    env too, and gives the loop its settings (else ``EnvConfig``'s defaults, and the CPG and the PD gain factors the
    ONNX file records).
    ``mjcf_dir``: ``<robot>.xml`` files of ``manyquad export --mjcf`` (default: exported to a temporary folder
    first). ``command``: the velocity command both sides hold, required by a policy that observes one and refused
    by one that does not (:func:`check_command`); the summaries then hold the :data:`TRACKING_KEYS` too.
    ``perturb``: ``PerturbationConfig`` fields (``perturbation_config.perturbation_term``) that both sides apply
    (``native_perturbations``), every other term off: the checkpoint's ``[env.perturbations]`` trained it and is
    not evaluated.
    """
    from manyquad.envs.config import EnvConfig

    if onnx is None and checkpoint is None:
        raise ManyquadError("sim2sim needs --onnx or --checkpoint")
    say = progress or (lambda _: None)
    if checkpoint is not None:
        from manyquad.policy.policy_file import load_policy_checkpoint

        settings = LoopSettings.from_env_config(load_policy_checkpoint(checkpoint, "cpu")[1].env)
    policy_name = onnx if onnx is not None else checkpoint
    with tempfile.TemporaryDirectory(prefix="manyquad_sim2sim_") as tmp:
        if onnx is None:
            from manyquad.policy.export import export_onnx

            assert checkpoint is not None
            onnx = export_onnx(checkpoint, Path(tmp) / "policy.onnx")[0]
        assert policy_name is not None
        check_command(policy_name, check_onnx_policy(onnx), command)
        if checkpoint is None:  # the CPG, the gains and the frequency ceilings the ONNX file records
            recorded = onnx_pd_gain_scale(onnx)
            settings = dataclasses.replace(
                LoopSettings.from_env_config(EnvConfig()), cpg=None, pd_gain_scale=recorded, frequency_max_hz=None
            )
        # The nominal world and the named terms: a checkpoint's training perturbations are not evaluated (as in play)
        settings = dataclasses.replace(settings, perturbations=with_terms(PerturbationConfig(), perturb))
        # Given files are checked (joints, timestep) before anything runs; exported ones as they are written.
        native_robots = {name: _native_robot(name, mjcf_dir, Path(tmp), settings) for name in robots if mjcf_dir}
        ours: dict[str, dict[str, Any]] = {}
        if checkpoint is not None:
            start = time.perf_counter()
            ours = env_summaries(checkpoint, robots, seconds, command=command, perturbations=settings.perturbations)
            say(f"our env: {len(robots)} robot(s), {seconds:g} s each, in {time.perf_counter() - start:.0f} s")
        from manyquad.robots.usd_reader import robot_stem

        rows = []
        for name in robots:
            start = time.perf_counter()
            asset, robot = native_robots.get(name) or _native_robot(name, mjcf_dir, Path(tmp), settings)
            native = run_native(robot, asset, onnx, seconds, settings, command, world_seed_key(robot_stem(name), 0))
            rows.append(_row(name, native, ours.get(name)))
            say(f"{_progress_line(rows[-1])}; {seconds:g} s in {time.perf_counter() - start:.1f} s")
    return rows


def _native_robot(name: str, mjcf_dir: str | Path | None, tmp: Path, settings: LoopSettings) -> tuple[Any, MjcfRobot]:
    """The robot's asset (with the gains the policy was trained with) and its MJCF model, loaded and checked."""
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path
    from manyquad.sim.groups import scale_pd_gains

    asset = load_robot_usd(robot_usd_path(name))
    if name in settings.pd_gain_scale:
        asset = scale_pd_gains(asset, settings.pd_gain_scale[name])
    path = _mjcf_file(name, mjcf_dir, tmp, settings.physics_dt)
    return asset, load_mjcf_robot(path, asset.params.dof, settings.physics_dt)


def _mjcf_file(name: str, mjcf_dir: str | Path | None, tmp: Path, physics_dt: float) -> Path:
    """``mjcf_dir/<robot>.xml``, or without ``mjcf_dir`` the robot exported into ``tmp`` now."""
    from manyquad.robots.usd_reader import robot_stem

    if mjcf_dir is not None:
        return Path(mjcf_dir) / f"{robot_stem(name)}.xml"
    from manyquad.sim.mjcf_export import export_mjcf

    return export_mjcf(name, tmp / f"{robot_stem(name)}.xml", physics_dt=physics_dt)


def _row(name: str, native: dict[str, Any], env: dict[str, Any] | None) -> dict[str, Any]:
    ratio = None
    if env is not None and env["forward_velocity"] != 0.0:
        ratio = native["forward_velocity"] / env["forward_velocity"]
    return {"robot": name, "native": native, "env": env, "velocity_ratio": ratio}


def _progress_line(row: dict[str, Any]) -> str:
    native, env = row["native"], row["env"]
    text = f"{row['robot']}: native MuJoCo v_x {native['forward_velocity']:.3f} m/s, {native['falls']} falls"
    if "tracking_error" in native:
        text += f", err_v {native['tracking_error']:.3f} m/s, err_wz {native['yaw_rate_error']:.3f} rad/s"
    if env is not None:
        text += f" (ours {env['forward_velocity']:.3f} m/s, {env['falls']} falls"
        if "tracking_error" in env:
            text += f", err_v {env['tracking_error']:.3f} m/s, err_wz {env['yaw_rate_error']:.3f} rad/s"
        text += ")"
    return text
