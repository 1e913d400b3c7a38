"""kernels/joint_pd.py: the explicit PD law through Newton-style index arrays, against float64 numpy."""

import numpy as np
import pytest
import warp as wp

from manyquad.kernels import joint_pd
from manyquad.kernels.structs import filled

W = 128


def _f32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _i32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.int32), dtype=wp.int32, device=device)


@pytest.mark.parametrize("scaled", [False, True])
@pytest.mark.parametrize("feedforward", [0.0, 1.0])
def test_pd_torque_formula_clipping_and_untouched_dofs(device, rng, feedforward, scaled):
    """``scaled``: random factors on Kp, Kd and the clipped torque (the perturbations' actuator terms), else 1."""
    g = rng.gen
    dt = 0.001
    for joints in (12, 16):
        coord_stride, dof_stride = 7 + joints + 2, 6 + joints + 3  # free joint, ours, spare coordinates
        q_index = np.stack([7 + g.permutation(coord_stride - 7)[:joints] for _ in range(W)])
        qd_index = np.stack([6 + g.permutation(dof_stride - 6)[:joints] for _ in range(W)])
        joint_q = g.uniform(-3.0, 3.0, (W, coord_stride)).astype(np.float32)
        joint_qd = g.uniform(-30.0, 30.0, (W, dof_stride)).astype(np.float32)
        q_des = g.uniform(-3.0, 3.0, (W, joints)).astype(np.float32)
        q_des_prev = (q_des + g.uniform(-0.02, 0.02, (W, joints))).astype(np.float32)
        q_des_prev_wp = _f32(q_des_prev, device)
        kp, kd = g.uniform(1.0, 300.0, W).astype(np.float32), g.uniform(0.1, 10.0, W).astype(np.float32)
        tau_max = g.uniform(1.0, 200.0, (W, joints)).astype(np.float32)
        tau_max[0] = 1e30  # never clipped
        ones = np.ones(W, dtype=np.float32)
        kp_scale, kd_scale, torque_scale = (
            g.uniform(0.5, 1.5, W).astype(np.float32) if scaled else ones for _ in "pdt"
        )
        sentinel = g.uniform(-1e3, 1e3, (W, dof_stride)).astype(np.float32)
        joint_f = _f32(sentinel, device)

        wp.launch(
            joint_pd.joint_pd,
            dim=(W, joints),
            inputs=[
                filled(
                    joint_pd.JointPdModel,
                    q_index=_i32(q_index, device),
                    qd_index=_i32(qd_index, device),
                    kp=_f32(kp, device),
                    kd=_f32(kd, device),
                    tau_max=_f32(tau_max, device),
                    kp_scale=_f32(kp_scale, device),
                    kd_scale=_f32(kd_scale, device),
                    torque_scale=_f32(torque_scale, device),
                ),
                feedforward,
                dt,
                _f32(q_des, device),
                _f32(joint_q, device),
                _f32(joint_qd, device),
                q_des_prev_wp,
            ],
            outputs=[joint_f],
            device=device,
        )
        got = joint_f.numpy()

        rows = np.arange(W)[:, None]
        q = joint_q[rows, q_index].astype(np.float64)
        qd = joint_qd[rows, qd_index].astype(np.float64)
        qd_des = feedforward * (q_des.astype(np.float64) - q_des_prev) / dt
        kp_eff = kp.astype(np.float64) * kp_scale
        kd_eff = kd.astype(np.float64) * kd_scale
        raw = kp_eff[:, None] * (q_des - q) + kd_eff[:, None] * (qd_des - qd)
        ref = torque_scale[:, None].astype(np.float64) * np.clip(raw, -tau_max.astype(np.float64), tau_max)
        # The target rate differences two float32 angles of ~3 rad over dt: ~2.4e-4 rad/s, times Kd <= 10.
        atol = 2e-4 if feedforward == 0.0 else 4e-3
        np.testing.assert_allclose(got[rows, qd_index], ref, rtol=2e-6, atol=atol, err_msg=rng.msg)
        np.testing.assert_array_equal(q_des_prev_wp.numpy(), q_des, err_msg="the targets are kept for the next step")
        clipped = np.abs(raw) > tau_max
        assert clipped.mean() > 0.2 and (~clipped).mean() > 0.05, f"both regimes must occur; {rng.msg}"
        limit = (torque_scale[:, None] * tau_max)[clipped]
        if scaled:
            np.testing.assert_allclose(np.abs(got[rows, qd_index])[clipped], limit, rtol=1e-6, err_msg=rng.msg)
            assert np.ptp(torque_scale) > 0.5, "the motor strengths must differ across worlds"
        else:
            np.testing.assert_array_equal(np.abs(got[rows, qd_index])[clipped], tau_max[clipped], err_msg=rng.msg)

        untouched = np.ones((W, dof_stride), dtype=bool)
        untouched[rows, qd_index] = False
        np.testing.assert_array_equal(got[untouched], sentinel[untouched], err_msg="a non-indexed DOF was written")
