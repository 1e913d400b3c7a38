"""The policy's action layout: the one table that says which action entry drives what.

Each block has one entry per leg (FL, FR, HL, HR) and a *rest value*: the raw action that reads as the robot at
rest, which a reset writes as the previous action (``reset_done_worlds``). Later layouts append blocks after the
paper's, so that its entries keep their offsets and its kernels read them through the same constants.

==========  =====  ====  ==============================================================================
block       first  rest  meaning (raw entry clipped to [-1, 1])
==========  =====  ====  ==============================================================================
amplitude   0      -1    amplitude command mu in [MU_MIN, MU_MAX] (``cpg.action_to_cpg_command``)
frequency   4      -1    oscillator frequency f in [F_MIN_HZ, F_MAX_HZ] (``cpg.action_to_cpg_command``)
==========  =====  ====  ==============================================================================

At rest the oscillators sit at r = MU_MIN, f = 0 (both -1).
"""

import warp as wp

LEGS = 4
"""Entries per block: one per leg, ordered FL, FR, HL, HR."""

ActionLayout = tuple[tuple[str, int, float], ...]
"""(name, size, rest value) of each action block, in order."""

PAPER_ACTION_LAYOUT: ActionLayout = (
    ("amplitude", LEGS, -1.0),
    ("frequency", LEGS, -1.0),
)
"""The paper's 8 actions: 4 amplitudes, then 4 frequencies."""


def action_dim(layout: ActionLayout) -> int:
    """Entries in an action of ``layout``."""
    return sum(size for _, size, _ in layout)


def block_offset(layout: ActionLayout, name: str) -> int:
    """Index of block ``name``'s first entry in an action of ``layout``."""
    offset = 0
    for block, size, _ in layout:
        if block == name:
            return offset
        offset += size
    raise KeyError(f"no action block {name!r} in {[block for block, _, _ in layout]}")


def rest_action(layout: ActionLayout) -> list[float]:
    """The raw action that reads as the robot at rest (each block's rest value, per entry)."""
    return [rest for _, size, rest in layout for _ in range(size)]


# Offsets for the kernels (Warp constants).
AMPLITUDE_OFFSET = wp.constant(block_offset(PAPER_ACTION_LAYOUT, "amplitude"))
FREQUENCY_OFFSET = wp.constant(block_offset(PAPER_ACTION_LAYOUT, "frequency"))
