"""Per-control-step kernels of the environment that are not terms: the reset and the step counter.

The step's pieces live in their own modules, and their names are importable from here as well (tools and
checkpoints name them here): the base's motion over the step (``base_motion``), the reward terms
(``reward_terms``, ``action_terms``), the termination terms (``termination``), the velocity commands
(``commands``) and the observation (``observation``). All kernels are launched per topology group with
``dim = world_count`` (one thread per world) and write their per-env results into rows of the env's global buffers
(views of the group's rows). Newton layouts: ``joint_q`` per world is [px, py, pz, qx, qy, qz, qw, joints...]
(base origin, quaternion xyzw), ``joint_qd`` is [v_com (world), omega (world), joints...]; ``body_q`` holds
body-origin transforms in the world frame.
"""

import warp as wp

from .base_motion import snapshot_before_step  # noqa: F401 (re-exported)
from .base_state import (  # noqa: F401 (re-exported)
    base_quat,
    ground_height,
    quat_to_rpy,
    sample_ground_height,
    world_is_finite,
    wrap_to_pi,
    yaw_since_reset,
)
from .constants import LEG_COUNT
from .observation import write_observation  # noqa: F401 (re-exported)
from .observation_layout import (  # noqa: F401 (re-exported)
    COMMAND_OBS_DIM,
    HEADING_OBS_DIM,
    OBS_DIM,
    OBS_LAYOUT,
    OBS_SCALE_DR,
    OBS_SCALE_OMEGA,
    OBS_VERSION,
)
from .termination import (  # noqa: F401 (re-exported)
    DONE_BASE_CONTACT,
    DONE_LOW,
    DONE_NAN,
    DONE_NONE,
    DONE_TILT,
    DONE_TIME_OUT,
)

wp.set_module_options({"enable_backward": False})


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
    start_in_gait: int,
    gait_offset: wp.vec4,
    mu_min: float,
    episode_steps: int,
    spread_time_outs: int,
    # Data in:
    world_seed_key: wp.array[int],
    action_rest: wp.array[float],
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

    With ``start_in_gait`` the legs' phases are ``gait_offset`` (each in [0, 2 pi)) shifted by FL's draw (or by 0
    without ``random_phase``), wrapped into [0, 2 pi).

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
    common_phase = float(0.0)
    for leg in range(LEG_COUNT):
        cpg_r_out[w, leg] = mu_min
        cpg_dr_out[w, leg] = 0.0
        phase = float(0.0)
        if random_phase != 0:
            phase = 6.2831853 * wp.randf(rng)
            if phase >= 6.2831853:
                phase = 0.0
        if leg == 0:
            common_phase = phase
        if start_in_gait != 0:
            # FL's draw shifts the gait's pattern; the other legs' draws are still made, so the stream after them
            # (the time-out below) is the same either way.
            phase = common_phase + gait_offset[leg]
            if phase >= 6.2831853:
                phase -= 6.2831853
        cpg_theta_out[w, leg] = phase
    # The oscillators start at rest (r = mu_min, f = 0), and the previous action reads as that command
    # (``action_rest``: ``action_layout.rest_action``, -1 for the oscillators' entries).
    for leg in range(LEG_COUNT):
        cpg_mu_out[w, leg] = mu_min
        cpg_omega_out[w, leg] = 0.0
    for k in range(action_out.shape[1]):
        action_out[w, k] = action_rest[k]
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
def measure_yaw_since_reset(
    joint_q_in: wp.array2d[float],
    rpy_at_reset_in: wp.array[wp.vec3],
    # Data out:
    yaw_out: wp.array[float],
):
    """The yaw turned since reset per world [rad] (for evaluation: ``ManyQuadrupedEnv.metrics``)."""
    w = wp.tid()
    yaw_out[w] = yaw_since_reset(joint_q_in, rpy_at_reset_in, w)
