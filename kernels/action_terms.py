"""Reward terms on the policy's actions: how far its outputs leave the applied range, how fast they change, and how
much the legs' frequency commands differ.

Not in the paper (the smooth-CPG goal's terms): the paper's policy output is clipped to [-1, 1] with no cost beyond
it, and a policy trained that way pushes its mean far past the clip (median |output| about 15 for ``paper_h200.pt``),
which makes every CPG command bang-bang. Both terms are off with zero weights (not launched), and the reward is then the
paper's, bit for bit. They are the commanded (omni) configs' smoothness terms too.

    action_bound = -sum_i min(max(|a_raw_i| - 1, 0), EXCESS_CAP)^2,     action_rate = -sum_i (a_i - a_prev_i)^2,
    frequency_spread = -sum_legs (a_f,leg - mean_legs a_f)^2,
    zero_command_frequency = -mean_legs (a_f,leg + 1) / 2 dt   where the velocity command is exactly (0, 0, 0), else 0,

with ``a_raw`` the policy's output, ``a`` the applied (clipped) action and ``a_prev`` the previous step's (the
action the policy observed; the rest action after a reset). Each kernel writes ``weight * value`` into its column
of ``reward_terms_out``, like the terms of ``reward_terms.py``; launch with ``dim = world_count``.
"""

import warp as wp

from .action_layout import FREQUENCY_OFFSET
from .commands import is_zero_command
from .constants import LEG_COUNT
from .cpg import map_unit_interval

wp.set_module_options({"enable_backward": False})

EXCESS_CAP = wp.constant(100.0)
"""Cap on |a_raw| - 1 per action: keeps the bound term finite for any float the policy can output."""


@wp.func
def action_excess_sq(action_raw: wp.array2d[float], w: int) -> float:
    """``sum_i min(max(|a_raw_i| - 1, 0), EXCESS_CAP)^2`` over world ``w``'s action."""
    bound = float(0.0)
    for i in range(action_raw.shape[1]):
        excess = wp.clamp(wp.abs(action_raw[w, i]) - 1.0, 0.0, EXCESS_CAP)
        bound += excess * excess
    return bound


@wp.func
def action_change_sq(action: wp.array2d[float], action_prev: wp.array2d[float], w: int) -> float:
    """``sum_i (a_i - a_prev_i)^2`` over world ``w``'s action."""
    rate = float(0.0)
    for i in range(action.shape[1]):
        change = action[w, i] - action_prev[w, i]
        rate += change * change
    return rate


@wp.kernel
def action_bound_term(
    weight: float,
    column: int,
    # Data in:
    action_raw_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``action_bound``: ``-weight * sum_i min(max(|a_raw_i| - 1, 0), EXCESS_CAP)^2``."""
    w = wp.tid()
    reward_terms_out[w, column] = -weight * action_excess_sq(action_raw_in, w)


@wp.kernel
def action_rate_term(
    weight: float,
    column: int,
    # Data in:
    action_in: wp.array2d[float],
    action_prev_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``action_rate``: ``-weight * sum_i (a_i - a_prev_i)^2`` (applied actions, this step's and the observed one)."""
    w = wp.tid()
    reward_terms_out[w, column] = -weight * action_change_sq(action_in, action_prev_in, w)


@wp.kernel
def frequency_spread_term(
    weight: float,
    column: int,
    # Data in:
    action_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``frequency_spread``: ``-weight * sum_legs (a_f,leg - mean_legs a_f)^2`` (the applied frequency block)."""
    w = wp.tid()
    mean = float(0.0)
    for leg in range(LEG_COUNT):
        mean += action_in[w, FREQUENCY_OFFSET + leg]
    mean /= float(LEG_COUNT)
    spread = float(0.0)
    for leg in range(LEG_COUNT):
        deviation = action_in[w, FREQUENCY_OFFSET + leg] - mean
        spread += deviation * deviation
    reward_terms_out[w, column] = -weight * spread


@wp.kernel
def zero_command_frequency_term(
    weight: float,
    column: int,
    dt: float,
    # Data in:
    action_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``zero_command_frequency``: ``-weight * mean_legs (a_f,leg + 1) / 2 * dt`` where the world's command is exactly
    (0, 0, 0), 0 elsewhere (velocity commands). With ``stand_on_zero_command`` a zero command maps the frequency action
    onto [0, f_max], so ``(a_f + 1) / 2`` is the leg's frequency as a fraction of its range, and the term is 0 only when
    every leg stops: the stand, which the velocity error alone does not ask for (the committed policies step in place
    at 1.4-2.8 Hz and sway at 0.05 m/s)."""
    w = wp.tid()
    value = float(0.0)
    if is_zero_command(command_in, w):
        for leg in range(LEG_COUNT):
            value += map_unit_interval(action_in[w, FREQUENCY_OFFSET + leg], 0.0, 1.0)
        value /= float(LEG_COUNT)
    reward_terms_out[w, column] = -weight * value * dt
