"""Per-control-step kernels of the environment: snapshot, reward and termination, reset, observation.

All kernels are launched per topology group with ``dim = world_count`` (one thread per world) and
write their per-env results into rows of the env's global buffers (views of the group's rows).
Newton layouts: ``joint_q`` per world is [px, py, pz, qx, qy, qz, qw, joints...] (base origin,
quaternion xyzw), ``joint_qd`` is [v_com (world), omega (world), joints...]; ``body_q`` holds
body-origin transforms in the world frame.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

OBS_VERSION = 2
"""Bump when the observation's layout or scaling changes: checkpoints record it, and loading checks it."""
OBS_DIM = 53
"""Observation size, the same for every robot; layout in :data:`OBS_LAYOUT`."""
OBS_LAYOUT = (
    ("projected_gravity_b", 3),
    ("root_lin_vel_b", 3),
    ("root_ang_vel_b", 3),
    ("foot_contact", 4),
    ("foot_pos_b", 12),
    ("previous_action", 8),
    ("cpg_r", 4),
    ("cpg_dr", 4),
    ("cpg_cos_theta", 4),
    ("cpg_sin_theta", 4),
    ("cpg_omega", 4),
)
"""(name, size) of each observation block, in order: gravity and velocities in the base frame [-, m/s,
rad/s], foot contacts (0/1), foot positions in the base frame [m], the previous raw action, the CPG
amplitudes r, their rates r' times :data:`OBS_SCALE_DR` [s], the phases as (cos, sin), the phase rates
omega times :data:`OBS_SCALE_OMEGA` [s/rad]."""

HEADING_OBS_DIM = 2
"""Appended after :data:`OBS_LAYOUT` when the env observes its heading (``EnvConfig.observe_heading``; our
addition, not the paper's): the yaw turned since the episode's reset, as (cos, sin). Without it the policy
cannot see that it turns, while the reward pays progress along the world x axis."""

OBS_SCALE_DR = 0.01
"""r' reaches about 100 /s after a full amplitude command step (a = 150): scaled to order 1."""
OBS_SCALE_OMEGA = 1.0 / (2.0 * 3.141592653589793 * 5.0)
"""omega spans [0, 2 pi 5 Hz]: scaled to [0, 1]."""

# Reward terms, in the order of the per-env ``reward_terms`` rows.
REWARD_TERMS = ("forward", "orientation", "energy", "action_bound", "action_rate")
"""The last two are written by ``action_terms.action_penalty`` (zero when their weights are)."""

# Why an episode ended, in the per-env ``done_reason`` (0 while running).
DONE_NONE = wp.constant(0)
DONE_TIME_OUT = wp.constant(1)
DONE_LOW = wp.constant(2)
DONE_TILT = wp.constant(3)
DONE_BASE_CONTACT = wp.constant(4)
DONE_NAN = wp.constant(5)

LEGS = wp.constant(4)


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


@wp.kernel
def snapshot_before_step(
    # Model:
    qd_index: wp.array2d[int],
    # Data in:
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    # Data out:
    base_x_out: wp.array[float],
    joint_qd_prev_out: wp.array2d[float],
):
    """Keep the base's world x [m] and the leg joint velocities [rad/s] from the start of the control step."""
    w = wp.tid()
    base_x_out[w] = joint_q_in[w, 0]
    for j in range(qd_index.shape[1]):
        joint_qd_prev_out[w, j] = joint_qd_in[w, qd_index[w, j]]


