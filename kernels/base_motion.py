"""What the base did over one control step, measured once per step for every reward and termination term.

:func:`snapshot_before_step` keeps the base's planar pose (x, y, yaw) and the leg joint velocities at the start of
the step; :func:`measure_base_motion` writes, after the physics, one row per world of named columns
(:data:`MOTION_LAYOUT`), which the term kernels (``reward_terms``, ``termination``) read by the column constants
below. A world whose state is not finite gets a row of zeros with ``finite = 0``.

Velocity commands live in the base's *heading frame*: the world frame turned by the base's yaw only (x forward
along the base's heading, y left, z up). The tracked velocities are the step's means (the base origin's
displacement over the step, in the heading frame of the step's middle, over the control period): the same
measure as the paper's forward progress, and free of the gait's within-step jitter.
"""

import warp as wp

from .base_state import base_quat, ground_height, quat_to_rpy, world_is_finite, wrap_to_pi

wp.set_module_options({"enable_backward": False})

MOTION_LAYOUT = (
    ("finite", 1),
    ("progress_x", 1),
    ("forward_velocity", 1),
    ("lin_vel_h", 2),
    ("yaw_rate", 1),
    ("lin_vel_z", 1),
    ("ang_vel_b", 3),
    ("rpy", 3),
    ("tilt", 1),
    ("power", 1),
    ("base_height", 1),
    ("base_clearance", 1),
)
"""(name, size) of each column block of the per-world motion row:

- ``finite``: 1 if the world's state is finite, else 0 (and every other column 0);
- ``progress_x``: the base origin's world-x displacement over the step [m] (the paper's forward progress);
- ``forward_velocity``: ``progress_x`` / control period [m/s];
- ``lin_vel_h``: the base origin's mean horizontal velocity over the step in the heading frame (v_x, v_y) [m/s];
- ``yaw_rate``: the mean yaw rate over the step [rad/s];
- ``lin_vel_z``: the base's vertical velocity (world z) at the end of the step [m/s];
- ``ang_vel_b``: the base's angular velocity in the base frame at the end of the step [rad/s];
- ``rpy``: roll, pitch, yaw (ZYX) at the end of the step [rad];
- ``tilt``: the angle between the base's z axis and the world's [rad];
- ``power``: ``tau . (q'_t - q'_{t-1})`` over the leg joints (the paper's energy term, before its |.|);
- ``base_height``: the base origin's height above the ground under it [m];
- ``base_clearance``: the base box's lowest corner above the ground under the box's centre [m].
"""


def _offsets() -> dict[str, int]:
    column, out = 0, {}
    for name, size in MOTION_LAYOUT:
        out[name] = column
        column += size
    return out


MOTION_COLUMN = _offsets()
"""Name -> first column in the motion row."""
MOTION_DIM = sum(size for _, size in MOTION_LAYOUT)
"""Columns in the motion row."""

M_FINITE = wp.constant(MOTION_COLUMN["finite"])
M_PROGRESS_X = wp.constant(MOTION_COLUMN["progress_x"])
M_FORWARD_VELOCITY = wp.constant(MOTION_COLUMN["forward_velocity"])
M_LIN_VEL_H = wp.constant(MOTION_COLUMN["lin_vel_h"])
M_YAW_RATE = wp.constant(MOTION_COLUMN["yaw_rate"])
M_LIN_VEL_Z = wp.constant(MOTION_COLUMN["lin_vel_z"])
M_ANG_VEL_B = wp.constant(MOTION_COLUMN["ang_vel_b"])
M_RPY = wp.constant(MOTION_COLUMN["rpy"])
M_TILT = wp.constant(MOTION_COLUMN["tilt"])
M_POWER = wp.constant(MOTION_COLUMN["power"])
M_BASE_HEIGHT = wp.constant(MOTION_COLUMN["base_height"])
M_BASE_CLEARANCE = wp.constant(MOTION_COLUMN["base_clearance"])
M_DIM = wp.constant(MOTION_DIM)


@wp.kernel
def snapshot_before_step(
    # Model:
    qd_index: wp.array2d[int],
    # Data in:
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    # Data out:
    base_pose_out: wp.array[wp.vec3],
    joint_qd_prev_out: wp.array2d[float],
):
    """Keep the base's planar pose (world x [m], world y [m], yaw [rad]) and the leg joint velocities [rad/s]
    from the start of the control step."""
    w = wp.tid()
    yaw = quat_to_rpy(base_quat(joint_q_in, w))[2]
    base_pose_out[w] = wp.vec3(joint_q_in[w, 0], joint_q_in[w, 1], yaw)
    for j in range(qd_index.shape[1]):
        joint_qd_prev_out[w, j] = joint_qd_in[w, qd_index[w, j]]


