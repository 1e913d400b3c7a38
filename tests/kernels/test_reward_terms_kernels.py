"""kernels/reward_terms.py: every reward term and the sum against float64 numpy, on random motion rows."""

import numpy as np
import pytest
import warp as wp

from manyquad.envs.rewards import TERM_NAMES
from manyquad.kernels import base_motion as bm
from manyquad.kernels import reward_terms as rt

W = 256
COLUMNS = len(TERM_NAMES)


def _f32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _col(motion: np.ndarray, name: str, size: int = 1) -> np.ndarray:
    c = bm.MOTION_COLUMN[name]
    return motion[:, c] if size == 1 else motion[:, c : c + size]


def _random_motion(g: np.random.Generator) -> np.ndarray:
    """Motion rows of plausible magnitudes, float32-representable (the kernels read float32)."""
    m = g.normal(0.0, 1.0, (W, bm.MOTION_DIM))
    m[:, bm.MOTION_COLUMN["finite"]] = 1.0
    m[:, bm.MOTION_COLUMN["progress_x"]] = g.uniform(-0.03, 0.03, W)  # both sides of the cap
    c = bm.MOTION_COLUMN["rpy"]
    m[:, c : c + 3] = g.uniform(-np.pi, np.pi, (W, 3))
    m[:, bm.MOTION_COLUMN["power"]] = g.normal(0.0, 50.0, W)
    return m.astype(np.float32).astype(np.float64)


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(a), np.cos(a))


def _reference(name: str, m: np.ndarray, command: np.ndarray, rpy0: np.ndarray, params: dict) -> np.ndarray:
    """Each term's value (before its weight), written out independently in float64."""
    rpy = _col(m, "rpy", 3)
    if name == "forward":
        return np.minimum(_col(m, "progress_x"), params["forward_max"])
    if name == "overspeed":
        return -np.maximum(_col(m, "progress_x") - params["forward_max"], 0.0)
    if name == "orientation":
        d = rpy - rpy0
        d[:, 2] = _wrap(d[:, 2])
        return -np.linalg.norm(d, axis=1)
    if name == "energy":
        return -np.abs(_col(m, "power"))
    if name == "lin_vel_tracking":
        e = _col(m, "lin_vel_h", 2) - command[:, :2]
        return np.exp(-np.sum(e**2, axis=1) / params["sigma"])
    if name == "yaw_rate_tracking":
        return np.exp(-((_col(m, "yaw_rate") - command[:, 2]) ** 2) / params["sigma"])
    if name == "roll_pitch":
        return -np.linalg.norm(rpy[:, :2], axis=1)
    if name == "lin_vel_z":
        return -(_col(m, "lin_vel_z") ** 2)
    if name == "ang_vel_xy":
        return -np.sum(_col(m, "ang_vel_b", 3)[:, :2] ** 2, axis=1)
    if name in ("lin_vel_progress", "yaw_rate_progress"):
        v, c = (
            (_col(m, "lin_vel_h", 2), command[:, :2])
            if name == "lin_vel_progress"
            else (_col(m, "yaw_rate")[:, None], command[:, 2:])
        )
        speed = np.linalg.norm(c, axis=1)
        along = np.sum(v * c, axis=1) / np.where(speed > 0.0, speed, 1.0)
        return np.where(speed > 0.0, np.minimum(along, speed), 0.0) * params["dt"]
    if name == "lin_vel_abs_error":
        return -np.linalg.norm(_col(m, "lin_vel_h", 2) - command[:, :2], axis=1) * params["dt"]
    if name == "yaw_rate_abs_error":
        return -np.abs(_col(m, "yaw_rate") - command[:, 2]) * params["dt"]
    raise AssertionError(name)


