"""Reward terms of the env, one small kernel each, and the kernel that sums them.

Every term kernel writes ``weight * value`` into its own column of the per-env ``reward_terms`` rows (the column
is the term's index in :data:`REWARD_TERMS`); the env launches only the terms whose weight is positive (the other
columns stay 0) and then :func:`sum_reward_terms`. Values are signed: rewards positive, penalties negative, so the
weights (``[env.reward]`` in a TOML config, ``RewardConfig``) are all >= 0. Launch every kernel with
``dim = world_count``. The motion row is ``base_motion.measure_base_motion``'s.

The paper's reward (DESIGN.md) is ``forward + orientation + energy`` with its weights, the others at 0; summed in
column order it is today's float32 total bit for bit (``tests/test_env_paper_bit_equal.py``).
"""

import warp as wp

from .base_motion import M_FINITE, M_POWER, M_PROGRESS_X, M_RPY
from .base_state import wrap_to_pi

wp.set_module_options({"enable_backward": False})

REWARD_TERMS = (
    "forward",
    "orientation",
    "energy",
    "action_bound",
    "action_rate",
)
"""The terms' names, in the order of the ``reward_terms`` columns (the paper's first). Each has a weight
``RewardConfig.<name>_weight`` and a kernel (``manyquad.envs.rewards``); ``action_bound`` and ``action_rate`` are
in ``kernels/action_terms.py``."""


# ----------------------------------------------------------------------------------------------
# The terms' mathematics


@wp.func
def forward_progress(progress_x: float, forward_max: float) -> float:
    """``min(dx, forward_max)``: the base's world-x progress over the step [m], capped at ``v_max dt`` [m]."""
    return wp.min(progress_x, forward_max)


@wp.func
def orientation_error(rpy: wp.vec3, rpy_at_reset: wp.vec3) -> float:
    """``|rpy - rpy_at_reset|`` [rad] (Euclidean; the yaw difference wrapped to [-pi, pi])."""
    d = rpy - rpy_at_reset
    return wp.length(wp.vec3(d[0], d[1], wrap_to_pi(d[2])))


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
