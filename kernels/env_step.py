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
from .cpg import CpgState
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


@wp.struct
class ResetModel:
    """What a reset reads besides its done flags: per world, the robot's nominal pose and its key into the random
    numbers; from the config, the randomization's ranges and the episode's length."""

    q_index: wp.array2d[int]
    """(worlds, joints) each leg joint's index into a world's ``joint_q`` row."""
    nominal_q: wp.array2d[float]
    """(worlds, joints) the nominal joint angles [rad]."""
    nominal_height: wp.array[float]
    """(worlds,) the nominal height of the base [m]."""
    world_seed_key: wp.array[int]
    """(worlds,) the world's key into the random numbers (``ManyQuadrupedEnv``'s ``world_seed_keys``)."""
    spawn_point: wp.array[wp.vec3]
    """(worlds,) where a reset world starts: x, y of its base and the ground height under its feet [m] (zero on flat
    ground; on a terrain grid the centre of the world's curriculum tile and its pad's height, written between
    steps by the env, so that the captured step reads the latest)."""
    action_rest: wp.array[float]
    """(actions,) the raw action at rest (``action_layout.rest_action``), the new episode's previous action."""
    seed: int
    yaw_range: float
    """Half-range of the base's yaw [rad]."""
    joint_noise: float
    """Half-range of the noise on each joint angle [rad]."""
    drop_height: float
    """The base starts this far above its nominal height [m]."""
    random_phase: int
    """1: each leg's phase drawn in [0, 2 pi); 0: 0."""
    start_in_gait: int
    """1: the legs' phases in the pattern ``gait_offset``, shifted together by FL's draw."""
    gait_offset: wp.vec4
    """The gait's phase of each leg [rad], in [0, 2 pi)."""
    mu_min: float
    """The amplitude at rest [-] (``MU_MIN``)."""
    episode_steps: int
    """Control steps of a full episode."""
    spread_time_outs: int
    """1: after a fall (or at the start) the new episode times out after a length drawn in [1, episode_steps]."""


@wp.kernel
def reset_done_worlds(
    # Model:
    model: ResetModel,
    # Data in:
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
    cpg_out: CpgState,
    action_out: wp.array2d[float],
):
    """Put each done world back in its nominal pose with seeded noise (yaw, joints, CPG phase).

    With ``model.start_in_gait`` the legs' phases are ``gait_offset`` (each in [0, 2 pi)) shifted by FL's draw (or by
    0 without ``random_phase``), wrapped into [0, 2 pi). The oscillators (``cpg_out``) start at rest.

    The base starts at rest above its spawn point ``(x, y, z)`` (``model.spawn_point``), at height
    ``z + nominal_height + drop_height`` [m].
    ``world_mask_out`` marks the reset worlds, for ``solver.reset`` (MuJoCo's warm start and applied
    forces) and a masked ``eval_fk`` (body poses), both launched right after this kernel.

    The draws come from ``model.seed``, the world's ``world_seed_key`` (its robot and its index among that robot's envs,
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
    rng = wp.rand_init(model.seed, model.world_seed_key[w] + rng_counter[0] * 104729)
    yaw = model.yaw_range * (2.0 * wp.randf(rng) - 1.0)
    q = wp.quat_from_axis_angle(wp.vec3(0.0, 0.0, 1.0), yaw)
    spawn = model.spawn_point[w]
    joint_q_out[w, 0] = spawn[0]
    joint_q_out[w, 1] = spawn[1]
    joint_q_out[w, 2] = spawn[2] + (model.nominal_height[w] + model.drop_height)  # on flat ground 0 + (...): exact
    for k in range(4):
        joint_q_out[w, 3 + k] = q[k]
    for i in range(joint_qd_out.shape[1]):
        joint_qd_out[w, i] = 0.0
    for j in range(model.q_index.shape[1]):
        joint_q_out[w, model.q_index[w, j]] = model.nominal_q[w, j] + model.joint_noise * (2.0 * wp.randf(rng) - 1.0)
    common_phase = float(0.0)
    for leg in range(LEG_COUNT):
        cpg_out.r[w, leg] = model.mu_min
        cpg_out.dr[w, leg] = 0.0
        phase = float(0.0)
        if model.random_phase != 0:
            phase = 6.2831853 * wp.randf(rng)
            if phase >= 6.2831853:
                phase = 0.0
        if leg == 0:
            common_phase = phase
        if model.start_in_gait != 0:
            # FL's draw shifts the gait's pattern; the other legs' draws are still made, so the stream after them
            # (the time-out below) is the same either way.
            phase = common_phase + model.gait_offset[leg]
            if phase >= 6.2831853:
                phase -= 6.2831853
        cpg_out.theta[w, leg] = phase
    # The oscillators start at rest (r = mu_min, f = 0), and the previous action reads as that command
    # (``action_rest``: ``action_layout.rest_action``, -1 for the oscillators' entries).
    for leg in range(LEG_COUNT):
        cpg_out.mu[w, leg] = model.mu_min
        cpg_out.omega[w, leg] = 0.0
    for k in range(action_out.shape[1]):
        action_out[w, k] = model.action_rest[k]
    rpy_at_reset_out[w] = wp.vec3(0.0, 0.0, yaw)
    episode_length_out[w] = 0
    length = model.episode_steps
    if model.spread_time_outs != 0 and time_out_in[w] == 0:  # drawn last: the draws above stay as they were
        length = wp.min(1 + int(wp.randf(rng) * float(model.episode_steps)), model.episode_steps)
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
