"""``EnvConfig.perturbations``: each domain-randomization term acts as stated and stays in its range (CPU, 1-3 worlds
per robot, A1 in the 12-joint group and Dog1 in the 16-joint one)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from manyquad.envs import EnvConfig, ManyQuadrupedEnv, PerturbationConfig
from manyquad.envs.config import ResetConfig
from manyquad.policy.config import ConfigError, config_from_dict

ROBOTS = {"a1": 2, "dog1": 1}


def _env(robots=None, **perturbations) -> ManyQuadrupedEnv:
    return ManyQuadrupedEnv(
        EnvConfig(robots=robots or ROBOTS, seed=5, perturbations=PerturbationConfig(**perturbations))
    )


def _standing(env: ManyQuadrupedEnv) -> torch.Tensor:
    return torch.zeros(env.num_envs, env.num_actions)


# ------------------------------------------------------------------------------------------
# Configuration


def test_the_defaults_perturb_nothing():
    p = PerturbationConfig()
    assert not (p.friction or p.joint_damping or p.joint_friction or p.joint_armature)
    assert not (p.latency_on or p.noise_on or p.pushes_on or p.actuator_on)
    assert p.base_mass_fraction == [0.0, 0.0] and p.base_com_offset == [0.0, 0.0]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("friction", [1.2, 0.4]),
        ("friction", [0.4]),
        ("base_mass_fraction", [-1.0, 0.0]),
        ("motor_strength", [0.0, 1.0]),
        ("kd_scale", ["a", 1.0]),
        ("action_latency_steps", [0, 9]),
        ("action_latency_steps", [0.5, 1.0]),
        ("observation_noise", {"root_lin_vel": 0.1}),
        ("observation_noise", {"root_lin_vel_b": -0.1}),
        ("observation_noise_kind", "laplace"),
        ("push_velocity", [1.0, 0.5]),
        ("push_interval_s", [0.0, 1.0]),
    ],
)
def test_bad_values_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"PerturbationConfig.{field}"):
        PerturbationConfig(**{field: value})


def test_the_env_refuses_noise_on_a_block_it_does_not_observe():
    with pytest.raises(ValueError, match=r"perturbations\.observation_noise.*heading"):
        EnvConfig(robots={"a1": 1}, perturbations=PerturbationConfig(observation_noise={"heading": 0.1}))


def test_a_toml_section_builds_the_perturbations_and_names_a_bad_key():
    perturbations = {"friction": [0.4, 1.2], "action_latency_steps": [0, 2], "observation_noise": {"cpg_r": 0.01}}
    env = {"robots": {"a1": 1}, "perturbations": perturbations}
    cfg = config_from_dict({"env": env, "runner": {"max_iterations": 1}})
    assert cfg.env.perturbations.friction == [0.4, 1.2] and cfg.env.perturbations.action_latency_steps == [0, 2]
    assert config_from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg  # a saved config loads back
    env["perturbations"] = {"friction": [1.2, 0.4]}
    with pytest.raises(ConfigError, match=r"\[env.perturbations\].*PerturbationConfig.friction"):
        config_from_dict({"env": env, "runner": {"max_iterations": 1}})


# ------------------------------------------------------------------------------------------
# The model's terms (drawn once, at construction)


@pytest.fixture(scope="module")
def model_envs() -> tuple[ManyQuadrupedEnv, ManyQuadrupedEnv]:
    """A default env and one with every model term on, of the same robots and seed."""
    perturbed = _env(
        friction=[0.4, 1.2],
        base_mass_fraction=[-0.1, 0.3],
        base_com_offset=[-0.03, 0.03],
        joint_damping=[0.01, 0.2],
        joint_friction=[0.01, 0.1],
        joint_armature=[0.001, 0.02],
    )
    return _env(), perturbed


def test_friction_is_drawn_per_world_in_range_and_every_contact_has_it(model_envs):
    _, env = model_envs
    draws = []
    for rt in env._runtimes:
        g = rt.group
        mu, shape_world = g.model.shape_material_mu.numpy(), g.model.shape_world.numpy()
        geom_friction = g.solver.mjw_model.geom_friction.numpy()[..., 0]
        for w in range(g.world_count):
            world_mu = mu[shape_world == w]
            assert np.all(world_mu == world_mu[0]) and 0.4 <= world_mu[0] <= 1.2
            draws.append(world_mu[0])
            # The solver's geoms of world w: the robot's carry its draw, the ground the range's low end.
            np.testing.assert_allclose(np.sort(geom_friction[w])[-len(world_mu) :], world_mu, rtol=1e-6)
            assert geom_friction[w].min() == pytest.approx(0.4)
        np.testing.assert_allclose(mu[shape_world < 0], 0.4)
    assert len(set(draws)) == len(draws), "each world draws its own friction"
    # MuJoCo mixes a contact's two geoms (the larger): each world's contacts carry the world's draw.
    for _ in range(3):
        env.step(_standing(env))
    for rt, offset in zip(env._runtimes, (0, 2), strict=True):
        data = rt.group.solver.mjw_data
        count = int(data.nacon.numpy()[0])
        assert count >= 4 * rt.group.world_count, "the feet touch the ground"
        world, friction = data.contact.worldid.numpy()[:count], data.contact.friction.numpy()[:count, 0]
        for w in range(rt.group.world_count):
            np.testing.assert_allclose(friction[world == w], draws[offset + w], rtol=1e-6)


def test_base_mass_and_com_offset_show_in_the_model_and_the_solver(model_envs):
    ref_env, env = model_envs
    fractions = []
    for ref, rt in zip(ref_env._runtimes, env._runtimes, strict=True):
        g, g0 = rt.group, ref.group
        base = g.base_body.numpy()
        mass, mass0 = g.model.body_mass.numpy(), g0.model.body_mass.numpy()
        com, com0 = g.model.body_com.numpy(), g0.model.body_com.numpy()
        inertia, inertia0 = g.model.body_inertia.numpy(), g0.model.body_inertia.numpy()
        fraction = mass[base] / mass0[base] - 1.0
        fractions += list(fraction)
        assert np.all((-0.1 - 1e-6 <= fraction) & (fraction <= 0.3 + 1e-6))
        np.testing.assert_allclose(inertia[base], inertia0[base] * (1.0 + fraction)[:, None, None], rtol=1e-5)
        offset = com[base] - com0[base]
        assert np.all(np.abs(offset) <= 0.03 + 1e-6) and np.abs(offset).max() > 1e-3
        np.testing.assert_allclose(g.model.body_inv_mass.numpy()[base], 1.0 / mass[base], rtol=1e-6)
        np.testing.assert_allclose(
            g.model.body_inv_inertia.numpy()[base] @ inertia[base],
            np.broadcast_to(np.eye(3), (len(base), 3, 3)),
            atol=1e-4,
        )
        others = np.setdiff1d(np.arange(g.model.body_count), base)
        np.testing.assert_array_equal(mass[others], mass0[others])
        # The solver's converted arrays (the base is MuJoCo body 1 of every world) and a constant it derives.
        mj, mj0 = g.solver.mjw_model, g0.solver.mjw_model
        np.testing.assert_allclose(mj.body_mass.numpy()[:, 1], mass[base], rtol=1e-6)
        np.testing.assert_allclose(mj.body_ipos.numpy()[:, 1], com[base], atol=1e-6)
        subtree = mj.body_subtreemass.numpy()[:, 1] - mj0.body_subtreemass.numpy()[:, 1]
        np.testing.assert_allclose(subtree, mass[base] - mass0[base], rtol=1e-4, atol=1e-5)
    assert np.ptp(fractions) > 0.01, "the worlds draw different masses"


def test_joint_damping_friction_and_armature_reach_the_solver_per_leg_joint(model_envs):
    ref_env, env = model_envs
    for ref, rt in zip(ref_env._runtimes, env._runtimes, strict=True):
        g = rt.group
        legs = g.qd_index.numpy()
        rows = np.arange(g.world_count)[:, None]
        mj = g.solver.mjw_model
        for name, solver_name, lo, hi in (
            ("joint_damping", "dof_damping", 0.01, 0.2),
            ("joint_friction", "dof_frictionloss", 0.01, 0.1),
            ("joint_armature", "dof_armature", 0.001, 0.02),
        ):
            values = getattr(g.model, name).numpy().reshape(g.world_count, g.dof_stride)
            values0 = getattr(ref.group.model, name).numpy().reshape(g.world_count, g.dof_stride)
            leg_values = values[rows, legs]
            assert np.all((lo - 1e-7 <= leg_values) & (leg_values <= hi + 1e-7)), name
            assert len(np.unique(leg_values)) == leg_values.size, f"{name}: one draw per joint and world"
            np.testing.assert_array_equal(values[:, :6], values0[:, :6], err_msg=f"{name}: the free joint is kept")
            np.testing.assert_allclose(getattr(mj, solver_name).numpy()[rows, legs], leg_values, rtol=1e-6)


# ------------------------------------------------------------------------------------------
# The actuator factors and the latency (drawn at each reset)


def test_motor_strength_scales_the_pd_torque_and_the_factors_stay_in_range():
    ref = _env(robots={"a1": 3})
    env = _env(robots={"a1": 3}, motor_strength=[0.5, 1.5], kp_scale=[0.8, 1.2], kd_scale=[0.7, 1.3])
    c, c0 = env._runtimes[0].controller, ref._runtimes[0].controller
    for name, (lo, hi) in (("torque_scale", (0.5, 1.5)), ("kp_scale", (0.8, 1.2)), ("kd_scale", (0.7, 1.3))):
        values = getattr(c, name).numpy()
        assert np.all((lo <= values) & (values <= hi)) and np.ptp(values) > 1e-3, name
    np.testing.assert_array_equal(c0.torque_scale.numpy(), 1.0)
    # Same reset, same first substep: the torques differ only by the factors (Kp, Kd set back to 1 to isolate it).
    c.kp_scale.fill_(1.0)
    c.kd_scale.fill_(1.0)
    torques = []
    for rt in (ref._runtimes[0], env._runtimes[0]):
        g = rt.group
        rt.controller.substep(g.state_0, g.control)
        torques.append(g.control.joint_f.numpy().reshape(g.world_count, g.dof_stride)[:, 6:])
    assert np.abs(torques[0]).max() > 0.1
    np.testing.assert_array_equal(torques[1], torques[0] * c.torque_scale.numpy()[:, None])


def test_the_latency_delays_the_applied_action_by_exactly_k_steps():
    """A 2-step latency on the actions a_0, a_1, ... moves the robots exactly as no latency on rest, rest, a_0, ...:
    the same states bit for bit."""
    delayed = _env(robots={"a1": 2}, action_latency_steps=[2, 2])
    plain = _env(robots={"a1": 2})
    rest = torch.as_tensor(plain._action_rest.numpy()).expand(plain.num_envs, -1)
    gen = torch.Generator().manual_seed(0)
    actions = [(torch.rand(2, plain.num_actions, generator=gen) * 2 - 1) * 0.5 for _ in range(40)]
    for t, action in enumerate(actions):
        delayed.step(action)
        plain.step(rest if t < 2 else actions[t - 2])
        assert not delayed._done_t.any() and not plain._done_t.any()
        np.testing.assert_array_equal(delayed.applied_actions.numpy(), plain.applied_actions.numpy())
        q, q0 = (e.groups[0].state_0.joint_q.numpy() for e in (delayed, plain))
        np.testing.assert_array_equal(q, q0, err_msg=f"step {t}")
    # The observation shows the policy's own previous action, not the delayed one.
    np.testing.assert_array_equal(
        delayed.get_observations()["policy"][:, delayed.obs_layout_slice("previous_action")], actions[-1]
    )


def test_a_drawn_latency_is_in_range_and_each_env_applies_its_own_delay():
    env = _env(robots={"a1": 3, "dog1": 3}, action_latency_steps=[0, 2])
    k = env._latency_steps_t.numpy().copy()
    assert set(k) <= {0, 1, 2} and len(set(k)) > 1, k
    rest = env._action_rest.numpy()
    gen = torch.Generator().manual_seed(1)
    sent = []
    for t in range(12):
        action = (torch.rand(env.num_envs, env.num_actions, generator=gen) * 2 - 1) * 0.3
        sent.append(action.numpy())
        env.step(action)
        assert not env._done_t.any()
        applied = env.applied_actions.numpy()
        for e in range(env.num_envs):
            expected = sent[t - k[e]][e] if t >= k[e] else rest
            np.testing.assert_array_equal(applied[e], expected, err_msg=f"env {e} (k = {k[e]}) step {t}")


# ------------------------------------------------------------------------------------------
# Observation noise


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_observation_noise_has_the_scale_of_each_block_and_only_on_the_actor(kind):
    scales = {"root_lin_vel_b": 0.2, "foot_pos_b": 0.05}
    env = _env(robots={"a1": 3}, observation_noise=scales, observation_noise_kind=kind)
    ref = _env(robots={"a1": 3})
    noise = []
    for _ in range(120):
        obs = env.step(_standing(env))[0]
        obs0 = ref.step(_standing(ref))[0]
        np.testing.assert_array_equal(obs["critic"], obs0["critic"], err_msg="the critic's observation is clean")
        noise.append((obs["policy"] - obs["critic"]).numpy())
    noise = np.concatenate(noise)
    noisy = np.zeros(env.obs_dim, dtype=bool)
    for block, scale in scales.items():
        column = env.obs_layout_slice(block)
        noisy[column] = True
        block_noise = noise[:, column].astype(np.float64)
        std = scale / np.sqrt(3.0) if kind == "uniform" else scale
        assert block_noise.std() == pytest.approx(std, rel=0.08), block
        assert abs(block_noise.mean()) < 0.1 * std, block
        if kind == "uniform":
            assert np.abs(block_noise).max() <= scale * (1 + 1e-5)
        else:
            assert np.abs(block_noise).max() > 2.0 * scale  # tails a uniform draw would not have
    assert np.all(noise[:, ~noisy] == 0.0), "the other blocks stay clean"
    assert len(np.unique(noise[:, noisy][:, 0])) == len(noise), "fresh noise at every step and in every env"


# ------------------------------------------------------------------------------------------
# Pushes


def _base_velocity(env: ManyQuadrupedEnv) -> np.ndarray:
    """(num_envs, 3) each base's COM velocity in the world frame [m/s] (the free joint's), in the env's rows."""
    return np.concatenate([g.state_0.joint_qd.numpy().reshape(g.world_count, g.dof_stride)[:, :3] for g in env.groups])


