"""``manyquad export``: the ONNX policy gives the torch actor's mean action (normalizer included)."""

from __future__ import annotations

import numpy as np
import onnxruntime
import pytest
import torch
from tensordict import TensorDict

from manyquad.policy.export import load_actor

ATOL, RTOL = 1e-5, 1e-6
"""float32 on both sides: outputs reach |50| on these inputs, where onnxruntime's and torch's summation orders
differ by a few float32 ulps (1.1e-5 at -37.6 on one CPU); a wrong export is off by far more."""


@pytest.mark.parametrize(
    ("policy", "sizes"), [(("checkpoint", "onnx_policy"), (53, 8)), (("omni_checkpoint", "omni_onnx_policy"), (64, 16))]
)
def test_onnx_matches_torch_on_random_observations(request, policy, sizes):
    """The paper's policy, and the omni one: the velocity command is the observation's last 3 entries, the 16
    actions end with the stride directions (``kernels/observation_layout.py``, ``kernels/action_layout.py``)."""
    checkpoint, onnx_policy = (request.getfixturevalue(name) for name in policy)
    actor, obs_dim, num_actions = load_actor(checkpoint)
    assert (obs_dim, num_actions) == sizes
    session = onnxruntime.InferenceSession(str(onnx_policy), providers=["CPUExecutionProvider"])
    (inp,), (out,) = session.get_inputs(), session.get_outputs()
    assert (inp.name, out.name) == ("obs", "actions")
    rng = np.random.default_rng(0)
    for batch in (1, 7, 256):  # the batch dimension is dynamic
        obs = (rng.normal(size=(batch, obs_dim)) * rng.choice([0.1, 1.0, 5.0], size=(batch, 1))).astype(np.float32)
        got = session.run(None, {"obs": obs})[0]
        with torch.inference_mode():
            t = torch.from_numpy(obs)
            want = actor(TensorDict({"policy": t, "critic": t}, batch_size=[batch])).numpy()
        assert got.shape == (batch, num_actions)
        np.testing.assert_allclose(got, want, atol=ATOL, rtol=RTOL)


def test_onnx_holds_the_trained_normalizer(checkpoint, onnx_policy):
    """A policy whose normalizer statistics were dropped would differ: the check above is not vacuous."""
    actor, obs_dim, _ = load_actor(checkpoint)
    normalizer = actor.obs_normalizer
    assert not torch.allclose(normalizer._mean, torch.zeros_like(normalizer._mean))
    session = onnxruntime.InferenceSession(str(onnx_policy), providers=["CPUExecutionProvider"])
    obs = np.random.default_rng(1).normal(size=(16, obs_dim)).astype(np.float32)
    with torch.inference_mode():
        raw = actor.mlp(torch.from_numpy(obs))
        want = actor.distribution.deterministic_output(raw).numpy() if actor.distribution else raw.numpy()
    assert np.abs(session.run(None, {"obs": obs})[0] - want).max() > 1e-3


def test_the_cpg_filters_travel_with_the_onnx_policy(checkpoint, onnx_policy, tmp_path):
    """A policy trained with ``[env.cpg] frequency_tau_s`` / ``amplitude_tau_s`` / ``frequency_min_hz`` /
    ``phase_coupling`` / ``coupling_gait`` records them in the ONNX metadata, and the deployment controller filters,
    maps and couples with them; a file without them (the paper CPG's) means none; a config overrides."""
    from manyquad.envs import CpgConfig
    from manyquad.policy.deploy import (
        AMPLITUDE_TAU_METADATA,
        FREQUENCY_MIN_METADATA,
        FREQUENCY_TAU_METADATA,
        DeploymentController,
    )
    from manyquad.policy.export import export_onnx
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    cpg = {
        "frequency_tau_s": 0.2,
        "amplitude_tau_s": 0.05,
        "frequency_min_hz": 1.5,
        "phase_coupling": 3.0,
        "coupling_gait": "bound",
    }
    state["infos"]["train_config"]["env"]["cpg"] = cpg
    filtered = tmp_path / "filtered.pt"
    torch.save(state, filtered)
    path, _, _ = export_onnx(filtered, tmp_path / "filtered.onnx")
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    metadata = session.get_modelmeta().custom_metadata_map
    keys = (FREQUENCY_TAU_METADATA, AMPLITUDE_TAU_METADATA, FREQUENCY_MIN_METADATA)
    assert tuple(metadata[key] for key in keys) == ("0.2", "0.05", "1.5")
    assert (metadata["manyquad.cpg.phase_coupling"], metadata["manyquad.cpg.coupling_gait"]) == ("3.0", "bound")
    asset = load_robot_usd(robot_usd_path("a1"))
    deployed = DeploymentController(asset.params, asset.geometry, path)
    assert deployed.frequency_gain == pytest.approx(1.0 - np.exp(-0.01 / 0.2), rel=1e-12)
    assert deployed.amplitude_gain == pytest.approx(1.0 - np.exp(-0.01 / 0.05), rel=1e-12)
    assert deployed.cpg == CpgConfig(**cpg)
    np.testing.assert_allclose(deployed.gait_offsets, [0.0, 0.0, np.pi, np.pi], rtol=1e-7)
    unfiltered = DeploymentController(asset.params, asset.geometry, onnx_policy)
    assert (unfiltered.frequency_gain, unfiltered.amplitude_gain) == (1.0, 1.0)
    assert unfiltered.cpg == CpgConfig()
    overridden = DeploymentController(asset.params, asset.geometry, path, cpg=CpgConfig(frequency_tau_s=0.1))
    assert (overridden.frequency_tau_s, overridden.amplitude_tau_s, overridden.cpg.frequency_min_hz) == (0.1, 0.0, 0.0)
