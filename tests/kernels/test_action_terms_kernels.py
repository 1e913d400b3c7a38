"""kernels/action_terms.py: the action terms against float64 numpy, on fresh random inputs."""

import numpy as np
import warp as wp

from manyquad.kernels import action_terms

W = 256
COLUMNS = 10


def _f32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _launch(kernel, weight: float, column: int, inputs: list, sentinel: np.ndarray, device: str) -> np.ndarray:
    terms = _f32(sentinel, device)
    wp.launch(kernel, dim=W, inputs=[weight, column, *inputs], outputs=[terms], device=device)
    got = terms.numpy().astype(np.float64)
    others = [c for c in range(COLUMNS) if c != column]
    np.testing.assert_array_equal(got[:, others], sentinel[:, others].astype(np.float32))  # other columns untouched
    return got[:, column]


def test_action_bound_term_matches_numpy(device, rng):
    g = rng.gen
    actions = int(g.choice([8, 16]))
    raw = g.normal(0.0, 3.0, (W, actions))
    raw[0] = 1e30  # far beyond the range: the cap keeps the term finite
    raw[1] = g.uniform(-1.0, 1.0, actions)  # inside the range: no bound term
    weight, column = float(g.uniform(0.0, 0.1)), int(g.integers(0, COLUMNS))
    got = _launch(
        action_terms.action_bound_term, weight, column, [_f32(raw, device)], g.uniform(-1, 1, (W, COLUMNS)), device
    )
    raw32 = raw.astype(np.float32).astype(np.float64)
    bound = np.sum(np.clip(np.abs(raw32) - 1.0, 0.0, float(action_terms.EXCESS_CAP)) ** 2, axis=1)
    np.testing.assert_allclose(got, -weight * bound, rtol=2e-6, atol=1e-7, err_msg=rng.msg)
    assert got[1] == 0.0, rng.msg
    assert np.isfinite(got[0]) and got[0] == -np.float32(weight) * np.float32(1e4 * actions), rng.msg


def test_action_rate_term_matches_numpy(device, rng):
    g = rng.gen
    actions = int(g.choice([8, 16]))
    applied = g.uniform(-1.0, 1.0, (W, actions))
    previous = g.uniform(-1.0, 1.0, (W, actions))
    previous[2] = applied[2]  # a steady command: no rate term
    weight, column = float(g.uniform(0.0, 0.1)), int(g.integers(0, COLUMNS))
    inputs = [_f32(applied, device), _f32(previous, device)]
    got = _launch(action_terms.action_rate_term, weight, column, inputs, g.uniform(-1, 1, (W, COLUMNS)), device)
    rate = np.sum((applied.astype(np.float32).astype(np.float64) - previous.astype(np.float32)) ** 2, axis=1)
    np.testing.assert_allclose(got, -weight * rate, rtol=2e-6, atol=1e-7, err_msg=rng.msg)
    assert got[2] == 0.0, rng.msg


def test_frequency_spread_term_matches_numpy(device, rng):
    g = rng.gen
    actions = int(g.choice([8, 16]))
    applied = g.uniform(-1.0, 1.0, (W, actions))
    applied[3, 4:8] = applied[3, 4]  # every leg at one frequency: no spread term, whatever the amplitudes
    weight, column = float(g.uniform(0.0, 0.1)), int(g.integers(0, COLUMNS))
    got = _launch(
        action_terms.frequency_spread_term,
        weight,
        column,
        [_f32(applied, device)],
        g.uniform(-1, 1, (W, COLUMNS)),
        device,
    )
    frequency = applied.astype(np.float32).astype(np.float64)[:, 4:8]  # the layout's frequency block
    spread = np.sum((frequency - frequency.mean(axis=1, keepdims=True)) ** 2, axis=1)
    np.testing.assert_allclose(got, -weight * spread, rtol=2e-5, atol=1e-7, err_msg=rng.msg)
    assert abs(got[3]) < 1e-7, rng.msg


def test_zero_command_frequency_term_matches_numpy(device, rng):
    g = rng.gen
    actions = int(g.choice([8, 16]))
    applied = g.uniform(-1.5, 1.5, (W, actions))  # beyond [-1, 1] too: the term reads the clipped frequency
    command = g.uniform(-1.0, 1.0, (W, 3))
    zero = g.random(W) < 0.5
    command[zero] = 0.0
    command[~zero & (g.random(W) < 0.3), :2] = 0.0  # a turn in place is not the zero command
    applied[0, 4:8], command[0] = -1.0, 0.0  # every leg stopped under the zero command: no cost
    weight, column, dt = float(g.uniform(0.0, 5.0)), int(g.integers(0, COLUMNS)), float(g.choice([0.01, 0.02]))
    inputs = [dt, _f32(applied, device), _f32(command, device)]
    got = _launch(
        action_terms.zero_command_frequency_term, weight, column, inputs, g.uniform(-1, 1, (W, COLUMNS)), device
    )
    frequency = np.clip(applied.astype(np.float32).astype(np.float64)[:, 4:8], -1.0, 1.0)
    is_zero = np.all(command.astype(np.float32) == 0.0, axis=1)
    expected = np.where(is_zero, -weight * np.mean((frequency + 1.0) / 2.0, axis=1) * dt, 0.0)
    np.testing.assert_allclose(got, expected, rtol=2e-6, atol=1e-9, err_msg=rng.msg)
    assert got[0] == 0.0 and (got[~is_zero] == 0.0).all() and (got[is_zero][1:] < 0.0).any(), rng.msg