def test_a_push_changes_the_base_velocity_by_the_drawn_amount_on_its_schedule():
    robots = {"a1": 2, "dog1": 1}
    env = _env(robots=robots, push_velocity=[0.6, 1.2], push_interval_s=[0.1, 0.1])
    ref = _env(robots=robots)
    for t in range(1, 21):
        env.step(_standing(env))
        ref.step(_standing(ref))
        push = env._push_velocity_t.numpy().copy()
        v, v0 = _base_velocity(env), _base_velocity(ref)
        if t < 10:
            assert np.all(push == 0.0)
            np.testing.assert_array_equal(v, v0, err_msg=f"no push before its time (step {t})")
        elif t == 10:
            magnitude = np.linalg.norm(push, axis=1)
            assert np.all((0.6 <= magnitude) & (magnitude <= 1.2 + 1e-6)) and np.ptp(magnitude) > 1e-3
            assert np.all(push[:, 2] == 0.0), "horizontal"
            # Over the step's 10 ms the contacts change the base's velocity far less than the push.
            dv = v[:, :3] - v0[:, :3]
            np.testing.assert_allclose(dv[:, :2], push[:, :2], atol=0.15)
            cos = np.sum(dv[:, :2] * push[:, :2], axis=1) / (np.linalg.norm(dv[:, :2], axis=1) * magnitude)
            assert np.all(cos > 0.98)
        elif t == 20:
            assert np.all(np.linalg.norm(push, axis=1) >= 0.6), "the next push, 0.1 s later"
        else:
            assert np.all(push == 0.0)