@wp.kernel
def evaluate_step(
    # Model:
    qd_index: wp.array2d[int],
    nominal_height: wp.array[float],
    base_body: wp.array[int],
    base_shape: wp.array[int],
    shape_transform: wp.array[wp.transform],
    shape_scale: wp.array[wp.vec3],
    ground_heights: wp.array2d[float],
    ground_origin_x: float,
    ground_origin_y: float,
    ground_spacing: float,
    time_out_length: wp.array[int],
    forward_max: float,
    forward_weight: float,
    orientation_weight: float,
    energy_weight: float,
    only_positive_total: int,
    min_height_fraction: float,
    max_tilt: float,
    base_contact_height: float,
    control_dt: float,
    # Data in:
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    joint_f_in: wp.array2d[float],
    body_q_in: wp.array[wp.transform],
    base_x_in: wp.array[float],
    joint_qd_prev_in: wp.array2d[float],
    rpy_at_reset_in: wp.array[wp.vec3],
    action_penalty_in: wp.array[float],
    # Data in/out:
    episode_length: wp.array[int],
    nan_count: wp.array[int],
    # Data out:
    reward_out: wp.array[float],
    reward_terms_out: wp.array2d[float],
    done_out: wp.array[int],
    time_out_out: wp.array[int],
    done_reason_out: wp.array[int],
    metrics_out: wp.array2d[float],
):
    """Reward, termination and time-out of one control step (DESIGN.md).

    ``reward = w_f min(dx, forward_max) - w_o |rpy - rpy_at_reset| - w_e |tau . (q'_t - q'_{t-1})| - p_a``, with
    ``dx`` the base's world-x progress over the step [m], the yaw difference wrapped to [-pi, pi] and ``p_a`` the
    step's action penalty (``action_penalty_in``, from ``action_terms.action_penalty``; zeros for the paper's);
    clipped at 0 from below if ``only_positive_total`` (the terms in ``reward_terms_out`` are not).
    The episode times out after ``time_out_length`` control steps (per env: see :func:`reset_done_worlds`).
    A fall: base below ``min_height_fraction`` of its nominal height, tilt above ``max_tilt`` [rad], or the
    base box's lowest corner below ``base_contact_height`` [m]. Heights are above the ground under the base
    origin (resp. the box centre): :func:`ground_height` of the grid ``ground_heights`` with its origin and
    spacing [m]. A non-finite state counts in ``nan_count``,
    ends the episode and earns no reward. ``metrics_out`` rows: forward velocity dx / control_dt [m/s], tilt
    [rad].
    """
    w = wp.tid()
    length = episode_length[w] + 1
    episode_length[w] = length
    time_out = length >= time_out_length[w]
    if not world_is_finite(joint_q_in, joint_qd_in, w):
        wp.atomic_add(nan_count, 0, 1)
        reward_out[w] = 0.0
        for k in range(3):
            reward_terms_out[w, k] = 0.0
        done_out[w] = 1
        time_out_out[w] = 0
        done_reason_out[w] = DONE_NAN
        metrics_out[w, 0] = 0.0
        metrics_out[w, 1] = 0.0
        return

    q = base_quat(joint_q_in, w)
    dx = joint_q_in[w, 0] - base_x_in[w]
    forward = wp.min(dx, forward_max)
    rpy = quat_to_rpy(q)
    d = rpy - rpy_at_reset_in[w]
    orientation = wp.length(wp.vec3(d[0], d[1], wrap_to_pi(d[2])))
    power = float(0.0)
    for j in range(qd_index.shape[1]):
        dof = qd_index[w, j]
        power += joint_f_in[w, dof] * (joint_qd_in[w, dof] - joint_qd_prev_in[w, j])
    energy = wp.abs(power)
    reward_terms_out[w, 0] = forward_weight * forward
    reward_terms_out[w, 1] = -orientation_weight * orientation
    reward_terms_out[w, 2] = -energy_weight * energy
    total = forward_weight * forward - orientation_weight * orientation - energy_weight * energy
    total = total - action_penalty_in[w]
    if only_positive_total != 0:
        total = wp.max(total, 0.0)
    reward_out[w] = total

    # Falls, relative to the robot's size.
    up = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))
    tilt = wp.acos(wp.clamp(up[2], -1.0, 1.0))
    metrics_out[w, 0] = dx / control_dt
    metrics_out[w, 1] = tilt
    box = body_q_in[base_body[w]] * shape_transform[base_shape[w]]
    half = shape_scale[base_shape[w]]
    lowest = wp.transform_get_translation(box)[2]
    rot = wp.transform_get_rotation(box)
    for i in range(3):
        axis = wp.vec3(0.0)
        axis[i] = 1.0
        lowest -= wp.abs(wp.quat_rotate(rot, axis)[2]) * half[i]
    centre = wp.transform_get_translation(box)
    lowest -= ground_height(ground_heights, ground_origin_x, ground_origin_y, ground_spacing, centre[0], centre[1])
    base_height = joint_q_in[w, 2] - ground_height(
        ground_heights, ground_origin_x, ground_origin_y, ground_spacing, joint_q_in[w, 0], joint_q_in[w, 1]
    )
    reason = DONE_NONE
    if base_height < min_height_fraction * nominal_height[w]:
        reason = DONE_LOW
    elif tilt > max_tilt:
        reason = DONE_TILT
    elif lowest < base_contact_height:
        reason = DONE_BASE_CONTACT
    elif time_out:
        reason = DONE_TIME_OUT
    done_reason_out[w] = reason
    done_out[w] = wp.where(reason != DONE_NONE, 1, 0)
    time_out_out[w] = wp.where(reason == DONE_TIME_OUT, 1, 0)


