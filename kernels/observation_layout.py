"""The policy's observation layout, in plain Python (no warp import): the blocks, their sizes and scales.

The env's kernel (``observation.py``, ``write_observation``) writes each block at the column this table gives, and
the numpy deployment controller (``manyquad.policy.deploy``) assembles the same rows from a robot's sensors: both
read the sizes and scales from here.
"""

from .constants import F_MAX_HZ, TWO_PI

OBS_VERSION = 2
"""Bump when the observation's layout or scaling changes: checkpoints record it, and loading checks it. The optional
blocks change the layout only through the config, which checkpoints record too."""

ObsLayout = tuple[tuple[str, int], ...]
"""(name, size) of each observation block, in order."""

OBS_LAYOUT: ObsLayout = (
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
"""The paper's observation (``previous_action`` of the paper's 8 actions): gravity and velocities in the base
frame [-, m/s, rad/s], foot contacts (0/1), foot positions in the base frame [m], the previous raw action, the CPG
amplitudes r, their rates r' times :data:`OBS_SCALE_DR` [s], the phases as (cos, sin), the phase rates omega times
:data:`OBS_SCALE_OMEGA` [s/rad]."""
OBS_DIM = sum(size for _, size in OBS_LAYOUT)
"""The paper's observation size (53), the same for every robot."""

HEADING_OBS_DIM = 2
"""The ``heading`` block (``EnvConfig.observe_heading``; our addition, not the paper's): the yaw turned since the
episode's reset, as (cos, sin). Without it the policy cannot see that it turns, while the paper's reward pays
progress along the world x axis."""
COMMAND_OBS_DIM = 3
"""The ``command`` block (``EnvConfig.commands``; not the paper's): the velocity command (v_x [m/s], v_y [m/s], yaw rate
[rad/s]) in the base's heading frame, unscaled (the policy normalizes its observations)."""

OBS_SCALE_DR = 0.01
"""r' reaches about 100 /s after a full amplitude command step (a = 150): scaled to order 1."""
OBS_SCALE_OMEGA = 1.0 / (TWO_PI * F_MAX_HZ)
"""omega spans [0, 2 pi F_MAX_HZ] = [0, 2 pi 5 Hz]: scaled to [0, 1] (also under a per-robot ceiling)."""


def observation_layout(action_size: int = 8, heading: bool = False, command: bool = False) -> ObsLayout:
    """An env's observation blocks: the paper's, with ``previous_action`` of ``action_size`` entries, then the
    heading and the command blocks if observed."""
    layout = tuple((name, action_size if name == "previous_action" else size) for name, size in OBS_LAYOUT)
    if heading:
        layout += (("heading", HEADING_OBS_DIM),)
    if command:
        layout += (("command", COMMAND_OBS_DIM),)
    return layout


OPTIONAL_BLOCKS = ("heading", "command")
"""Blocks an env may leave out (their offset is then -1); every other block is required."""


def layout_dim(layout: ObsLayout) -> int:
    """Entries in an observation of ``layout``."""
    return sum(size for _, size in layout)


def layout_slice(layout: ObsLayout, name: str) -> slice:
    """The columns of block ``name`` in an observation of ``layout``."""
    column = 0
    for block, size in layout:
        if block == name:
            return slice(column, column + size)
        column += size
    raise KeyError(f"no observation block {name!r} in {[block for block, _ in layout]}")
