"""kernels/base_motion.py: the motion row's layout and its heading-frame velocity against numpy."""

import numpy as np
import warp as wp

from manyquad.kernels import base_motion as bm

W = 256


@wp.kernel
def _heading_velocity(d_in: wp.array[wp.vec3], dt: float, v_out: wp.array[wp.vec2]):
    i = wp.tid()
    d = d_in[i]
    v_out[i] = bm.heading_frame_velocity(d[0], d[1], d[2], dt)


def test_motion_layout_columns_are_the_table_s():
    names = [name for name, _ in bm.MOTION_LAYOUT]
    assert len(set(names)) == len(names)
    assert bm.MOTION_DIM == sum(size for _, size in bm.MOTION_LAYOUT) == bm.M_DIM
    starts = np.cumsum([0] + [size for _, size in bm.MOTION_LAYOUT])[:-1]
    assert dict(zip(names, starts.tolist(), strict=True)) == bm.MOTION_COLUMN
    assert (bm.M_LIN_VEL_H, bm.M_YAW_RATE, bm.M_POWER) == tuple(
        bm.MOTION_COLUMN[n] for n in ("lin_vel_h", "yaw_rate", "power")
    )


def test_heading_frame_velocity_matches_numpy(device, rng):
    g = rng.gen
    d = np.stack([g.normal(0, 0.02, W), g.normal(0, 0.02, W), g.uniform(-np.pi, np.pi, W)], axis=1)
    out = wp.zeros(W, dtype=wp.vec2, device=device)
    wp.launch(
        _heading_velocity,
        dim=W,
        inputs=[wp.array(d.astype(np.float32), dtype=wp.vec3, device=device), 0.01],
        outputs=[out],
        device=device,
    )
    d = d.astype(np.float32).astype(np.float64)
    c, s = np.cos(d[:, 2]), np.sin(d[:, 2])
    expected = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1) / 0.01
    np.testing.assert_allclose(out.numpy(), expected, rtol=1e-5, atol=1e-5, err_msg=rng.msg)
    # Moving along the heading reads as pure v_x.
    heading = d[:, 2]
    along = np.stack([np.cos(heading) * 0.01, np.sin(heading) * 0.01, heading], axis=1)
    wp.launch(
        _heading_velocity,
        dim=W,
        inputs=[wp.array(along.astype(np.float32), dtype=wp.vec3, device=device), 0.01],
        outputs=[out],
        device=device,
    )
    np.testing.assert_allclose(out.numpy(), np.tile([1.0, 0.0], (W, 1)), atol=1e-5)
