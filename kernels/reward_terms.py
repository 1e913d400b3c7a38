"""Reward terms of the env, one small kernel each, and the kernel that sums them.

Every term kernel writes ``weight * value`` into its own column of the per-env ``reward_terms`` rows; each term is
declared once, in ``manyquad.envs.rewards.REWARD_TERMS`` (its name, this kernel, the inputs it reads between
``(weight, column)`` and ``reward_terms_out``, its default weight), whose order gives the columns. The env launches
only the terms whose weight is positive (the other columns stay 0) and then :func:`sum_reward_terms`. Values are
signed: rewards positive, penalties negative, so the weights (``[env.reward]`` in a TOML config, ``RewardConfig``)
are all >= 0. Launch every kernel with ``dim = world_count``. The motion row is
``base_motion.measure_base_motion``'s; commands are (v_x [m/s], v_y [m/s], yaw rate [rad/s]) in the heading frame.

The paper's reward is ``forward + orientation + energy`` with its weights, the others at 0; summed in column order it
is the paper's float32 total bit for bit (``tests/test_env_paper_bit_equal.py``).
"""

import warp as wp

from .base_motion import M_ANG_VEL_B, M_FINITE, M_LIN_VEL_H, M_LIN_VEL_Z, M_POWER, M_PROGRESS_X, M_RPY, M_YAW_RATE
from .base_state import wrap_to_pi

wp.set_module_options({"enable_backward": False})

# ----------------------------------------------------------------------------------------------
# The terms' mathematics


@wp.func
def forward_progress(progress_x: float, forward_max: float) -> float:
    """``min(dx, forward_max)``: the base's world-x progress over the step [m], capped at ``v_max dt`` [m]."""
    return wp.min(progress_x, forward_max)


@wp.func
def overspeed_progress(progress_x: float, forward_max: float) -> float:
    """``max(dx - forward_max, 0)``: the step's world-x progress beyond ``v_max dt`` [m]."""
    return wp.max(progress_x - forward_max, 0.0)


@wp.func
def orientation_error(rpy: wp.vec3, rpy_at_reset: wp.vec3) -> float:
    """``|rpy - rpy_at_reset|`` [rad] (Euclidean; the yaw difference wrapped to [-pi, pi])."""
    d = rpy - rpy_at_reset
    return wp.length(wp.vec3(d[0], d[1], wrap_to_pi(d[2])))


@wp.func
def tracking_kernel(error_sq: float, sigma: float) -> float:
    """``exp(-error_sq / sigma)``: 1 on the command, 1/e at a squared error of ``sigma``."""
    return wp.exp(-error_sq / sigma)


@wp.func
def lin_vel_error(motion: wp.array2d[float], command: wp.array2d[float], w: int) -> wp.vec2:
    """``v_xy - c_xy`` [m/s] of world ``w``: its step's mean horizontal velocity against its command, heading frame."""
    return wp.vec2(motion[w, M_LIN_VEL_H] - command[w, 0], motion[w, M_LIN_VEL_H + 1] - command[w, 1])


@wp.func
def yaw_rate_error(motion: wp.array2d[float], command: wp.array2d[float], w: int) -> float:
    """``yaw_rate - c_yaw`` [rad/s] of world ``w``: its step's mean yaw rate against its command."""
    return motion[w, M_YAW_RATE] - command[w, 2]


@wp.func
def progress_along_command(velocity: wp.vec2, command: wp.vec2, dt: float) -> float:
    """``min(v . c / |c|, |c|) dt``: the step's progress along the command's direction, capped at the command's
    own progress; 0 for a zero command (it has no direction). The paper's forward term with the command in place
    of world x at v_max."""
    speed = wp.length(command)
    if speed == 0.0:
        return 0.0
    return wp.min(wp.dot(velocity, command) / speed, speed) * dt


# ----------------------------------------------------------------------------------------------
# One kernel per term