@wp.kernel
def reset_done_worlds(
    # Model:
    q_index: wp.array2d[int],
    nominal_q: wp.array2d[float],
    nominal_height: wp.array[float],
    seed: int,
    yaw_range: float,
    joint_noise: float,
    drop_height: float,
    random_phase: int,
    mu_min: float,
    episode_steps: int,
    spread_time_outs: int,
    # Data in:
    world_seed_key: wp.array[int],
    done_in: wp.array[int],
    time_out_in: wp.array[int],
    rng_counter: wp.array[int],
    # Data out:
    joint_q_out: wp.array2d[float],
    joint_qd_out: wp.array2d[float],
    world_mask_out: wp.array[bool],
    rpy_at_reset_out: wp.array[wp.vec3],
    episode_length_out: wp.array[int],
    time_out_length_out: wp.array[int],
    cpg_r_out: wp.array2d[float],
    cpg_dr_out: wp.array2d[float],
    cpg_theta_out: wp.array2d[float],
    cpg_mu_out: wp.array2d[float],
    cpg_omega_out: wp.array2d[float],
    action_out: wp.array2d[float],
):
    """Put each done world back in its nominal pose with seeded noise (yaw, joints, CPG phase).

    The base starts ``drop_height`` [m] above its nominal height at the origin, at rest.
    ``world_mask_out`` marks the reset worlds, for ``solver.reset`` (MuJoCo's warm start and applied
    forces) and a masked ``eval_fk`` (body poses), both launched right after this kernel.

    The draws come from ``seed``, the world's ``world_seed_key`` (its robot and its index among that robot's envs,
    not its row: a robot's initial conditions do not depend on which robots share the batch) and the step count.
    The new episode times out after ``episode_steps`` control steps; with ``spread_time_outs``, an episode that
    follows a fall (or the first one) times out after a number drawn uniformly in [1, episode_steps] instead.
    Falls come in waves early in training (nearly every env falls within a second or two), and envs that restart
    together would otherwise time out together, every ``episode_steps``, for the rest of the run. Episodes that
    follow a time-out keep the full length, so an env that no longer falls runs the full episodes.
    """
    w = wp.tid()
    if done_in[w] == 0:
        world_mask_out[w] = False
        return
    world_mask_out[w] = True
    rng = wp.rand_init(seed, world_seed_key[w] + rng_counter[0] * 104729)
    yaw = yaw_range * (2.0 * wp.randf(rng) - 1.0)
    q = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), yaw)
    joint_q_out[w, 0] = 0.0
    joint_q_out[w, 1] = 0.0
    joint_q_out[w, 2] = nominal_height[w] + drop_height
    for k in range(4):
        joint_q_out[w, 3 + k] = q[k]
    for i in range(joint_qd_out.shape[1]):
        joint_qd_out[w, i] = 0.0
    for j in range(q_index.shape[1]):
        joint_q_out[w, q_index[w, j]] = nominal_q[w, j] + joint_noise * (2.0 * wp.randf(rng) - 1.0)
    for leg in range(LEGS):
        cpg_r_out[w, leg] = mu_min
        cpg_dr_out[w, leg] = 0.0
        phase = float(0.0)
        if random_phase != 0:
            phase = 6.2831853 * wp.randf(rng)
            if phase >= 6.2831853:
                phase = 0.0
        cpg_theta_out[w, leg] = phase
    # The oscillators start at rest (r = mu_min, f = 0), and the previous action reads as that command.
    for leg in range(LEGS):
        cpg_mu_out[w, leg] = mu_min
        cpg_omega_out[w, leg] = 0.0
    for k in range(action_out.shape[1]):
        action_out[w, k] = -1.0
    rpy_at_reset_out[w] = wp.vec3(0.0, 0.0, yaw)
    episode_length_out[w] = 0
    length = episode_steps
    if spread_time_outs != 0 and time_out_in[w] == 0:  # drawn last: the draws above stay as they were
        length = wp.min(1 + int(wp.randf(rng) * float(episode_steps)), episode_steps)
    time_out_length_out[w] = length


@wp.kernel
def advance_counter(counter: wp.array[int]):
    """One more control step (so that replays of a captured step draw fresh random numbers)."""
    counter[0] = counter[0] + 1