@pytest.mark.parametrize(
    "name",
    [
        "forward",
        "overspeed",
        "orientation",
        "energy",
        "lin_vel_tracking",
        "yaw_rate_tracking",
        "roll_pitch",
        "lin_vel_z",
        "ang_vel_xy",
        "lin_vel_progress",
        "yaw_rate_progress",
        "lin_vel_abs_error",
        "yaw_rate_abs_error",
    ],
)
def test_reward_term_matches_numpy(device, rng, name):
    g = rng.gen
    m = _random_motion(g)
    command = g.uniform(-1.5, 1.5, (W, 3)).astype(np.float32).astype(np.float64)
    command[:4] = np.concatenate([_col(m, "lin_vel_h", 2)[:4], _col(m, "yaw_rate")[:4, None]], axis=1)  # on target
    rpy0 = g.uniform(-np.pi, np.pi, (W, 3)).astype(np.float32).astype(np.float64)
    command[4:8] = 0.0  # zero commands: no direction, no progress
    params = {"forward_max": 0.015, "sigma": float(g.uniform(0.05, 1.0)), "dt": float(g.uniform(0.005, 0.02))}
    weight, column = float(g.uniform(0.01, 10.0)), TERM_NAMES.index(name)
    inputs = {
        "forward": [params["forward_max"], _f32(m, device)],
        "overspeed": [params["forward_max"], _f32(m, device)],
        "orientation": [_f32(m, device), wp.array(rpy0.astype(np.float32), dtype=wp.vec3, device=device)],
        "lin_vel_tracking": [params["sigma"], _f32(m, device), _f32(command, device)],
        "yaw_rate_tracking": [params["sigma"], _f32(m, device), _f32(command, device)],
        "lin_vel_progress": [params["dt"], _f32(m, device), _f32(command, device)],
        "yaw_rate_progress": [params["dt"], _f32(m, device), _f32(command, device)],
        "lin_vel_abs_error": [params["dt"], _f32(m, device), _f32(command, device)],
        "yaw_rate_abs_error": [params["dt"], _f32(m, device), _f32(command, device)],
    }.get(name, [_f32(m, device)])
    sentinel = g.uniform(-1.0, 1.0, (W, COLUMNS))
    terms = _f32(sentinel, device)
    kernel = getattr(rt, f"{name}_term")
    wp.launch(kernel, dim=W, inputs=[weight, column, *inputs], outputs=[terms], device=device)
    got = terms.numpy().astype(np.float64)
    expected = weight * _reference(name, m, command, rpy0, params)
    np.testing.assert_allclose(got[:, column], expected, rtol=1e-5, atol=1e-6 * weight, err_msg=rng.msg)
    others = [c for c in range(COLUMNS) if c != column]
    np.testing.assert_array_equal(got[:, others], sentinel[:, others].astype(np.float32))
    if name.endswith("progress"):
        np.testing.assert_array_equal(got[4:8, column], 0.0)
        # Capped at the command's own progress, and both signs occur (away from the command is a penalty).
        c = command[:, :2] if name == "lin_vel_progress" else command[:, 2:]
        cap = weight * np.linalg.norm(c, axis=1) * params["dt"]
        assert (got[:, column] <= cap * (1 + 1e-5) + 1e-9).all(), rng.msg
        np.testing.assert_allclose(got[:4, column], cap[:4], rtol=1e-5, err_msg=rng.msg)  # on the command: the cap
        assert (got[:, column] < 0.0).any() and (got[:, column] > 0.0).any(), rng.msg
    if name == "overspeed":  # zero at or below the cap, a penalty above it: both occur
        below = _col(m, "progress_x") <= params["forward_max"]
        assert (got[below, column] == 0.0).all() and (got[~below, column] < 0.0).all() and (~below).any(), rng.msg
    if name.endswith("abs_error"):  # 0 on the command, a cost everywhere else
        np.testing.assert_allclose(got[:4, column], 0.0, atol=1e-6 * weight, err_msg=rng.msg)
        assert (got[4:, column] < 0.0).all(), rng.msg
    if name.endswith("tracking"):
        np.testing.assert_allclose(got[:4, column], weight, rtol=1e-6, err_msg=rng.msg)  # on the command: the weight
        # In [0, weight]: exp(-e^2 / sigma) of a large error underflows to 0 in float32 (sigma 0.05, e 3: exp(-180)).
        assert (got[:, column] >= 0.0).all() and (got[:, column] <= np.float32(weight)).all(), rng.msg


@pytest.mark.parametrize("only_positive", [0, 1])
def test_sum_of_terms_matches_numpy(device, rng, only_positive):
    g = rng.gen
    m = _random_motion(g)
    m[3, bm.MOTION_COLUMN["finite"]] = 0.0  # a non-finite world: no reward, its terms zeroed
    terms = g.normal(0.0, 0.1, (W, COLUMNS)).astype(np.float32)
    terms[5, :] = 0.0
    terms_wp = _f32(terms, device)
    reward = wp.zeros(W, dtype=float, device=device)
    wp.launch(
        rt.sum_reward_terms, dim=W, inputs=[only_positive, _f32(m, device), terms_wp], outputs=[reward], device=device
    )
    expected = terms.astype(np.float64).sum(axis=1)
    if only_positive:
        expected = np.maximum(expected, 0.0)
    expected[3] = 0.0
    np.testing.assert_allclose(reward.numpy(), expected, rtol=1e-5, atol=1e-7, err_msg=rng.msg)
    assert (terms_wp.numpy()[3] == 0.0).all() and reward.numpy()[5] == 0.0
    np.testing.assert_array_equal(np.delete(terms_wp.numpy(), 3, axis=0), np.delete(terms, 3, axis=0))
    if only_positive:
        assert (reward.numpy() >= 0.0).all()
    else:
        assert (reward.numpy() < 0.0).any(), rng.msg
