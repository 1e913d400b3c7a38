"""The base's pose and the ground under it, as Warp functions shared by the env's kernels.

Newton layouts: ``joint_q`` per world is [px, py, pz, qx, qy, qz, qw, joints...] (base origin, quaternion xyzw),
``joint_qd`` is [v_com (world), omega (world), joints...].
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def quat_to_rpy(q: wp.quat) -> wp.vec3:
    """Roll, pitch, yaw [rad] (ZYX Euler angles) of an xyzw quaternion."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    roll = wp.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = wp.asin(wp.clamp(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = wp.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return wp.vec3(roll, pitch, yaw)


@wp.func
def wrap_to_pi(a: float) -> float:
    return wp.atan2(wp.sin(a), wp.cos(a))


@wp.func
def base_quat(joint_q: wp.array2d[float], w: int) -> wp.quat:
    return wp.normalize(wp.quat(joint_q[w, 3], joint_q[w, 4], joint_q[w, 5], joint_q[w, 6]))


@wp.func
def ground_height(
    heights: wp.array2d[float], origin_x: float, origin_y: float, spacing: float, x: float, y: float
) -> float:
    """Ground height [m] under the point (x, y) [m]: bilinear in the grid ``heights`` (rows = y, cols = x),
    whose entry [i, j] lies at (origin_x + j spacing, origin_y + i spacing) [m]; 0 outside the grid."""
    fx = (x - origin_x) / spacing
    fy = (y - origin_y) / spacing
    rows = heights.shape[0]
    cols = heights.shape[1]
    if fx < 0.0 or fy < 0.0 or fx > float(cols - 1) or fy > float(rows - 1):
        return 0.0
    j0 = wp.min(int(wp.floor(fx)), cols - 1)
    i0 = wp.min(int(wp.floor(fy)), rows - 1)
    j1 = wp.min(j0 + 1, cols - 1)
    i1 = wp.min(i0 + 1, rows - 1)
    u = wp.clamp(fx - float(j0), 0.0, 1.0)
    v = wp.clamp(fy - float(i0), 0.0, 1.0)
    top = heights[i0, j0] * (1.0 - u) + heights[i0, j1] * u
    bottom = heights[i1, j0] * (1.0 - u) + heights[i1, j1] * u
    return top * (1.0 - v) + bottom * v


@wp.kernel
def sample_ground_height(
    # Model:
    heights: wp.array2d[float],
    origin_x: float,
    origin_y: float,
    spacing: float,
    # Data in:
    points_in: wp.array[wp.vec2],
    # Data out:
    height_out: wp.array[float],
):
    """:func:`ground_height` [m] under each point (x, y) [m] (tests and tools)."""
    i = wp.tid()
    p = points_in[i]
    height_out[i] = ground_height(heights, origin_x, origin_y, spacing, p[0], p[1])


@wp.func
def world_is_finite(joint_q: wp.array2d[float], joint_qd: wp.array2d[float], w: int) -> bool:
    # A sum is non-finite if any term is (inf - inf = nan): one branch-free pass per array.
    total = float(0.0)  # float(): a dynamic variable, mutated in the loop below
    for i in range(joint_q.shape[1]):
        total += joint_q[w, i] * 0.0
    for i in range(joint_qd.shape[1]):
        total += joint_qd[w, i] * 0.0
    return wp.isfinite(total)


@wp.func
def yaw_since_reset(joint_q: wp.array2d[float], rpy_at_reset: wp.array[wp.vec3], w: int) -> float:
    """The base's yaw turned since world ``w``'s reset [rad], wrapped to [-pi, pi]."""
    return wrap_to_pi(quat_to_rpy(base_quat(joint_q, w))[2] - rpy_at_reset[w][2])
