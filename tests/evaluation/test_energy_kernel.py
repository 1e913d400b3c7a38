"""``kernels/evaluation.py``: the joint-work accumulator against a float64 numpy reference; its layer's imports."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import warp as wp

from manyquad.kernels.evaluation import accumulate_joint_energy


def test_accumulate_joint_energy_matches_numpy():
    rng = np.random.default_rng(0)
    worlds, stride, joints, dt, steps = 3, 22, 16, 0.001, 5
    qd_index = np.tile(6 + np.arange(joints), (worlds, 1)).astype(np.int32)
    energy = wp.array(np.full(worlds, 1.5), dtype=wp.float64)
    expected = np.full(worlds, 1.5)
    for _ in range(steps):
        tau = rng.normal(scale=20.0, size=(worlds, stride)).astype(np.float32)
        qd = rng.normal(scale=5.0, size=(worlds, stride)).astype(np.float32)
        wp.launch(
            accumulate_joint_energy,
            dim=worlds,
            inputs=[wp.array(qd_index), dt, wp.array(tau), wp.array(qd), energy],
        )
        cols = qd_index[0]
        expected += dt * np.abs(tau[:, cols].astype(np.float64) * qd[:, cols]).sum(axis=1)
    np.testing.assert_allclose(energy.numpy(), expected, rtol=1e-6)


def test_evaluation_kernels_pull_in_neither_torch_nor_newton():
    code = (
        "import sys\nimport manyquad.kernels.evaluation\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'newton', 'mujoco_warp'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
