"""The payload experiment's model edit: mass, COM and inertia of the base, and MuJoCo sees them."""

from __future__ import annotations

import numpy as np
import pytest

from manyquad.envs import EnvConfig, ManyQuadrupedEnv
from manyquad.evaluation.payload import add_payload, box_inertia, combine_inertia


def test_combine_inertia_is_the_parallel_axis_theorem():
    d, m = 0.3, 2.0
    point = np.zeros((3, 3))
    mass, com, inertia = combine_inertia(m, np.array([d, 0, 0]), point, m, np.array([-d, 0, 0]), point)
    assert mass == 2 * m and np.allclose(com, 0.0)
    assert np.allclose(inertia, np.diag([0.0, 2 * m * d * d, 2 * m * d * d]))
    box = box_inertia(12.0, np.array([1.0, 2.0, 3.0]))
    assert np.allclose(box, np.diag([13.0, 10.0, 5.0]))  # m/12 (b^2 + c^2, a^2 + c^2, a^2 + b^2)


def test_add_payload_changes_only_the_chosen_world_and_reaches_mujoco():
    env = ManyQuadrupedEnv(EnvConfig(robots={"a1": 2}, use_graph=False))
    g = env.groups[0]
    base = g.base_body.numpy()
    mass_before = g.model.body_mass.numpy()[base].copy()
    inertia_before = g.model.body_inertia.numpy()[base].copy()
    mj_before = g.solver.mjw_model.body_mass.numpy().sum(axis=1)
    assert add_payload(env, "a1", 5.0, worlds=[1]) == 1
    mass = g.model.body_mass.numpy()[base]
    assert np.allclose(mass, mass_before + np.array([0.0, 5.0]))
    assert np.allclose(g.model.body_inv_mass.numpy()[base], 1.0 / mass)
    inertia = g.model.body_inertia.numpy()[base]
    assert np.allclose(inertia[0], inertia_before[0]) and np.all(np.diag(inertia[1]) > np.diag(inertia_before[1]))
    assert np.allclose(g.model.body_inv_inertia.numpy()[base[1]] @ inertia[1], np.eye(3), atol=1e-5)
    mj = g.solver.mjw_model.body_mass.numpy().sum(axis=1)  # per world
    assert np.allclose(mj - mj_before, [0.0, 5.0], atol=1e-4)
    env.step(env._action_t.clone())  # the loaded model steps
    with pytest.raises(ValueError, match="not in this env"):
        add_payload(env, "go1", 1.0)
