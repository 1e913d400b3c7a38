"""Reward terms on the policy's actions: how far its outputs leave the applied range, and how fast they change.

Not in the paper (issue 14): the paper's policy output is clipped to [-1, 1] with no cost beyond it, and a policy
trained that way pushes its mean far past the clip (median |output| about 15 for ``paper_h200.pt``), which makes
every CPG command bang-bang. Both terms are zero with zero weights, and the reward is then the paper's, bit for bit.

    bound = sum_i min(max(|a_raw_i| - 1, 0), EXCESS_CAP)^2,     rate = sum_i (a_i - a_prev_i)^2,

with ``a_raw`` the policy's output, ``a`` the applied (clipped) action and ``a_prev`` the previous step's (the
action the policy observed; zero after a reset).
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

EXCESS_CAP = wp.constant(100.0)
"""Cap on |a_raw| - 1 per action: keeps the bound term finite for any float the policy can output."""


@wp.kernel
def action_penalty(
    # Model:
    bound_weight: float,
    rate_weight: float,
    term_column: int,
    # Data in:
    action_raw_in: wp.array2d[float],
    action_in: wp.array2d[float],
    action_prev_in: wp.array2d[float],
    # Data out:
    penalty_out: wp.array[float],
    reward_terms_out: wp.array2d[float],
):
    """``penalty_out = bound_weight * bound + rate_weight * rate`` (subtracted from the step's reward); the signed
    terms ``-bound_weight * bound`` and ``-rate_weight * rate`` into columns ``term_column`` and ``term_column + 1``
    of ``reward_terms_out``. Launch with ``dim = world_count``."""
    w = wp.tid()
    bound = float(0.0)
    rate = float(0.0)
    for i in range(action_in.shape[1]):
        excess = wp.clamp(wp.abs(action_raw_in[w, i]) - 1.0, 0.0, EXCESS_CAP)
        bound += excess * excess
        change = action_in[w, i] - action_prev_in[w, i]
        rate += change * change
    penalty_out[w] = bound_weight * bound + rate_weight * rate
    reward_terms_out[w, term_column] = -bound_weight * bound
    reward_terms_out[w, term_column + 1] = -rate_weight * rate
