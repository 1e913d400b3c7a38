"""The control layer's constants: the kernels' own (``manyquad.kernels.constants``, re-exported here), and those
only the host needs: the legs' names, the gaits' phase patterns and the action's sizes. No warp import."""

from __future__ import annotations

import numpy as np

from manyquad.kernels.action_layout import PAPER_ACTION_LAYOUT, STEERING_ACTION_LAYOUT, action_dim, rest_action
from manyquad.kernels.constants import (
    CONVERGENCE_A,
    F_MAX_HZ,
    F_MIN_HZ,
    FOLD_MARGIN,
    LATERAL_MARGIN,
    LEG_COUNT,
    MU_MAX,
    MU_MIN,
    PI,
    REACH_MARGIN,
    TINY,
    TWO_PI,
    low_pass_gain,
)

__all__ = [
    "ACTION_DIM",
    "ACTION_REST",
    "CONVERGENCE_A",
    "FOLD_MARGIN",
    "F_MAX_HZ",
    "F_MIN_HZ",
    "GAIT_PHASE_OFFSETS",
    "LATERAL_MARGIN",
    "LEG_COUNT",
    "LEG_NAMES",
    "MU_MAX",
    "MU_MIN",
    "PI",
    "REACH_MARGIN",
    "STEERING_ACTION_DIM",
    "TINY",
    "TWO_PI",
    "gait_phase_offsets",
    "low_pass_gain",
]

LEG_NAMES = ("FL", "FR", "HL", "HR")
"""The legs in the order of every per-leg array: front left, front right, hind left, hind right."""

ACTION_DIM = action_dim(PAPER_ACTION_LAYOUT)
"""Policy outputs of the paper's layout: 4 amplitudes, then 4 frequencies."""
STEERING_ACTION_DIM = action_dim(STEERING_ACTION_LAYOUT)
"""Policy outputs with steering (``kernels.action_layout.STEERING_ACTION_LAYOUT``): the paper's 8, then each leg's
stride direction, 4 x components, then 4 y components."""
ACTION_REST = {
    action_dim(layout): np.asarray(rest_action(layout)) for layout in (PAPER_ACTION_LAYOUT, STEERING_ACTION_LAYOUT)
}
"""The raw action at rest for each action size (the layouts' rest values: mu = MU_MIN, f = 0, stride direction 0)."""

GAIT_PHASE_OFFSETS: dict[str, tuple[float, float, float, float]] = {
    "trot": (0.0, 0.5, 0.5, 0.0),
    "pace": (0.0, 0.5, 0.0, 0.5),
    "bound": (0.0, 0.0, 0.5, 0.5),
    "pronk": (0.0, 0.0, 0.0, 0.0),
    "walk": (0.0, 0.5, 0.75, 0.25),
}
"""Each gait's phase of the legs FL, FR, HL, HR [cycles] (only differences matter): the target of the optional
phase coupling (``CpgConfig.phase_coupling``). ``walk`` is the lateral-sequence walk FL, HR, FR, HL."""


def gait_phase_offsets(gait: str) -> np.ndarray:
    """The legs' phases of ``gait`` (a key of :data:`GAIT_PHASE_OFFSETS`) [rad], (4,) float64."""
    if gait not in GAIT_PHASE_OFFSETS:
        raise ValueError(f"unknown gait {gait!r} (known: {', '.join(GAIT_PHASE_OFFSETS)})")
    return TWO_PI * np.asarray(GAIT_PHASE_OFFSETS[gait], dtype=np.float64)
