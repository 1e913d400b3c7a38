"""Velocity commands: per env (v_x [m/s], v_y [m/s], yaw rate [rad/s]) in the base's heading frame (not in the paper).

Each env draws a new command when its episode starts and then every ``resample_steps`` control steps; with
probability ``zero_fraction`` the draw is the zero command (stand, or step in place), else each component is
uniform in its range. The draws are seeded like the resets' (``reset_done_worlds``): the run's seed, the world's
key (its robot and index among that robot's envs) and the step counter, with an offset of their own, so turning
commands on leaves the resets' draws as they were. While ``hold`` is set, nothing is drawn: the commands stay as
written from outside (``ManyQuadrupedEnv.set_command``).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

COMMAND_DIM = 3
"""(v_x, v_y, yaw rate) per env."""
COMMAND_STREAM = wp.constant(7368787)
"""Offset of the commands' random stream from the resets' (a prime; any value unlike the resets' works)."""


@wp.func
def is_zero_command(command: wp.array2d[float], w: int) -> bool:
    """World ``w``'s command is exactly (0, 0, 0): the zero command (stand, or step in place)."""
    return command[w, 0] == 0.0 and command[w, 1] == 0.0 and command[w, 2] == 0.0


@wp.func
def draw_command(rng: wp.uint32, zero_fraction: float, lin_x: wp.vec2, lin_y: wp.vec2, yaw_rate: wp.vec2) -> wp.vec3:
    """The zero command with probability ``zero_fraction``, else uniform in [lo, hi] per component (ranges as
    (lo, hi) vectors). Draws four numbers from ``rng`` in either case (the stream does not depend on the outcome)."""
    zero = wp.randf(rng) < zero_fraction
    c = wp.vec3(
        lin_x[0] + (lin_x[1] - lin_x[0]) * wp.randf(rng),
        lin_y[0] + (lin_y[1] - lin_y[0]) * wp.randf(rng),
        yaw_rate[0] + (yaw_rate[1] - yaw_rate[0]) * wp.randf(rng),
    )
    if zero:
        return wp.vec3(0.0)
    return c


@wp.kernel
def resample_commands(
    # Model:
    seed: int,
    resample_steps: int,
    zero_fraction: float,
    lin_vel_x_range: wp.vec2,
    lin_vel_y_range: wp.vec2,
    yaw_rate_range: wp.vec2,
    # Data in:
    world_seed_key: wp.array[int],
    done_in: wp.array[int],
    rng_counter: wp.array[int],
    hold: wp.array[int],
    # Data in/out:
    steps_left: wp.array[int],
    # Data out:
    command_out: wp.array2d[float],
):
    """Draw a new command (:func:`draw_command`) for each env that was just reset (``done_in``) or whose
    ``steps_left`` ran out, and restart its count at ``resample_steps``; count the others down. Nothing while
    ``hold[0]`` is set. Launch with ``dim = world_count``, after the step's resets."""
    w = wp.tid()
    if hold[0] != 0:
        return
    left = steps_left[w] - 1
    if done_in[w] == 0 and left > 0:
        steps_left[w] = left
        return
    rng = wp.rand_init(seed, world_seed_key[w] + rng_counter[0] * 104729 + COMMAND_STREAM)
    c = draw_command(rng, zero_fraction, lin_vel_x_range, lin_vel_y_range, yaw_rate_range)
    for k in range(3):
        command_out[w, k] = c[k]
    steps_left[w] = resample_steps