def test_a_push_at_90_degrees_goes_to_the_base_s_left_whatever_its_yaw():
    pushes = PerturbationConfig(push_velocity=[1.0, 1.0], push_direction_deg=[90.0, 90.0], push_interval_s=[0.05, 0.05])
    env = ManyQuadrupedEnv(  # bases facing anywhere: the push follows each one's heading
        EnvConfig(robots={"a1": 3}, seed=5, reset=ResetConfig(yaw_range=3.1), perturbations=pushes)
    )
    for _ in range(4):
        env.step(_standing(env))
    # The push of the 5th step turns with the base's yaw at that step's start.
    q = np.concatenate([g.state_0.joint_q.numpy().reshape(g.world_count, g.coord_stride)[:, 3:7] for g in env.groups])
    env.step(_standing(env))
    push = env._push_velocity_t.numpy()
    x, y, z, w = q.astype(np.float64).T
    heading = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    left = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    assert np.ptp(heading) > 0.5, "the bases face different ways"
    np.testing.assert_allclose(push[:, :2], left, atol=2e-3)


def test_an_evaluation_runs_the_nominal_world_unless_given_perturbations():
    from manyquad.policy.policy_file import evaluation_env_config

    trained = EnvConfig(robots=ROBOTS, perturbations=PerturbationConfig(motor_strength=[0.8, 1.2], friction=[0.4, 1.2]))
    assert evaluation_env_config(trained, ["a1"], 2, "cpu").perturbations == PerturbationConfig()
    given = PerturbationConfig(friction=[0.6, 0.6])
    assert evaluation_env_config(trained, ["a1"], 2, "cpu", perturbations=given).perturbations == given
