"""Termination terms: why an episode ends, one Warp function per condition, checked in one kernel.

:data:`TERMINATION_TERMS` lists the conditions in priority order with the reason code each writes into the per-env
``done_reason`` (the first that holds wins). The thresholds are ``TerminationConfig``'s, relative to each robot's
size; the measured quantities come from the motion row (``base_motion.measure_base_motion``).
"""

import warp as wp

from .base_motion import M_BASE_CLEARANCE, M_BASE_HEIGHT, M_FINITE, M_TILT

wp.set_module_options({"enable_backward": False})

# Why an episode ended, in the per-env ``done_reason`` (0 while running).
DONE_NONE = wp.constant(0)
DONE_TIME_OUT = wp.constant(1)
DONE_LOW = wp.constant(2)
DONE_TILT = wp.constant(3)
DONE_BASE_CONTACT = wp.constant(4)
DONE_NAN = wp.constant(5)

TERMINATION_TERMS = (
    ("nan", DONE_NAN),
    ("low", DONE_LOW),
    ("tilt", DONE_TILT),
    ("base_contact", DONE_BASE_CONTACT),
    ("time_out", DONE_TIME_OUT),
)
"""(name, reason code) in priority order: a non-finite state; a fall (:func:`is_low`, :func:`is_tilted`,
:func:`base_touches`); the time-out. Only the time-out is not a fall (``time_outs`` for rsl-rl's bootstrapping)."""


@wp.func
def is_low(base_height: float, nominal_height: float, min_height_fraction: float) -> bool:
    """``low``: the base origin below ``min_height_fraction`` of the robot's nominal standing height [m]."""
    return base_height < min_height_fraction * nominal_height


@wp.func
def is_tilted(tilt: float, max_tilt: float) -> bool:
    """``tilt``: the base's z axis more than ``max_tilt`` [rad] from the world's."""
    return tilt > max_tilt


@wp.func
def base_touches(base_clearance: float, base_contact_height: float) -> bool:
    """``base_contact``: the base box's lowest corner below ``base_contact_height`` [m] above the ground."""
    return base_clearance < base_contact_height


@wp.func
def is_timed_out(episode_length: int, time_out_length: int) -> bool:
    """``time_out``: the episode has run ``time_out_length`` control steps."""
    return episode_length >= time_out_length


@wp.kernel
def evaluate_termination(
    # Model:
    nominal_height: wp.array[float],
    time_out_length: wp.array[int],
    min_height_fraction: float,
    max_tilt: float,
    base_contact_height: float,
    # Data in:
    motion_in: wp.array2d[float],
    # Data in/out:
    episode_length: wp.array[int],
    nan_count: wp.array[int],
    # Data out:
    done_out: wp.array[int],
    time_out_out: wp.array[int],
    done_reason_out: wp.array[int],
):
    """Count the step in ``episode_length`` and decide whether the episode ends (:data:`TERMINATION_TERMS`, in
    order). A non-finite state also counts in ``nan_count``. Launch with ``dim = world_count``; ``time_out_length``
    per env (``reset_done_worlds``)."""
    w = wp.tid()
    length = episode_length[w] + 1
    episode_length[w] = length
    reason = DONE_NONE
    if motion_in[w, M_FINITE] == 0.0:
        wp.atomic_add(nan_count, 0, 1)
        reason = DONE_NAN
    elif is_low(motion_in[w, M_BASE_HEIGHT], nominal_height[w], min_height_fraction):
        reason = DONE_LOW
    elif is_tilted(motion_in[w, M_TILT], max_tilt):
        reason = DONE_TILT
    elif base_touches(motion_in[w, M_BASE_CLEARANCE], base_contact_height):
        reason = DONE_BASE_CONTACT
    elif is_timed_out(length, time_out_length[w]):
        reason = DONE_TIME_OUT
    done_reason_out[w] = reason
    done_out[w] = wp.where(reason != DONE_NONE, 1, 0)
    time_out_out[w] = wp.where(reason == DONE_TIME_OUT, 1, 0)
