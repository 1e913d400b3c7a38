"""kernels/pattern.py against the paper's pattern-formation equations, in float64 numpy."""

import numpy as np
import warp as wp

from manyquad.kernels import pattern
from manyquad.kernels.constants import MU_MAX, MU_MIN
from manyquad.kernels.structs import filled

W = 256


def _arr(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _reference(r, theta, h, step, clearance, penetration, x_off, y_lateral):
    """The equations, written out independently in float64: (W, 4, 3)."""
    s = np.clip((r - MU_MIN) / (MU_MAX - MU_MIN), 0.0, 1.0)
    sign = np.array([1.0, 1.0, -1.0, -1.0])  # front legs +x_off, hind legs -x_off
    x = sign[None, :] * x_off[:, None] - step[:, None] * s * np.cos(theta)
    sin = np.sin(theta)
    z = np.where(sin > 0.0, -h[:, None] + clearance[:, None] * sin, -h[:, None] + penetration[:, None] * sin)
    return np.stack([x, y_lateral, z], axis=-1)


def _model(device: str, h, step, clearance, penetration, x_off, y_lateral) -> pattern.PatternModel:
    """The kernels' per-world pattern parameters (float32 arrays on ``device``)."""
    values = (h, step, clearance, penetration, x_off, y_lateral)
    names = ("height", "step_length", "clearance", "penetration", "x_offset", "y_lateral")
    return filled(pattern.PatternModel, **{name: _arr(x, device) for name, x in zip(names, values, strict=True)})


def test_foot_target_matches_the_equations(device, rng):
    g = rng.gen
    r = g.uniform(0.0, 5.0, (W, 4))  # covers s < 0, 0 <= s <= 1 and s > 1 before the clip
    theta = g.uniform(0.0, 2.0 * np.pi, (W, 4))
    theta[0] = [0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi]
    r[1] = [MU_MIN, MU_MAX, 0.5 * (MU_MIN + MU_MAX), 0.0]
    h, step = g.uniform(0.15, 1.0, W), g.uniform(0.0, 0.3, W)
    clearance, penetration = g.uniform(0.02, 0.15, W), g.uniform(0.0, 0.03, W)
    x_off = g.uniform(0.0, 0.15, W)
    y_lateral = g.uniform(0.0, 0.2, (W, 4)) * np.array([1.0, -1.0, 1.0, -1.0])  # left +, right -
    inputs32 = [x.astype(np.float32) for x in (r, theta, h, step, clearance, penetration, x_off, y_lateral)]
    r, theta, h, step, clearance, penetration, x_off, y_lateral = (x.astype(np.float64) for x in inputs32)

    out = wp.zeros((W, 4), dtype=wp.vec3, device=device)
    wp.launch(
        pattern.foot_target,
        dim=(W, 4),
        inputs=[
            _model(device, h, step, clearance, penetration, x_off, y_lateral),
            _arr(r, device),
            _arr(theta, device),
        ],
        outputs=[out],
        device=device,
    )
    ref = _reference(r, theta, h, step, clearance, penetration, x_off, y_lateral)
    np.testing.assert_allclose(out.numpy(), ref, atol=2e-6, rtol=0.0, err_msg=rng.msg)

    sin = np.sin(theta)
    assert (sin > 0.1).any() and (sin < -0.1).any(), "both swing and stance branches must be exercised"
    s = (r - MU_MIN) / (MU_MAX - MU_MIN)
    assert (s < 0.0).any() and (s > 1.0).any() and ((s > 0.1) & (s < 0.9)).any(), "s must hit both clips"


def _unit_disk(ax: np.ndarray, ay: np.ndarray) -> np.ndarray:
    d = np.stack([np.clip(ax, -1.0, 1.0), np.clip(ay, -1.0, 1.0)], axis=-1)
    return d / np.maximum(1.0, np.linalg.norm(d, axis=-1, keepdims=True))


def test_stride_direction_matches_numpy(device, rng):
    g = rng.gen
    action = g.uniform(-2.0, 2.0, (W, 16)).astype(np.float32)
    action[0, 8:] = 0.0  # no direction: stepping in place
    out = wp.zeros((W, 4), dtype=wp.vec2, device=device)
    wp.launch(
        pattern.action_to_stride_direction, dim=(W, 4), inputs=[_arr(action, device)], outputs=[out], device=device
    )
    a = action.astype(np.float64)
    expected = _unit_disk(a[:, 8:12], a[:, 12:16])
    np.testing.assert_allclose(out.numpy(), expected, atol=1e-6, err_msg=rng.msg)
    assert (np.linalg.norm(out.numpy(), axis=-1) <= 1.0 + 1e-6).all() and (out.numpy()[0] == 0.0).all()
    assert (np.linalg.norm(expected, axis=-1) > 0.999).any() and (np.linalg.norm(expected, axis=-1) < 0.9).any()


def test_steered_foot_target_matches_the_equations_and_the_paper_s_along_x(device, rng):
    g = rng.gen
    r = g.uniform(0.0, 5.0, (W, 4))
    theta = g.uniform(0.0, 2.0 * np.pi, (W, 4))
    h, step = g.uniform(0.15, 1.0, W), g.uniform(0.0, 0.3, W)
    clearance, penetration = g.uniform(0.02, 0.15, W), g.uniform(0.0, 0.03, W)
    x_off = g.uniform(0.0, 0.15, W)
    y_lateral = g.uniform(0.0, 0.2, (W, 4)) * np.array([1.0, -1.0, 1.0, -1.0])
    u = _unit_disk(g.uniform(-1.5, 1.5, (W, 4)), g.uniform(-1.5, 1.5, (W, 4)))
    u[0] = [1.0, 0.0]  # the paper's direction
    inputs32 = [x.astype(np.float32) for x in (r, theta, h, step, clearance, penetration, x_off, y_lateral, u)]
    r, theta, h, step, clearance, penetration, x_off, y_lateral, u = (x.astype(np.float64) for x in inputs32)
    params = [_model(device, h, step, clearance, penetration, x_off, y_lateral), _arr(r, device), _arr(theta, device)]

    out = wp.zeros((W, 4), dtype=wp.vec3, device=device)
    direction = wp.array(u.astype(np.float32), dtype=wp.vec2, device=device)
    omega = _arr(g.uniform(0.0, 30.0, (W, 4)), device)  # read only with the lift on
    inputs = [*params, direction, omega, 0.0]
    wp.launch(pattern.foot_target_steered, dim=(W, 4), inputs=inputs, outputs=[out], device=device)
    base = _reference(r, theta, h, step, clearance, penetration, x_off, y_lateral)
    s = np.clip((r - MU_MIN) / (MU_MAX - MU_MIN), 0.0, 1.0)
    stride = step[:, None] * s * np.cos(theta)
    sign = np.array([1.0, 1.0, -1.0, -1.0])
    expected = base.copy()
    expected[..., 0] = sign * x_off[:, None] - stride * u[..., 0]
    expected[..., 1] = y_lateral - stride * u[..., 1]
    np.testing.assert_allclose(out.numpy(), expected, atol=2e-6, rtol=0.0, err_msg=rng.msg)

    paper = wp.zeros((W, 4), dtype=wp.vec3, device=device)
    wp.launch(pattern.foot_target, dim=(W, 4), inputs=params, outputs=[paper], device=device)
    np.testing.assert_array_equal(out.numpy()[0], paper.numpy()[0])  # u = (1, 0): the paper's targets, bit for bit


def test_swing_lift_scales_the_lift_and_depth_with_the_phase_rate(device, rng):
    """``[env.cpg] swing_lift_full_hz``: below the full rate the swing lift and the stance depth scale with omega;
    at omega = 0 every foot is at -h; the factor is clipped to [0, 1]; off (0) is the earlier target bit for bit."""
    g = rng.gen
    r, theta = g.uniform(0.0, 5.0, (W, 4)), g.uniform(0.0, 2.0 * np.pi, (W, 4))
    h, step = g.uniform(0.15, 1.0, W), g.uniform(0.0, 0.3, W)
    clearance, penetration = g.uniform(0.02, 0.15, W), g.uniform(0.005, 0.03, W)
    x_off = g.uniform(0.0, 0.15, W)
    y_lateral = g.uniform(0.0, 0.2, (W, 4)) * np.array([1.0, -1.0, 1.0, -1.0])
    u = _unit_disk(g.uniform(-1.5, 1.5, (W, 4)), g.uniform(-1.5, 1.5, (W, 4)))
    full_rate = float(np.float32(2.0 * np.pi * g.uniform(0.5, 3.0)))
    omega = g.uniform(-1.0, 2.0, (W, 4)) * full_rate  # below 0, inside and above the full rate
    omega[0] = 0.0  # a stopped world
    inputs32 = [x.astype(np.float32) for x in (r, theta, h, step, clearance, penetration, x_off, y_lateral, u, omega)]
    r, theta, h, step, clearance, penetration, x_off, y_lateral, u, omega = (x.astype(np.float64) for x in inputs32)
    params = [_model(device, h, step, clearance, penetration, x_off, y_lateral), _arr(r, device), _arr(theta, device)]
    direction = wp.array(u.astype(np.float32), dtype=wp.vec2, device=device)

    def launch(rate: float) -> np.ndarray:
        out = wp.zeros((W, 4), dtype=wp.vec3, device=device)
        inputs = [*params, direction, _arr(omega, device), rate]
        wp.launch(pattern.foot_target_steered, dim=(W, 4), inputs=inputs, outputs=[out], device=device)
        return out.numpy()

    lifted, off = launch(full_rate), launch(0.0)
    factor = np.clip(omega / full_rate, 0.0, 1.0)
    sin = np.sin(theta)
    z = np.where(sin > 0.0, clearance[:, None] * factor * sin, penetration[:, None] * factor * sin) - h[:, None]
    np.testing.assert_allclose(lifted[..., 2], z, atol=2e-6, rtol=0.0, err_msg=rng.msg)
    np.testing.assert_array_equal(lifted[..., :2], off[..., :2])  # the stride is the policy's, lift or not
    np.testing.assert_allclose(lifted[0, :, 2], -h[0], atol=1e-6, err_msg=rng.msg)  # stopped: all four feet down
    assert ((factor > 0.1) & (factor < 0.9)).any() and (factor == 0.0).sum() > 4 and (factor == 1.0).any()
    expected_off = _reference(r, theta, h, step, clearance, penetration, x_off, y_lateral)[..., 2]
    np.testing.assert_allclose(off[..., 2], expected_off, atol=2e-6, rtol=0.0, err_msg=rng.msg)
    assert np.abs(lifted[..., 2] - off[..., 2]).max() > 1e-3, "the lift must change the targets below the full rate"
