"""Newton models by topology group: heterogeneous worlds, per-world properties, index arrays, standing."""

import numpy as np
import pytest

from manyquad.control.constants import LEG_COUNT
from manyquad.robots.usd_reader import RobotUsdError
from manyquad.sim.groups import build_groups
from manyquad.sim.standing import HEIGHT_TOLERANCE, TILT_LIMIT_DEG, hold_standing_pose


def test_two_groups_by_joint_count(library_groups):
    twelve, sixteen = library_groups
    assert twelve.world_count == 13 and twelve.joint_count == 12
    assert sorted(sixteen.robots) == ["dog1", "dog2", "dog3"] and sixteen.joint_count == 16
    assert twelve.solver.mjw_model.nu == 0  # torque control: no MuJoCo actuators, our PD writes joint_f


def test_world_properties_belong_to_their_robot(library_groups):
    for group in library_groups:
        solver = group.solver
        mjc_to_newton = solver.mjc_body_to_newton.numpy()  # (worlds, mj bodies) -> Newton body
        body_mass = solver.mjw_model.body_mass.numpy()  # per world
        body_pos = solver.mjw_model.body_pos.numpy()
        labels = group.model.body_label
        for w in range(group.world_count):
            asset = group.assets[group.world_robot_np[w]]
            b = asset.builder
            for mj_body in range(1, mjc_to_newton.shape[1]):
                newton_body = mjc_to_newton[w, mj_body]
                local = newton_body - w * group.body_stride
                assert labels[newton_body] == b.body_label[local]
                assert body_mass[w, mj_body] == pytest.approx(b.body_mass[local], rel=1e-5)
            # The calf's offset in the thigh frame (MuJoCo body_pos) is this robot's thigh vector.
            calf = [m for m in range(1, mjc_to_newton.shape[1]) if labels[mjc_to_newton[w, m]].endswith("FL_calf")]
            np.testing.assert_allclose(body_pos[w, calf[0]], asset.geometry.thigh[0], atol=1e-6)


def test_index_arrays_point_at_the_robot(library_groups):
    for group in library_groups:
        model = group.model
        q0 = model.joint_q.numpy().reshape(group.world_count, group.coord_stride)
        q_index = group.q_index.numpy()
        shape_radius = model.shape_scale.numpy()[:, 0]
        foot_shape = group.foot_shape.numpy()
        base_body = group.base_body.numpy()
        body_mass = model.body_mass.numpy()
        for w in range(group.world_count):
            asset = group.assets[group.world_robot_np[w]]
            np.testing.assert_allclose(q0[w, q_index[w]], asset.params.nominal_q.reshape(-1), atol=1e-6)
            np.testing.assert_allclose(shape_radius[foot_shape[w]], asset.params.foot_radius, rtol=1e-6)
            assert model.shape_body.numpy()[foot_shape[w]].tolist() == sorted(model.shape_body.numpy()[foot_shape[w]])
            assert body_mass[base_body[w]] == pytest.approx(asset.builder.body_mass[0], rel=1e-6)
            assert foot_shape[w].shape == (LEG_COUNT,)


def test_all_sixteen_robots_stand_by_pd(library_groups):
    for group in library_groups:
        for result in hold_standing_pose(group, seconds=1.0):
            assert result.finite, result
            assert abs(result.base_z / result.expected_z - 1.0) < HEIGHT_TOLERANCE, result
            assert result.tilt_deg < TILT_LIMIT_DEG, result


def test_bad_mix_is_refused():
    with pytest.raises(ValueError, match="'a1' needs a positive integer world count"):
        build_groups({"a1": 0})
    with pytest.raises(RobotUsdError, match="no such robot USD file"):
        build_groups({"no_such_robot": 1})
