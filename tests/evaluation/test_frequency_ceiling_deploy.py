"""The deployment side of a per-robot frequency ceiling (``[env] frequency_max_hz``): the ONNX metadata that
``manyquad export`` writes round trips, and the deployment controller maps a robot's action onto the ceiling its
file records (the env side: tests/test_env_frequency_ceiling.py)."""

import re

import numpy as np
import onnx
import pytest
from evaluation_helpers import linear_policy

from manyquad.control import numpy_control as nc
from manyquad.envs import CpgConfig
from manyquad.policy.deploy import (
    FREQUENCY_MAX_METADATA,
    DeploymentController,
    SensorReadings,
    per_robot_from_metadata,
    per_robot_metadata,
)
from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

F_MAX_HZ = 5.0


def _standing(joints: int) -> SensorReadings:
    return SensorReadings(
        base_quat=np.array([0.0, 0.0, 0.0, 1.0]),
        base_lin_vel_b=np.zeros(3),
        base_ang_vel_b=np.zeros(3),
        joint_q=np.zeros(joints),
        foot_contact=np.ones(4),
    )


def test_the_ceiling_metadata_round_trips_random_values_and_names_a_bad_key():
    rng = np.random.default_rng()
    ceilings = {name: float(rng.uniform(1.0, 20.0)) for name in ("spot_micro", "b1")}
    recorded = per_robot_metadata(FREQUENCY_MAX_METADATA, ceilings)
    assert set(recorded) == {FREQUENCY_MAX_METADATA + name for name in ceilings}
    assert per_robot_from_metadata(FREQUENCY_MAX_METADATA, {**recorded, "manyquad.pd_gain_scale.b1": "2.0"}) == ceilings
    key = FREQUENCY_MAX_METADATA + "b1"
    with pytest.raises(ValueError, match=re.escape(f"p.onnx: {key} must be a finite positive number, got 'x'")):
        per_robot_from_metadata(FREQUENCY_MAX_METADATA, {key: "x"}, source="p.onnx")


def test_the_deployment_controller_maps_onto_the_recorded_ceiling(tmp_path):
    """A file that records Spot-Micro at 7 Hz: the controller for Spot-Micro takes 7, one for A1 the paper's 5, an
    explicit value wins, and a recorded ceiling below the floor is refused naming the file."""
    path = linear_policy(tmp_path / "p.onnx", 53, 8)
    model = onnx.load(str(path))
    onnx.helper.set_model_props(model, per_robot_metadata(FREQUENCY_MAX_METADATA, {"spot_micro": 7.0}))
    onnx.save(model, str(path))
    spot, a1 = (load_robot_usd(robot_usd_path(name)) for name in ("spot_micro", "a1"))
    assert DeploymentController(spot.params, spot.geometry, path).f_max_hz == 7.0
    assert DeploymentController(a1.params, a1.geometry, path).f_max_hz == F_MAX_HZ
    assert DeploymentController(spot.params, spot.geometry, path, frequency_max_hz=6.0).f_max_hz == 6.0
    controller = DeploymentController(spot.params, spot.geometry, path)
    controller.step(_standing(spot.params.dof))  # the zero policy: every action 0, the middle of the range
    np.testing.assert_allclose(controller.omega, 2.0 * np.pi * 3.5, rtol=1e-6)
    action = np.array([0.0] * 4 + [1.0, -1.0, 0.0, 2.0], dtype=np.float32)
    omega = nc.action_to_cpg_command(action, f_max_hz=7.0)[1]
    np.testing.assert_allclose(omega, 2.0 * np.pi * np.array([7.0, 0.0, 3.5, 7.0]), rtol=1e-6)
    with pytest.raises(ValueError, match=r"p\.onnx: f_max_hz\['spot_micro'\] must be a number in \(1\.0, 20\.0\]"):
        floor = CpgConfig(frequency_min_hz=1.0)
        DeploymentController(spot.params, spot.geometry, path, cpg=floor, frequency_max_hz=1.0)
