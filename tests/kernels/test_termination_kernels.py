"""kernels/termination.py: the termination terms, in their priority order, against numpy on random motion rows."""

import numpy as np
import warp as wp

from manyquad.kernels import base_motion as bm
from manyquad.kernels import termination as tm

W = 512


def test_termination_terms_match_numpy(device, rng):
    g = rng.gen
    nominal = g.uniform(0.1, 0.6, W)
    m = np.zeros((W, bm.MOTION_DIM))
    m[:, bm.MOTION_COLUMN["finite"]] = (g.uniform(size=W) > 0.1).astype(float)
    m[:, bm.MOTION_COLUMN["base_height"]] = nominal * g.uniform(0.3, 1.2, W)
    m[:, bm.MOTION_COLUMN["tilt"]] = g.uniform(0.0, 1.5, W)
    m[:, bm.MOTION_COLUMN["base_clearance"]] = g.uniform(-0.02, 0.1, W)
    fraction, max_tilt, contact = 0.5, 1.0, 0.005
    limit = g.integers(5, 20, W)
    length = g.integers(0, 20, W)
    m32 = m.astype(np.float32).astype(np.float64)
    nominal32 = nominal.astype(np.float32).astype(np.float64)

    episode_length = wp.array(length.astype(np.int32), dtype=int, device=device)
    nan_count = wp.zeros(1, dtype=int, device=device)
    done, time_out, reason = (wp.zeros(W, dtype=int, device=device) for _ in range(3))
    model = tm.TerminationModel()
    model.nominal_height = wp.array(nominal.astype(np.float32), dtype=float, device=device)
    model.time_out_length = wp.array(limit.astype(np.int32), dtype=int, device=device)
    model.min_height_fraction, model.max_tilt, model.base_contact_height = fraction, max_tilt, contact
    wp.launch(
        tm.evaluate_termination,
        dim=W,
        inputs=[model, wp.array(m.astype(np.float32), dtype=float, device=device), episode_length, nan_count],
        outputs=[done, time_out, reason],
        device=device,
    )
    # The reference: the first condition that holds, in TERMINATION_TERMS's order.
    length1 = length + 1
    holds = {
        "nan": m32[:, bm.MOTION_COLUMN["finite"]] == 0.0,
        "low": m32[:, bm.MOTION_COLUMN["base_height"]] < np.float32(fraction) * nominal32.astype(np.float32),
        "tilt": m32[:, bm.MOTION_COLUMN["tilt"]] > max_tilt,
        "base_contact": m32[:, bm.MOTION_COLUMN["base_clearance"]] < np.float32(contact),
        "time_out": length1 >= limit,
    }
    expected = np.zeros(W, dtype=int)
    for term in reversed(tm.TERMINATION_TERMS):
        expected = np.where(holds[term.name], term.code, expected)
    np.testing.assert_array_equal(reason.numpy(), expected, err_msg=rng.msg)
    np.testing.assert_array_equal(done.numpy(), expected != 0)
    np.testing.assert_array_equal(time_out.numpy(), expected == tm.DONE_TIME_OUT)
    assert [t.name for t in tm.TERMINATION_TERMS if not t.fall] == ["time_out"]
    np.testing.assert_array_equal(episode_length.numpy(), length1)
    assert nan_count.numpy()[0] == holds["nan"].sum()
    for term in tm.TERMINATION_TERMS:  # every term decided some world
        assert (expected == term.code).any(), rng.msg
