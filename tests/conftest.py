import pytest
import warp as wp

wp.config.log_level = wp.LOG_WARNING  # no banner or per-module compile lines


@pytest.fixture(scope="session")
def library_groups():
    """The two topology groups holding each of the 16 robots once (explicit PD torque control, CPU)."""
    from manyquad.robots.usd_reader import library_robot_names
    from manyquad.sim.groups import build_groups

    return build_groups({name: 1 for name in library_robot_names()}, device="cpu")
