"""Robots as data: typed specs (TOML), USD authoring, and reading USD back through Newton."""

from manyquad.control.constants import LEG_COUNT, LEG_NAMES
from manyquad.robots.geometry import LegGeometry
from manyquad.robots.spec import (
    JOINT_NAMES,
    RobotSpec,
    SpecError,
    load_all_specs,
    load_spec,
)

__all__ = [
    "JOINT_NAMES",
    "LEG_COUNT",
    "LEG_NAMES",
    "LegGeometry",
    "RobotSpec",
    "SpecError",
    "load_all_specs",
    "load_spec",
]
