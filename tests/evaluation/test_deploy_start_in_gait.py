"""The deployment side of ``[env.reset] start_in_gait``: ``manyquad export`` records it in the ONNX metadata, and the
deployment controller then starts its oscillators in the coupling gait's phases, where the env starts them
(``tests/test_env.py::test_start_in_gait_shifts_the_gait_by_the_first_legs_draw_and_changes_nothing_else``)."""

import re
from pathlib import Path

import numpy as np
import onnx
import pytest
from evaluation_helpers import linear_policy

from manyquad.control.numpy_control import gait_phase_offsets
from manyquad.envs import CpgConfig
from manyquad.policy.deploy import (
    START_IN_GAIT_METADATA,
    DeploymentController,
    start_in_gait_from_metadata,
    start_in_gait_metadata,
)
from manyquad.policy.export import export_onnx
from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

GAIT_POLICY = Path(__file__).resolve().parents[2] / "policies" / "smooth.pt"


def test_the_start_metadata_round_trips_and_names_a_bad_value():
    assert start_in_gait_metadata(False) == {}
    assert start_in_gait_from_metadata(start_in_gait_metadata(True)) is True
    assert start_in_gait_from_metadata({}) is False
    with pytest.raises(ValueError, match=re.escape(f"p.onnx: {START_IN_GAIT_METADATA} must be '0' or '1', got 'yes'")):
        start_in_gait_from_metadata({START_IN_GAIT_METADATA: "yes"}, source="p.onnx")


@pytest.mark.parametrize("gait", ["trot", "walk"])
def test_the_controller_starts_in_the_recorded_gait_and_an_explicit_phase_wins(tmp_path, gait):
    path = linear_policy(tmp_path / "p.onnx", 53, 8)
    a1 = load_robot_usd(robot_usd_path("a1"))
    cpg = CpgConfig(phase_coupling=4.0, coupling_gait=gait)
    assert np.all(DeploymentController(a1.params, a1.geometry, path, cpg=cpg).theta == 0.0)  # no record: the paper's
    model = onnx.load(str(path))
    onnx.helper.set_model_props(model, start_in_gait_metadata(True))
    onnx.save(model, str(path))
    controller = DeploymentController(a1.params, a1.geometry, path, cpg=cpg)
    np.testing.assert_allclose(controller.theta, gait_phase_offsets(gait), atol=1e-6)
    controller.theta[:] = 1.0  # a later episode starts there again
    controller.reset()
    np.testing.assert_allclose(controller.theta, gait_phase_offsets(gait), atol=1e-6)
    chosen = np.random.default_rng().uniform(0.0, 2.0 * np.pi, 4)
    explicit = DeploymentController(a1.params, a1.geometry, path, cpg=cpg, initial_phase=chosen)
    np.testing.assert_allclose(explicit.theta, chosen, atol=1e-6)


def test_export_records_the_committed_gait_policys_start(tmp_path):
    path, _, _ = export_onnx(GAIT_POLICY, tmp_path / "gait.onnx")
    recorded = {prop.key: prop.value for prop in onnx.load(str(path)).metadata_props}
    assert recorded[START_IN_GAIT_METADATA] == "1"
    spot = load_robot_usd(robot_usd_path("spot"))
    controller = DeploymentController(spot.params, spot.geometry, path)  # the recorded CPG: the trot coupling
    np.testing.assert_allclose(controller.theta, gait_phase_offsets("trot"), atol=1e-6)
