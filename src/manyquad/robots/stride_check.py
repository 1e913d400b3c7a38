"""Every foot target pattern formation can ask of a robot, against its legs' reach and joint limits.

Pattern formation (``kernels/pattern.py``) sends each foot to ``x = +-x_off - L_step s cos(theta)``,
``z = -h + L_clrnc sin(theta)`` (swing) or ``-h + L_pntr sin(theta)`` (stance), with the stride fraction
``s`` in [0, 1] and the phase ``theta`` in [0, 2 pi). The IK (``kernels/leg_kinematics.py``) clamps a target
outside the workspace or the joint limits to what the leg can do, so such a target is silently missed. This
module samples the whole stride, forms the targets and solves the IK in float64 with the control layer's numpy twin
(``control.numpy_control``: ``foot_target_hip``, ``leg_ik``, ``leg_fk``, the kernels' maths) and measures how far
the reached foot lies from each target.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from manyquad.control import numpy_control as nc
from manyquad.control.constants import LEG_COUNT, LEG_NAMES
from manyquad.robots.geometry import LegGeometry

MISS_TOLERANCE = 1e-3
"""A target counts as missed when the IK's foot lies farther than this from it [m]."""
MAX_MISSED_FRACTION = 0.25
"""A spec whose legs miss more of the stride than this is refused (``spec.validate``). Smaller misses are
reported, not refused: the paper's own HyQ (Table I's h = 0.63 m on legs of 0.7 m, knees limited at 20 deg)
misses 0.9 % of its stride, by up to 54 mm, at the front of the stride where the knee would have to straighten."""


class StrideParams(Protocol):
    """The pattern formation's numbers [m]: a ``[paper]`` table (``PaperParams``), of a spec or of a USD file."""

    @property
    def h(self) -> float: ...
    @property
    def step_length(self) -> float: ...
    @property
    def clearance(self) -> float: ...
    @property
    def penetration(self) -> float: ...
    @property
    def x_offset(self) -> float: ...


@dataclass(frozen=True)
class StrideReach:
    """How much of the stride a robot's legs can follow."""

    targets: int
    """Targets sampled per leg (stride fractions x phases)."""
    missed_fraction: float
    """Share of all legs' targets farther than :data:`MISS_TOLERANCE` from the foot the IK reaches."""
    worst_miss: float
    """Largest distance between a target and the reached foot [m]."""
    worst_leg: str
    """The leg of the worst miss (FL, FR, HL, HR)."""
    worst_target: tuple[float, float, float]
    """That target in its leg's HFE frame [m]."""


def stride_reach(g: LegGeometry, p: StrideParams, fractions: int = 11, phases: int = 72) -> StrideReach:
    """Sample ``fractions`` stride fractions in [0, 1] and ``phases`` phases per leg, solve the IK, measure."""
    geometry = nc.leg_arrays(g)
    lower = np.asarray(g.joint_lower, dtype=np.float64).reshape(-1)
    upper = np.asarray(g.joint_upper, dtype=np.float64).reshape(-1)
    hfe = geometry["hip_pos"] + geometry["abd_offset"]  # the HFE joint at zero abduction, base frame
    misses = []
    for s in np.linspace(0.0, 1.0, fractions):
        r = np.full(LEG_COUNT, nc.MU_MIN + s * (nc.MU_MAX - nc.MU_MIN))
        for theta in np.linspace(0.0, 2.0 * np.pi, phases, endpoint=False):
            phase = np.full(LEG_COUNT, theta)
            target = nc.foot_target_hip(
                r, phase, p.h, p.step_length, p.clearance, p.penetration, p.x_offset, g.foot_lateral
            )
            q = nc.leg_ik(geometry, target, lower, upper)
            reached = nc.leg_fk(geometry, q) - hfe
            misses.append((np.linalg.norm(reached - target, axis=1), target))
    distance = np.stack([m for m, _ in misses])  # (samples, legs)
    sample, leg = np.unravel_index(int(np.argmax(distance)), distance.shape)
    worst = misses[sample][1][leg]
    return StrideReach(
        targets=fractions * phases,
        missed_fraction=float(np.mean(distance > MISS_TOLERANCE)),
        worst_miss=float(distance[sample, leg]),
        worst_leg=LEG_NAMES[leg],
        worst_target=(float(worst[0]), float(worst[1]), float(worst[2])),
    )


def describe(reach: StrideReach) -> str:
    """One line for ``robots check``."""
    if reach.missed_fraction == 0.0:
        return f"every foot target of the stride is reached (worst {reach.worst_miss * 1000:.1f} mm)"
    x, _, z = reach.worst_target
    return (
        f"{reach.missed_fraction:.2%} of the stride's foot targets are missed (beyond reach or joint limits),"
        f" worst {reach.worst_miss * 1000:.1f} mm ({reach.worst_leg} at x {x:+.3f} m, z {z:+.3f} m in its hip frame)"
    )