@wp.kernel
def write_observation(
    # Model:
    foot_shape: wp.array2d[int],
    foot_radius: wp.array[float],
    shape_body: wp.array[int],
    shape_transform: wp.array[wp.transform],
    ground_heights: wp.array2d[float],
    ground_origin_x: float,
    ground_origin_y: float,
    ground_spacing: float,
    contact_height: float,
    # Data in:
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    body_q_in: wp.array[wp.transform],
    foot_pos_b_in: wp.array2d[wp.vec3],
    action_in: wp.array2d[float],
    cpg_r_in: wp.array2d[float],
    cpg_dr_in: wp.array2d[float],
    cpg_theta_in: wp.array2d[float],
    cpg_omega_in: wp.array2d[float],
    # Data out:
    foot_contact_out: wp.array2d[float],
    obs_out: wp.array2d[float],
):
    """Assemble one observation row per world (layout: :data:`OBS_LAYOUT`).

    A foot is in contact when its sphere's lowest point is within ``contact_height`` [m] of the ground under
    the sphere's centre (:func:`ground_height` of the grid ``ground_heights``, origin and spacing [m]).
    Velocities are rotated into the base frame; gravity is the base-frame unit vector.
    """
    w = wp.tid()
    q = base_quat(joint_q_in, w)
    g = wp.quat_rotate_inv(q, wp.vec3(0.0, 0.0, -1.0))
    v = wp.quat_rotate_inv(q, wp.vec3(joint_qd_in[w, 0], joint_qd_in[w, 1], joint_qd_in[w, 2]))
    om = wp.quat_rotate_inv(q, wp.vec3(joint_qd_in[w, 3], joint_qd_in[w, 4], joint_qd_in[w, 5]))
    for k in range(3):
        obs_out[w, k] = g[k]
        obs_out[w, 3 + k] = v[k]
        obs_out[w, 6 + k] = om[k]
    for leg in range(LEGS):
        s = foot_shape[w, leg]
        p = wp.transform_point(body_q_in[shape_body[s]], wp.transform_get_translation(shape_transform[s]))
        ground = ground_height(ground_heights, ground_origin_x, ground_origin_y, ground_spacing, p[0], p[1])
        contact = wp.where(p[2] - foot_radius[w] - ground < contact_height, 1.0, 0.0)
        foot_contact_out[w, leg] = contact
        obs_out[w, 9 + leg] = contact
        f = foot_pos_b_in[w, leg]
        for k in range(3):
            obs_out[w, 13 + 3 * leg + k] = f[k]
        obs_out[w, 33 + leg] = cpg_r_in[w, leg]
        obs_out[w, 37 + leg] = OBS_SCALE_DR * cpg_dr_in[w, leg]
        obs_out[w, 41 + leg] = wp.cos(cpg_theta_in[w, leg])
        obs_out[w, 45 + leg] = wp.sin(cpg_theta_in[w, leg])
        obs_out[w, 49 + leg] = OBS_SCALE_OMEGA * cpg_omega_in[w, leg]
    for k in range(8):
        obs_out[w, 25 + k] = action_in[w, k]


@wp.func
def yaw_since_reset(joint_q: wp.array2d[float], rpy_at_reset: wp.array[wp.vec3], w: int) -> float:
    """The base's yaw turned since world ``w``'s reset [rad], wrapped to [-pi, pi]."""
    return wrap_to_pi(quat_to_rpy(base_quat(joint_q, w))[2] - rpy_at_reset[w][2])


@wp.kernel
def write_heading_observation(
    joint_q_in: wp.array2d[float],
    rpy_at_reset_in: wp.array[wp.vec3],
    column: int,
    # Data out:
    obs_out: wp.array2d[float],
):
    """The heading block (:data:`HEADING_OBS_DIM`): (cos, sin) of the yaw since reset, at ``obs[w, column:]``."""
    w = wp.tid()
    turned = yaw_since_reset(joint_q_in, rpy_at_reset_in, w)
    obs_out[w, column] = wp.cos(turned)
    obs_out[w, column + 1] = wp.sin(turned)


@wp.kernel
def measure_yaw_since_reset(
    joint_q_in: wp.array2d[float],
    rpy_at_reset_in: wp.array[wp.vec3],
    # Data out:
    yaw_out: wp.array[float],
):
    """The yaw turned since reset per world [rad] (for evaluation: ``ManyQuadrupedEnv.metrics``)."""
    w = wp.tid()
    yaw_out[w] = yaw_since_reset(joint_q_in, rpy_at_reset_in, w)
