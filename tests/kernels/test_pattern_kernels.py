"""kernels/pattern.py against the pattern-formation equations of DESIGN.md, in float64 numpy."""

import numpy as np
import warp as wp

from manyquad.kernels import pattern
from manyquad.kernels.cpg import MU_MAX, MU_MIN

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
        inputs=[_arr(x, device) for x in (h, step, clearance, penetration, x_off, y_lateral, r, theta)],
        outputs=[out],
        device=device,
    )
    ref = _reference(r, theta, h, step, clearance, penetration, x_off, y_lateral)
    np.testing.assert_allclose(out.numpy(), ref, atol=2e-6, rtol=0.0, err_msg=rng.msg)

    sin = np.sin(theta)
    assert (sin > 0.1).any() and (sin < -0.1).any(), "both swing and stance branches must be exercised"
    s = (r - MU_MIN) / (MU_MAX - MU_MIN)
    assert (s < 0.0).any() and (s > 1.0).any() and ((s > 0.1) & (s < 0.9)).any(), "s must hit both clips"
