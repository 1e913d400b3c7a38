"""``manyquad export``: the ONNX policy gives the torch actor's mean action (normalizer included)."""

from __future__ import annotations

import numpy as np
import onnxruntime
import pytest
import torch
from tensordict import TensorDict

from manyquad.evaluation.export import load_actor

ATOL = 1e-5


@pytest.mark.parametrize(
    ("policy", "sizes"), [(("checkpoint", "onnx_policy"), (53, 8)), (("omni_checkpoint", "omni_onnx_policy"), (64, 16))]
)
def test_onnx_matches_torch_on_random_observations(request, policy, sizes):
    """The paper's policy, and the omni one: the velocity command is the observation's last 3 entries, the 16
    actions end with the stride directions (``kernels/observation.py``, ``kernels/action_layout.py``)."""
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
        np.testing.assert_allclose(got, want, atol=ATOL, rtol=0)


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
