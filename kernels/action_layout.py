"""The policy's action layout: the one table that says which action entry drives what.

Each block has one entry per leg (FL, FR, HL, HR) and a *rest value*: the raw action that reads as the robot at
rest, which a reset writes as the previous action (``reset_done_worlds``). The paper's layout is the first two
blocks (8 entries); with steering on (``EnvConfig.steering``, not in the paper) the stride-direction blocks follow,
so the paper's entries keep their offsets in both layouts and its kernels read them through the same constants.
No warp import: the numpy controller reads this table too.

==========  =====  ====  ==============================================================================
block       first  rest  meaning (raw entry clipped to [-1, 1])
==========  =====  ====  ==============================================================================
amplitude   0      -1    amplitude command mu in [MU_MIN, MU_MAX] (``cpg.action_to_cpg_command``)
frequency   4      -1    frequency f in [f_min, f_max] Hz (``cpg.action_to_cpg_command``)
stride_x    8       0    stride direction, forward component (``pattern.action_to_stride_direction``)
stride_y    12      0    stride direction, lateral component (+ left)
==========  =====  ====  ==============================================================================

At rest the oscillators sit at r = MU_MIN, f = 0 (both -1); the stride direction has no state to rest in and
rests at its neutral 0 (no stride at r = MU_MIN anyway, whatever the direction).
"""

from .constants import LEG_COUNT

ActionLayout = tuple[tuple[str, int, float], ...]
"""(name, size, rest value) of each action block, in order."""

PAPER_ACTION_LAYOUT: ActionLayout = (
    ("amplitude", LEG_COUNT, -1.0),
    ("frequency", LEG_COUNT, -1.0),
)
"""The paper's 8 actions: 4 amplitudes, then 4 frequencies."""

STEERING_ACTION_LAYOUT: ActionLayout = (
    *PAPER_ACTION_LAYOUT,
    ("stride_x", LEG_COUNT, 0.0),
    ("stride_y", LEG_COUNT, 0.0),
)
"""The paper's 8 actions, then each leg's stride direction (x components, then y components): 16 actions."""


def action_layout(steering: bool) -> ActionLayout:
    """The action layout of an env with or without steering pattern formation."""
    return STEERING_ACTION_LAYOUT if steering else PAPER_ACTION_LAYOUT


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


# Offsets for the kernels (compile-time constants there; blocks keep their offsets in every layout that has them).
AMPLITUDE_OFFSET = block_offset(STEERING_ACTION_LAYOUT, "amplitude")
FREQUENCY_OFFSET = block_offset(STEERING_ACTION_LAYOUT, "frequency")
STRIDE_X_OFFSET = block_offset(STEERING_ACTION_LAYOUT, "stride_x")
STRIDE_Y_OFFSET = block_offset(STEERING_ACTION_LAYOUT, "stride_y")
assert STEERING_ACTION_LAYOUT[: len(PAPER_ACTION_LAYOUT)] == PAPER_ACTION_LAYOUT  # the paper's offsets hold in both
