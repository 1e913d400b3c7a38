"""The stride check: every foot target pattern formation can ask, against the legs' reach and joint limits."""

import dataclasses

import numpy as np

from manyquad.assets import SPEC_DIR
from manyquad.control import numpy_control as nc
from manyquad.robots.spec import load_spec
from manyquad.robots.stride_check import MISS_TOLERANCE, describe, stride_reach


def test_a_stride_within_reach_is_followed_and_one_beyond_a_straight_leg_is_missed():
    spec = load_spec(SPEC_DIR / "a1.toml")
    g = spec.leg_geometry()
    reach = stride_reach(g, spec.paper)
    assert reach.missed_fraction == 0.0 and reach.worst_miss < MISS_TOLERANCE
    # Lower the stance until the feet lie beyond the straight leg: every target is missed, the worst by at least
    # the distance past the straight leg's length (the knee limit keeps the leg from straightening fully).
    leg_length = float(np.linalg.norm(g.thigh[0] + g.calf[0]))
    deep = dataclasses.replace(spec.paper, h=leg_length + 0.05, clearance=0.0, penetration=0.0, step_length=0.0)
    missed = stride_reach(g, deep, fractions=2, phases=8)
    assert missed.missed_fraction == 1.0
    lateral = float(np.max(np.abs(g.foot_lateral)))
    assert missed.worst_miss >= np.hypot(leg_length + 0.05, lateral) - np.hypot(leg_length, lateral) - 1e-9
    assert "missed" in describe(missed) and "every foot target" in describe(reach)


def test_longer_strides_miss_no_less():
    spec = load_spec(SPEC_DIR / "hyq.toml")
    g = spec.leg_geometry()
    fractions = [
        stride_reach(g, dataclasses.replace(spec.paper, step_length=step)).missed_fraction for step in (0.1, 0.2, 0.3)
    ]
    assert fractions == sorted(fractions) and fractions[-1] > 0.0


def test_the_check_agrees_with_the_ik_clamp():
    """A missed target is one the IK had to clamp: its joints sit at a limit or the target is beyond reach."""
    spec = load_spec(SPEC_DIR / "hyq.toml")
    g = spec.leg_geometry()
    reach = stride_reach(g, spec.paper)
    assert reach.missed_fraction > 0.0
    x, y, z = reach.worst_target
    leg = ["FL", "FR", "HL", "HR"].index(reach.worst_leg)
    target = np.zeros((4, 3))
    target[:, 1] = g.foot_lateral
    target[:, 2] = -spec.paper.h
    target[leg] = (x, y, z)
    q = nc.leg_ik(nc.leg_arrays(g), target, g.joint_lower.reshape(-1), g.joint_upper.reshape(-1)).reshape(4, -1)[leg]
    at_limit = np.isclose(q, g.joint_lower[leg]) | np.isclose(q, g.joint_upper[leg])
    assert at_limit.any(), (q, g.joint_lower[leg], g.joint_upper[leg])