@wp.func
def heading_frame_velocity(dx: float, dy: float, heading: float, dt: float) -> wp.vec2:
    """The world displacement (dx, dy) [m] over ``dt`` [s] as a velocity in the frame turned by ``heading`` [rad]:
    ``R(-heading) (dx, dy) / dt`` [m/s]."""
    c = wp.cos(heading)
    s = wp.sin(heading)
    return wp.vec2(c * dx + s * dy, -s * dx + c * dy) / dt


@wp.func
def base_box_clearance(box: wp.transform, half: wp.vec3) -> float:
    """World z [m] of the lowest corner of the box with pose ``box`` and half extents ``half`` [m]: its centre's z
    minus its vertical half-extent."""
    lowest = wp.transform_get_translation(box)[2]
    rot = wp.transform_get_rotation(box)
    for i in range(3):
        axis = wp.vec3(0.0)
        axis[i] = 1.0
        lowest -= wp.abs(wp.quat_rotate(rot, axis)[2]) * half[i]
    return lowest


@wp.kernel
def measure_base_motion(
    # Model:
    qd_index: wp.array2d[int],
    base_body: wp.array[int],
    base_shape: wp.array[int],
    shape_transform: wp.array[wp.transform],
    shape_scale: wp.array[wp.vec3],
    ground_heights: wp.array2d[float],
    ground_origin_x: float,
    ground_origin_y: float,
    ground_spacing: float,
    control_dt: float,
    # Data in:
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    joint_f_in: wp.array2d[float],
    body_q_in: wp.array[wp.transform],
    base_pose_in: wp.array[wp.vec3],
    joint_qd_prev_in: wp.array2d[float],
    # Data out:
    motion_out: wp.array2d[float],
):
    """One row of :data:`MOTION_LAYOUT` per world after the step's physics (``base_pose_in``, ``joint_qd_prev_in``:
    :func:`snapshot_before_step`'s). Heights are above the ground under the base origin (resp. the box centre):
    ``ground_height`` of the grid ``ground_heights`` with its origin and spacing [m]. Launch with
    ``dim = world_count``."""
    w = wp.tid()
    if not world_is_finite(joint_q_in, joint_qd_in, w):
        for i in range(M_DIM):
            motion_out[w, i] = 0.0
        return
    q = base_quat(joint_q_in, w)
    start = base_pose_in[w]
    dx = joint_q_in[w, 0] - start[0]
    dy = joint_q_in[w, 1] - start[1]
    rpy = quat_to_rpy(q)
    turned = wrap_to_pi(rpy[2] - start[2])
    v_h = heading_frame_velocity(dx, dy, start[2] + 0.5 * turned, control_dt)
    om = wp.quat_rotate_inv(q, wp.vec3(joint_qd_in[w, 3], joint_qd_in[w, 4], joint_qd_in[w, 5]))
    up = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
    power = float(0.0)
    for j in range(qd_index.shape[1]):
        dof = qd_index[w, j]
        power += joint_f_in[w, dof] * (joint_qd_in[w, dof] - joint_qd_prev_in[w, j])
    box = body_q_in[base_body[w]] * shape_transform[base_shape[w]]
    centre = wp.transform_get_translation(box)
    clearance = base_box_clearance(box, shape_scale[base_shape[w]])
    clearance -= ground_height(ground_heights, ground_origin_x, ground_origin_y, ground_spacing, centre[0], centre[1])
    base_height = joint_q_in[w, 2] - ground_height(
        ground_heights, ground_origin_x, ground_origin_y, ground_spacing, joint_q_in[w, 0], joint_q_in[w, 1]
    )

    motion_out[w, M_FINITE] = 1.0
    motion_out[w, M_PROGRESS_X] = dx
    motion_out[w, M_FORWARD_VELOCITY] = dx / control_dt
    motion_out[w, M_LIN_VEL_H] = v_h[0]
    motion_out[w, M_LIN_VEL_H + 1] = v_h[1]
    motion_out[w, M_YAW_RATE] = turned / control_dt
    motion_out[w, M_LIN_VEL_Z] = joint_qd_in[w, 2]
    for k in range(3):
        motion_out[w, M_ANG_VEL_B + k] = om[k]
        motion_out[w, M_RPY + k] = rpy[k]
    motion_out[w, M_TILT] = wp.acos(wp.clamp(up[2], -1.0, 1.0))
    motion_out[w, M_POWER] = power
    motion_out[w, M_BASE_HEIGHT] = base_height
    motion_out[w, M_BASE_CLEARANCE] = clearance
