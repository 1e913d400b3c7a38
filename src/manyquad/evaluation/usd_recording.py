"""``manyquad record``: a policy rollout as a time-sampled USD animation (any USD viewer plays it).

Newton's ``ViewerUSD`` writes it: one prototype Gprim per collision shape kind (Cube, Capsule, Sphere; the ground
as a mesh) and, per shape, an instance prim whose ``xformOp:translate`` / ``orient`` / ``scale`` carry one time
sample per frame. The stage's ``timeCodesPerSecond`` is the frame rate, ``startTimeCode`` 0 (the initial pose) and
``endTimeCode`` the last frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from manyquad.evaluation.policy_env import PolicyEnv, make_policy_env, run_policy
from manyquad.files import atomic_output


@dataclass(frozen=True)
class UsdRecordingInfo:
    """What was written."""

    path: Path
    frames: int
    """Time samples per animated attribute (the initial pose included)."""
    fps: int
    seconds: float


def check_usd_fps(fps: int, control_dt: float) -> int:
    """The control rate [Hz], once ``fps`` is known to divide it (a USD frame is a control step's state)."""
    control_rate = round(1.0 / control_dt)
    if fps < 1 or control_rate % fps:
        divisors = ", ".join(str(d) for d in range(control_rate, 0, -1) if control_rate % d == 0)
        raise ValueError(
            f"--fps {fps}: a USD animation's rate must divide the control rate {control_rate} Hz ({divisors})"
        )
    return control_rate


def record_usd(policy_env: PolicyEnv, out_path: str | Path, seconds: float, fps: int = 50) -> UsdRecordingInfo:
    """Run the policy for ``seconds`` and write the first topology group's bodies at ``fps`` frames per second.

    ``fps`` must divide the control rate (100 Hz: 100, 50, 25, 20, ...).
    """
    import newton

    env = policy_env.env
    control_rate = check_usd_fps(fps, policy_env.env_config.control_dt)
    if len(env.groups) != 1:
        raise ValueError("record one robot (or robots of one topology group) per file")
    group = env.groups[0]
    stride = control_rate // fps
    steps = max(stride, round(seconds * control_rate) // stride * stride)
    out_path = Path(out_path)
    frames = 0
    with atomic_output(out_path) as tmp:
        viewer = newton.viewer.ViewerUSD(str(tmp), fps=fps, up_axis="Z", num_frames=None)
        viewer.set_model(group.model)

        def log_frame(step: int) -> None:
            nonlocal frames
            viewer.begin_frame(step * policy_env.env_config.control_dt)
            viewer.log_state(group.state_0)
            viewer.end_frame()
            frames += 1

        log_frame(0)
        run_policy(policy_env, steps, after_step=lambda i, _: log_frame(i + 1) if (i + 1) % stride == 0 else None)
        viewer.stage.SetEndTimeCode(frames - 1)
        viewer.close()
    return UsdRecordingInfo(path=out_path, frames=frames, fps=fps, seconds=steps / control_rate)


def record_checkpoint(
    checkpoint: str | Path, robot: str, out_path: str | Path, seconds: float, fps: int = 50, device: str = "cpu"
) -> UsdRecordingInfo:
    """The ``record`` command: one robot, one env, the checkpoint's policy."""
    return record_usd(make_policy_env(checkpoint, [robot], device=device), out_path, seconds, fps)
