"""kernels/action_terms.py: the action penalty against float64 numpy, on fresh random inputs."""

import numpy as np
import warp as wp

from manyquad.kernels import action_terms

W = 256


def _f32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def test_action_penalty_matches_numpy(device, rng):
    g = rng.gen
    raw = g.normal(0.0, 3.0, (W, 8))
    raw[0] = 1e30  # far beyond the range: the cap keeps the term finite
    raw[1] = g.uniform(-1.0, 1.0, 8)  # inside the range: no bound term
    applied = np.clip(raw, -1.0, 1.0)
    previous = g.uniform(-1.0, 1.0, (W, 8))
    previous[2] = applied[2]  # a steady command: no rate term
    bound_weight, rate_weight, column = float(g.uniform(0.0, 0.1)), float(g.uniform(0.0, 0.1)), 3
    sentinel = g.uniform(-1.0, 1.0, (W, 5))
    terms = _f32(sentinel, device)
    penalty = wp.zeros(W, dtype=float, device=device)
    wp.launch(
        action_terms.action_penalty,
        dim=W,
        inputs=[bound_weight, rate_weight, column, _f32(raw, device), _f32(applied, device), _f32(previous, device)],
        outputs=[penalty, terms],
        device=device,
    )
    applied32 = applied.astype(np.float32).astype(np.float64)
    raw32 = raw.astype(np.float32).astype(np.float64)
    bound = np.sum(np.clip(np.abs(raw32) - 1.0, 0.0, float(action_terms.EXCESS_CAP)) ** 2, axis=1)
    rate = np.sum((applied32 - previous.astype(np.float32)) ** 2, axis=1)
    got = terms.numpy().astype(np.float64)
    np.testing.assert_allclose(got[:, column], -bound_weight * bound, rtol=2e-6, atol=1e-7, err_msg=rng.msg)
    np.testing.assert_allclose(got[:, column + 1], -rate_weight * rate, rtol=2e-6, atol=1e-7, err_msg=rng.msg)
    np.testing.assert_allclose(penalty.numpy(), bound_weight * bound + rate_weight * rate, rtol=2e-6, atol=1e-7)
    np.testing.assert_array_equal(got[:, :column], sentinel[:, :column].astype(np.float32))  # other terms untouched
    assert got[1, column] == 0.0 and got[2, column + 1] == 0.0, rng.msg
    assert np.isfinite(got[0]).all() and got[0, column] == -np.float32(bound_weight) * np.float32(8e4), rng.msg
