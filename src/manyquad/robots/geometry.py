"""A robot's legs as the control layer sees them: the link vectors of each leg, mirrored, its joint limits and knee
branches (``RobotSpec.leg_geometry``, ``RobotParams.geometry`` of a USD file)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LegGeometry:
    """Per-leg kinematics, mirrored for each leg: arrays have the leg (FL, FR, HL, HR) first."""

    hip_pos: np.ndarray
    abd_offset: np.ndarray
    thigh: np.ndarray
    calf: np.ndarray
    foot: np.ndarray
    """(4, 3) [m]; zeros for 2-segment legs."""
    segments: np.ndarray
    """(4,) int: 2 or 3."""
    knee_sign: np.ndarray
    """(4,) float: -1 knee backward (elbow-up), +1 knee forward."""
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    """(4, joints_per_leg) [rad], mirrored for the right legs."""

    @property
    def foot_lateral(self) -> np.ndarray:
        """(4,) signed y distance from the HFE joint to the foot centre with the leg vertical [m]: the
        pattern formation's y target (pitch rotations leave y unchanged)."""
        return self.thigh[:, 1] + self.calf[:, 1] + self.foot[:, 1]
