"""The control layer on Newton's state: FK against Newton's eval_fk, and the feet tracking the CPG in the air."""

import newton
import numpy as np
import pytest

from manyquad.control.controller import CpgController
from manyquad.robots.usd_reader import library_robot_names
from manyquad.sim.groups import SimConfig, build_groups
from manyquad.sim.tracking import measured_feet_base, track_cpg


def test_fk_kernel_matches_newton_eval_fk(library_groups):
    rng = np.random.default_rng()
    seed = int(rng.integers(1 << 31))
    rng = np.random.default_rng(seed)
    for group in library_groups:
        controller = CpgController(group, 0.001)
        q = group.model.joint_q.numpy().reshape(group.world_count, group.coord_stride).copy()  # not the model's
        q_index = group.q_index.numpy()
        for w in range(group.world_count):
            geometry = group.assets[group.world_robot_np[w]].geometry
            lo, hi = geometry.joint_lower.reshape(-1), geometry.joint_upper.reshape(-1)
            lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
            q[w, q_index[w]] = rng.uniform(lo, hi)
        axis = rng.normal(size=(group.world_count, 3))
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        angle = rng.uniform(-np.pi, np.pi, (group.world_count, 1))
        q[:, 3:6], q[:, 6] = axis * np.sin(angle / 2), np.cos(angle[:, 0] / 2)  # a random base orientation
        q[:, 0:3] = rng.uniform(-1, 1, (group.world_count, 3))
        state = group.model.state()
        state.joint_q.assign(q.reshape(-1))
        newton.eval_fk(group.model, state.joint_q, state.joint_qd, state)
        ours = controller.measure_feet(state).numpy()
        np.testing.assert_allclose(ours, measured_feet_base(group, state), atol=1e-5, err_msg=f"{seed=}")


@pytest.fixture(scope="module")
def airborne_groups():
    """Every robot welded 30 % of its h above its standing height: the feet swing in the air."""
    return build_groups({n: 1 for n in library_robot_names()}, "cpu", SimConfig(fixed_base_lift=0.3))


def test_feet_track_the_cpg_at_1hz(airborne_groups):
    results = [r for g in airborne_groups for r in track_cpg(g, frequency_hz=1.0)]
    print("\nfoot tracking at 1 Hz, full stride, base welded in the air (RMS error / step length):")
    for r in results:
        print(f"  {r.robot:13s} {r.rms_error * 1000:6.2f} mm  {r.relative:6.3f}")
    assert len(results) == 16
    for r in results:
        assert r.relative < 0.10, r