@wp.kernel
def forward_term(
    weight: float,
    column: int,
    forward_max: float,
    # Data in:
    motion_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``forward``: ``weight * min(dx, forward_max)`` (the paper's; ``forward_max = v_max dt`` [m])."""
    w = wp.tid()
    reward_terms_out[w, column] = weight * forward_progress(motion_in[w, M_PROGRESS_X], forward_max)


@wp.kernel
def overspeed_term(
    weight: float,
    column: int,
    forward_max: float,
    # Data in:
    motion_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``overspeed``: ``-weight * max(dx - forward_max, 0)``, the progress beyond ``v_max dt`` as a penalty (with
    ``forward``'s weight the reward falls as fast above v_max as it rose below it)."""
    w = wp.tid()
    reward_terms_out[w, column] = weight * -overspeed_progress(motion_in[w, M_PROGRESS_X], forward_max)


@wp.kernel
def orientation_term(
    weight: float,
    column: int,
    # Data in:
    motion_in: wp.array2d[float],
    rpy_at_reset_in: wp.array[wp.vec3],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``orientation``: ``-weight * |rpy - rpy_at_reset|`` (the paper's; it penalizes any turn since the reset)."""
    w = wp.tid()
    rpy = wp.vec3(motion_in[w, M_RPY], motion_in[w, M_RPY + 1], motion_in[w, M_RPY + 2])
    reward_terms_out[w, column] = weight * -orientation_error(rpy, rpy_at_reset_in[w])


@wp.kernel
def energy_term(
    weight: float,
    column: int,
    # Data in:
    motion_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``energy``: ``-weight * |tau . (q'_t - q'_{t-1})|`` over the leg joints (the paper's)."""
    w = wp.tid()
    reward_terms_out[w, column] = weight * -wp.abs(motion_in[w, M_POWER])


@wp.kernel
def lin_vel_tracking_term(
    weight: float,
    column: int,
    sigma: float,
    # Data in:
    motion_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``lin_vel_tracking``: ``weight * exp(-|v_xy - c_xy|^2 / sigma)``, the step's mean horizontal velocity against
    the command in the heading frame (``sigma`` [m^2/s^2])."""
    w = wp.tid()
    e = lin_vel_error(motion_in, command_in, w)
    reward_terms_out[w, column] = weight * tracking_kernel(wp.dot(e, e), sigma)


@wp.kernel
def yaw_rate_tracking_term(
    weight: float,
    column: int,
    sigma: float,
    # Data in:
    motion_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``yaw_rate_tracking``: ``weight * exp(-(yaw_rate - c_yaw)^2 / sigma)`` (``sigma`` [rad^2/s^2])."""
    w = wp.tid()
    e = yaw_rate_error(motion_in, command_in, w)
    reward_terms_out[w, column] = weight * tracking_kernel(e * e, sigma)


@wp.kernel
def roll_pitch_term(
    weight: float,
    column: int,
    # Data in:
    motion_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``roll_pitch``: ``-weight * |(roll, pitch)|`` [rad]: the paper's orientation penalty without its yaw, for
    commands that turn the base."""
    w = wp.tid()
    tilt = wp.length(wp.vec2(motion_in[w, M_RPY], motion_in[w, M_RPY + 1]))
    reward_terms_out[w, column] = weight * -tilt


@wp.kernel
def lin_vel_z_term(
    weight: float,
    column: int,
    # Data in:
    motion_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``lin_vel_z``: ``-weight * v_z^2`` [m^2/s^2]: the base bouncing."""
    w = wp.tid()
    vz = motion_in[w, M_LIN_VEL_Z]
    reward_terms_out[w, column] = weight * -(vz * vz)


@wp.kernel
def ang_vel_xy_term(
    weight: float,
    column: int,
    # Data in:
    motion_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``ang_vel_xy``: ``-weight * (omega_x^2 + omega_y^2)`` in the base frame [rad^2/s^2]: the base rocking."""
    w = wp.tid()
    wx = motion_in[w, M_ANG_VEL_B]
    wy = motion_in[w, M_ANG_VEL_B + 1]
    reward_terms_out[w, column] = weight * -(wx * wx + wy * wy)


@wp.kernel
def lin_vel_progress_term(
    weight: float,
    column: int,
    dt: float,
    # Data in:
    motion_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``lin_vel_progress``: ``weight * min(v_xy . c_xy / |c_xy|, |c_xy|) dt`` [m], the step's mean horizontal
    velocity along the command in the heading frame (``dt`` the control step [s])."""
    w = wp.tid()
    v = wp.vec2(motion_in[w, M_LIN_VEL_H], motion_in[w, M_LIN_VEL_H + 1])
    c = wp.vec2(command_in[w, 0], command_in[w, 1])
    reward_terms_out[w, column] = weight * progress_along_command(v, c, dt)


@wp.kernel
def yaw_rate_progress_term(
    weight: float,
    column: int,
    dt: float,
    # Data in:
    motion_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``yaw_rate_progress``: ``weight * min(yaw_rate sign(c_yaw), |c_yaw|) dt`` [rad], the turn made in the
    commanded sense, capped at the command's; 0 for no yaw command."""
    w = wp.tid()
    v = wp.vec2(motion_in[w, M_YAW_RATE], 0.0)
    c = wp.vec2(command_in[w, 2], 0.0)
    reward_terms_out[w, column] = weight * progress_along_command(v, c, dt)


@wp.kernel
def lin_vel_abs_error_term(
    weight: float,
    column: int,
    dt: float,
    # Data in:
    motion_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``lin_vel_abs_error``: ``-weight * |v_xy - c_xy| dt`` [m], the linear tracking error as a cost. Its slope does
    not vanish at the command, where the tracking kernel's does (a 0.06 m/s drift under the zero command costs
    that kernel 2 % of its pay)."""
    w = wp.tid()
    reward_terms_out[w, column] = weight * -wp.length(lin_vel_error(motion_in, command_in, w)) * dt


@wp.kernel
def yaw_rate_abs_error_term(
    weight: float,
    column: int,
    dt: float,
    # Data in:
    motion_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``yaw_rate_abs_error``: ``-weight * |yaw_rate - c_yaw| dt`` [rad], the yaw-rate tracking error as a cost."""
    w = wp.tid()
    reward_terms_out[w, column] = weight * -wp.abs(yaw_rate_error(motion_in, command_in, w)) * dt


# ----------------------------------------------------------------------------------------------
# The total


@wp.kernel
def sum_reward_terms(
    only_positive_total: int,
    # Data in:
    motion_in: wp.array2d[float],
    # Data in/out:
    reward_terms: wp.array2d[float],
    # Data out:
    reward_out: wp.array[float],
):
    """``reward = sum of the term columns`` in column order, clipped at 0 from below if ``only_positive_total``
    (the columns are not). A world whose state is not finite earns 0, and its columns are zeroed."""
    w = wp.tid()
    if motion_in[w, M_FINITE] == 0.0:
        for c in range(reward_terms.shape[1]):
            reward_terms[w, c] = 0.0
        reward_out[w] = 0.0
        return
    total = float(0.0)
    for c in range(reward_terms.shape[1]):
        total += reward_terms[w, c]
    if only_positive_total != 0:
        total = wp.max(total, 0.0)
    reward_out[w] = total
