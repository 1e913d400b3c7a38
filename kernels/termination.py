"""Termination terms: why an episode ends, each one declaration (:class:`Termination`) in :data:`TERMINATION_TERMS`.

A term is a condition (one Warp function with the signature of :func:`is_low`), the reason code it writes into the
per-env ``done_reason``, and whether it is a fall (the time-out is not: rsl-rl bootstraps there). The list's order is
the priority (the first condition that holds wins), and :func:`evaluate_termination` is made from the list: adding a
term is one function and one entry. The thresholds are ``TerminationConfig``'s, relative to each robot's size
(:class:`TerminationModel`); the measured quantities come from the motion row (``base_motion.measure_base_motion``).
"""

from dataclasses import dataclass
from typing import Any

import warp as wp

from .base_motion import M_BASE_CLEARANCE, M_BASE_HEIGHT, M_FINITE, M_TILT

wp.set_module_options({"enable_backward": False})

# Why an episode ended, in the per-env ``done_reason`` (0 while running).
DONE_NONE = 0
DONE_TIME_OUT = 1
DONE_LOW = 2
DONE_TILT = 3
DONE_BASE_CONTACT = 4
DONE_NAN = 5


@wp.struct
class TerminationModel:
    """What the conditions compare the motion row with: per world, and the config's thresholds."""

    nominal_height: wp.array[float]
    """(worlds,) the robot's nominal standing height of the base [m]."""
    time_out_length: wp.array[int]
    """(worlds,) control steps after which the current episode times out (``reset_done_worlds`` draws it)."""
    min_height_fraction: float
    """``TerminationConfig.min_height_fraction`` [-]."""
    max_tilt: float
    """``TerminationConfig.max_tilt`` [rad]."""
    base_contact_height: float
    """``TerminationConfig.base_contact_height`` [m]."""


@wp.func
def is_not_finite(motion_in: wp.array2d[float], w: int, length: int, model: TerminationModel) -> bool:
    """``nan``: world ``w``'s state is not finite (its motion row's flag). Every condition takes the motion rows,
    the world, the episode's length counting this step, and the :class:`TerminationModel`."""
    return motion_in[w, M_FINITE] == 0.0


@wp.func
def is_low(motion_in: wp.array2d[float], w: int, length: int, model: TerminationModel) -> bool:
    """``low``: the base origin below ``min_height_fraction`` of the robot's nominal standing height [m]."""
    return motion_in[w, M_BASE_HEIGHT] < model.min_height_fraction * model.nominal_height[w]


@wp.func
def is_tilted(motion_in: wp.array2d[float], w: int, length: int, model: TerminationModel) -> bool:
    """``tilt``: the base's z axis more than ``max_tilt`` [rad] from the world's."""
    return motion_in[w, M_TILT] > model.max_tilt


@wp.func
def base_touches(motion_in: wp.array2d[float], w: int, length: int, model: TerminationModel) -> bool:
    """``base_contact``: the base box's lowest corner below ``base_contact_height`` [m] above the ground."""
    return motion_in[w, M_BASE_CLEARANCE] < model.base_contact_height


@wp.func
def is_timed_out(motion_in: wp.array2d[float], w: int, length: int, model: TerminationModel) -> bool:
    """``time_out``: the episode has run its ``time_out_length`` control steps."""
    return length >= model.time_out_length[w]


@dataclass(frozen=True)
class Termination:
    """One termination term."""

    name: str
    condition: Any
    """A Warp function ``(motion_in, w, length, model) -> bool`` (:func:`is_low`'s signature)."""
    code: int
    """The reason code written into ``done_reason`` (a ``DONE_*`` constant, > 0, its own)."""
    fall: bool = True
    """An episode ended by it fell (False: a time-out, which rsl-rl bootstraps through ``time_outs``)."""


TERMINATION_TERMS = (
    Termination("nan", is_not_finite, DONE_NAN),
    Termination("low", is_low, DONE_LOW),
    Termination("tilt", is_tilted, DONE_TILT),
    Termination("base_contact", base_touches, DONE_BASE_CONTACT),
    Termination("time_out", is_timed_out, DONE_TIME_OUT, fall=False),
)
"""The terms in priority order: a non-finite state; a fall (low, tilted, the base on the ground); the time-out."""
assert len({t.code for t in TERMINATION_TERMS} | {DONE_NONE}) == len(TERMINATION_TERMS) + 1  # one code each


@wp.kernel
def evaluate_termination(
    # Model:
    model: TerminationModel,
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
    """Count the step in ``episode_length`` and decide whether the episode ends: the first term of
    :data:`TERMINATION_TERMS` whose condition holds gives ``done_reason_out`` (``DONE_NONE`` if none does),
    ``done_out`` 1 for any, ``time_out_out`` 1 for a term that is not a fall. A non-finite state also counts in
    ``nan_count``. Launch with ``dim = world_count``."""
    w = wp.tid()
    length = episode_length[w] + 1
    episode_length[w] = length
    reason = int(DONE_NONE)
    timed_out = 0
    for i in range(wp.static(len(TERMINATION_TERMS))):
        if reason == DONE_NONE:
            if wp.static(TERMINATION_TERMS[i].condition)(motion_in, w, length, model):
                reason = wp.static(TERMINATION_TERMS[i].code)
                timed_out = wp.static(0 if TERMINATION_TERMS[i].fall else 1)
    if reason == DONE_NAN:
        wp.atomic_add(nan_count, 0, 1)
    done_reason_out[w] = reason
    done_out[w] = wp.where(reason != DONE_NONE, 1, 0)
    time_out_out[w] = timed_out
