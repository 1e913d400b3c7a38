"""kernels/joint_pd.py: the explicit PD law through Newton-style index arrays, against float64 numpy."""

import numpy as np
import warp as wp

from manyquad.kernels import joint_pd

W = 128


def _f32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _i32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.int32), dtype=wp.int32, device=device)


def test_pd_torque_formula_clipping_and_untouched_dofs(device, rng):
    g = rng.gen
    for joints in (12, 16):
        coord_stride, dof_stride = 7 + joints + 2, 6 + joints + 3  # free joint, ours, spare coordinates
        q_index = np.stack([7 + g.permutation(coord_stride - 7)[:joints] for _ in range(W)])
        qd_index = np.stack([6 + g.permutation(dof_stride - 6)[:joints] for _ in range(W)])
        joint_q = g.uniform(-3.0, 3.0, (W, coord_stride)).astype(np.float32)
        joint_qd = g.uniform(-30.0, 30.0, (W, dof_stride)).astype(np.float32)
        q_des = g.uniform(-3.0, 3.0, (W, joints)).astype(np.float32)
        kp, kd = g.uniform(1.0, 300.0, W).astype(np.float32), g.uniform(0.1, 10.0, W).astype(np.float32)
        tau_max = g.uniform(1.0, 200.0, (W, joints)).astype(np.float32)
        tau_max[0] = 1e30  # never clipped
        sentinel = g.uniform(-1e3, 1e3, (W, dof_stride)).astype(np.float32)
        joint_f = _f32(sentinel, device)

        wp.launch(
            joint_pd.joint_pd,
            dim=(W, joints),
            inputs=[
                _i32(q_index, device),
                _i32(qd_index, device),
                _f32(kp, device),
                _f32(kd, device),
                _f32(tau_max, device),
                _f32(q_des, device),
                _f32(joint_q, device),
                _f32(joint_qd, device),
            ],
            outputs=[joint_f],
            device=device,
        )
        got = joint_f.numpy()

        rows = np.arange(W)[:, None]
        q = joint_q[rows, q_index].astype(np.float64)
        qd = joint_qd[rows, qd_index].astype(np.float64)
        raw = kp[:, None].astype(np.float64) * (q_des - q) - kd[:, None] * qd
        ref = np.clip(raw, -tau_max.astype(np.float64), tau_max)
        np.testing.assert_allclose(got[rows, qd_index], ref, rtol=2e-6, atol=2e-4, err_msg=rng.msg)
        clipped = np.abs(raw) > tau_max
        assert clipped.mean() > 0.2 and (~clipped).mean() > 0.05, f"both regimes must occur; {rng.msg}"
        np.testing.assert_array_equal(np.abs(got[rows, qd_index])[clipped], tau_max[clipped], err_msg=rng.msg)

        untouched = np.ones((W, dof_stride), dtype=bool)
        untouched[rows, qd_index] = False
        np.testing.assert_array_equal(got[untouched], sentinel[untouched], err_msg="a non-indexed DOF was written")
