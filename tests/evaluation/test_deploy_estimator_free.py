"""An estimator-free policy (``[env] actor_observes_lin_vel = false``) on the deployment side: ``manyquad export``
records the setting in the ONNX metadata, and the deployment controller assembles the observation without
``root_lin_vel_b`` (``test_deploy_equivalence.py``, ``estimator_free``, compares it with the env's actor
observation); a file whose metadata and input size disagree is refused, naming it."""

import re

import numpy as np
import onnx
import pytest
import torch
from evaluation_helpers import linear_policy

from manyquad.errors import CheckpointError
from manyquad.policy.deploy import (
    ACTOR_OBSERVES_LIN_VEL_METADATA,
    DeploymentController,
    SensorReadings,
    actor_observes_lin_vel_from_metadata,
    actor_observes_lin_vel_metadata,
)
from manyquad.policy.export import export_onnx
from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path


def _recorded(path) -> dict[str, str]:
    return {prop.key: prop.value for prop in onnx.load(str(path)).metadata_props}


def _with_metadata(path, metadata: dict[str, str]):
    model = onnx.load(str(path))
    onnx.helper.set_model_props(model, metadata)
    onnx.save(model, str(path))
    return path


def _sensors(base_lin_vel_b) -> SensorReadings:
    """A 12-joint robot's readings: base level, joints at 0, every foot in contact."""
    return SensorReadings(
        base_quat=np.array([0.0, 0.0, 0.0, 1.0]),
        base_lin_vel_b=base_lin_vel_b,
        base_ang_vel_b=np.array([0.1, -0.2, 0.3]),
        joint_q=np.zeros(12),
        foot_contact=np.ones(4),
    )


def test_the_velocity_metadata_round_trips_and_names_a_bad_value():
    for observes in (True, False):
        assert actor_observes_lin_vel_from_metadata(actor_observes_lin_vel_metadata(observes)) is observes
    assert actor_observes_lin_vel_metadata(False) == {ACTOR_OBSERVES_LIN_VEL_METADATA: "0"}
    assert actor_observes_lin_vel_from_metadata({}) is None  # a file exported before the key
    message = f"p.onnx: {ACTOR_OBSERVES_LIN_VEL_METADATA} must be '0' or '1', got 'false'"
    with pytest.raises(ValueError, match=re.escape(message)):
        actor_observes_lin_vel_from_metadata({ACTOR_OBSERVES_LIN_VEL_METADATA: "false"}, source="p.onnx")


def test_export_records_whether_the_actor_observes_the_velocity(
    estimator_free_onnx_policy, onnx_policy, checkpoint, tmp_path
):
    assert _recorded(estimator_free_onnx_policy)[ACTOR_OBSERVES_LIN_VEL_METADATA] == "0"
    assert _recorded(onnx_policy)[ACTOR_OBSERVES_LIN_VEL_METADATA] == "1"
    a1 = load_robot_usd(robot_usd_path("a1"))
    free = DeploymentController(a1.params, a1.geometry, estimator_free_onnx_policy)
    assert (free.obs_dim, free.observes_lin_vel, free.observes_heading, free.observes_command) == (
        50,
        False,
        False,
        False,
    )
    full = DeploymentController(a1.params, a1.geometry, onnx_policy)
    assert (full.obs_dim, full.observes_lin_vel) == (53, True)
    # a checkpoint of an older manyquad, without the key in its train_config, observes the velocity
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    state["infos"]["train_config"]["env"].pop("actor_observes_lin_vel", None)
    older = tmp_path / "older.pt"
    torch.save(state, older)
    path, obs_size, _ = export_onnx(older, tmp_path / "older.onnx")
    assert obs_size == 53 and _recorded(path)[ACTOR_OBSERVES_LIN_VEL_METADATA] == "1"


def test_the_estimator_free_observation_leaves_out_the_velocity_and_needs_none(estimator_free_onnx_policy, onnx_policy):
    a1 = load_robot_usd(robot_usd_path("a1"))
    free = DeploymentController(a1.params, a1.geometry, estimator_free_onnx_policy)
    full = DeploymentController(a1.params, a1.geometry, onnx_policy)
    observed = full.observe(_sensors(np.array([0.5, -0.4, 0.3])))
    np.testing.assert_array_equal(free.observe(_sensors(None)), np.delete(observed, [3, 4, 5]))
    free.step(_sensors(None))  # the policy runs without a velocity
    with pytest.raises(ValueError, match="observes the base's linear velocity: base_lin_vel_b is None"):
        full.observe(_sensors(None))


def test_a_file_without_the_key_keeps_the_size_based_layout(tmp_path):
    a1 = load_robot_usd(robot_usd_path("a1"))
    controller = DeploymentController(a1.params, a1.geometry, linear_policy(tmp_path / "old.onnx", 53, 8))
    assert (controller.observes_lin_vel, controller.observes_command) == (True, False)
    recorded = _with_metadata(linear_policy(tmp_path / "free.onnx", 53, 8), actor_observes_lin_vel_metadata(False))
    controller = DeploymentController(a1.params, a1.geometry, recorded)  # 53 = 50 + the command
    assert (controller.observes_lin_vel, controller.observes_command) == (False, True)


@pytest.mark.parametrize(
    ("observes", "obs_dim", "action_dim", "sizes"),
    [(False, 58, 8, "50, 52, 53, 55"), (True, 50, 8, "53, 55, 56, 58"), (False, 64, 16, "58, 60, 61, 63")],
)
def test_a_policy_whose_metadata_and_size_disagree_is_refused_naming_the_file(
    tmp_path, observes, obs_dim, action_dim, sizes
):
    path = _with_metadata(
        linear_policy(tmp_path / "disagrees.onnx", obs_dim, action_dim), actor_observes_lin_vel_metadata(observes)
    )
    a1 = load_robot_usd(robot_usd_path("a1"))
    message = (
        rf"^{re.escape(str(path))}: its metadata {re.escape(ACTOR_OBSERVES_LIN_VEL_METADATA)} = {int(observes)} says"
        rf" .* with {action_dim} actions makes {sizes} observation entries, but the policy takes {obs_dim}: the"
        r" metadata and the policy disagree"
    )
    with pytest.raises(ValueError, match=message):
        DeploymentController(a1.params, a1.geometry, path)


def test_export_refuses_a_checkpoint_whose_config_and_actor_disagree(checkpoint, tmp_path):
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    state["infos"]["train_config"]["env"]["actor_observes_lin_vel"] = False  # the actor still takes 53
    wrong = tmp_path / "wrong.pt"
    torch.save(state, wrong)
    with pytest.raises(CheckpointError, match=r"wrong\.pt: the actor takes 53 observations, .* gives 50"):
        export_onnx(wrong, tmp_path / "wrong.onnx")
