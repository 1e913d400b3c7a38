"""The env's perturbations in native MuJoCo (``evaluation/native_perturbations.py``) act, and as in our env:

- the model's terms change the mujoco model's friction, base mass, inertia and centre of mass and the joints'
  damping, friction and armature to the env's draws (the robot's file model stays as it was);
- an action latency of k steps makes the CPG apply the policy's action of k control steps before (the rest action
  first), while the observation's previous action stays the policy's own;
- a push changes the base's horizontal velocity by its magnitude, on the env's countdown;
- one robot, a few control steps under latency 1, pushes, noise, friction, mass and motor factors: the observations
  and the applied actions in MuJoCo are our env's (slow: builds the env).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from evaluation_helpers import run_cli

from manyquad.control.numpy_control import ACTION_REST
from manyquad.envs.perturbation_config import PerturbationConfig
from manyquad.envs.perturbation_draws import draw_model_term, world_seed_key
from manyquad.evaluation.native_mujoco import LoopSettings, NativeLoop, load_mjcf_robot
from manyquad.kernels.observation_layout import layout_slice, observation_layout
from manyquad.policy.policy_file import load_policy_checkpoint
from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "paper.pt"
EQUIVALENCE_TOLERANCE = 2e-4
"""max |MuJoCo - ours| of the actor's observation and the applied action over 8 control steps under every term
(observed: 9e-5 on A1; the unperturbed first observations agree to 1e-5, and the walk parts them slowly). A term
left out on one side parts them by far more: the latency alone makes the applied actions differ by ~1 at once."""


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("native_perturbations")
    run_cli(["export", "--mjcf", out, "--robots", "a1"])
    run_cli(["export", "--checkpoint", POLICY, "-o", out / "paper.onnx"])
    return out / "a1.xml", out / "paper.onnx"


@pytest.fixture(scope="module")
def env_config():
    return load_policy_checkpoint(POLICY, "cpu")[1].env


def _loop(files, env_config, **terms) -> NativeLoop:
    mjcf, onnx = files
    settings = dataclasses.replace(LoopSettings.from_env_config(env_config), perturbations=PerturbationConfig(**terms))
    asset = load_robot_usd(robot_usd_path("a1"))
    robot = load_mjcf_robot(mjcf, asset.params.dof, settings.physics_dt)
    return NativeLoop(robot, asset, onnx, settings, seed_key=world_seed_key("a1", 0))


def test_the_model_terms_change_the_mujoco_model_to_the_env_s_draws(files, env_config):
    terms = {
        "friction": [0.4, 1.2],
        "base_mass_fraction": [0.2, 0.2],
        "base_com_offset": [-0.02, 0.02],
        "joint_damping": [0.1, 0.3],
        "joint_friction": [0.05, 0.05],
        "joint_armature": [0.01, 0.02],
    }
    loop = _loop(files, env_config, **terms)
    m, file_model, r = loop.model, loop.robot.model, loop.robot
    seed, key = env_config.seed, world_seed_key("a1", 0)
    robot_geom = m.geom_bodyid > 0
    mu = draw_model_term(seed, key, "friction", terms["friction"])
    np.testing.assert_allclose(m.geom_friction[robot_geom, 0], mu, rtol=1e-6)
    np.testing.assert_allclose(m.geom_friction[~robot_geom, 0], 0.4, rtol=1e-6)  # the ground: lo
    b = r.base_body
    assert m.body_mass[b] == pytest.approx(1.2 * file_model.body_mass[b])
    np.testing.assert_allclose(m.body_inertia[b], 1.2 * file_model.body_inertia[b])
    offset = draw_model_term(seed, key, "base_com_offset", terms["base_com_offset"], 3)
    np.testing.assert_allclose(m.body_ipos[b] - file_model.body_ipos[b], offset, atol=1e-12)
    np.testing.assert_allclose(loop.com_b, m.body_ipos[b])  # the velocity sensor's centre of mass is the new one
    dofs = r.joint_dof
    damping = draw_model_term(seed, key, "joint_damping", terms["joint_damping"], len(dofs))
    np.testing.assert_allclose(m.dof_damping[dofs], damping, rtol=1e-6)
    assert np.ptp(m.dof_damping[dofs]) > 0.0  # one draw per joint
    np.testing.assert_allclose(m.dof_frictionloss[dofs], 0.05, rtol=1e-6)
    assert np.all((0.01 <= m.dof_armature[dofs]) & (m.dof_armature[dofs] <= 0.02))
    assert not np.allclose(file_model.geom_friction[robot_geom, 0], m.geom_friction[robot_geom, 0])  # a copy


@pytest.mark.parametrize("k", [1, 2])
def test_a_latency_applies_the_policy_s_action_of_k_steps_before(files, env_config, k):
    loop = _loop(files, env_config, action_latency_steps=[k, k])
    c = loop.controller
    previous = layout_slice(observation_layout(c.action_dim), "previous_action")
    actions, applied, observed = [], [], []
    for _ in range(8):
        loop.control_step()
        actions.append(c.action.copy())
        applied.append(c.applied.copy())
        observed.append(c.observation[previous].copy())
    rest = ACTION_REST[c.action_dim]
    for j in range(8):
        np.testing.assert_array_equal(applied[j], actions[j - k] if j >= k else rest)
        np.testing.assert_array_equal(observed[j], actions[j - 1] if j >= 1 else rest)  # the policy's own
    assert not np.allclose(actions[k], actions[0])  # the actions change: the delay is not vacuous


def test_a_push_changes_the_base_s_horizontal_velocity_by_its_magnitude(files, env_config):
    pushed = _loop(files, env_config, push_velocity=[1.0, 1.0], push_interval_s=[0.03, 0.03])
    calm = _loop(files, env_config)
    v = pushed.robot.base_dof
    for step in range(6):
        pushed.control_step()
        calm.control_step()
        push = pushed.push_velocity
        if step in (2, 5):  # every 3 control steps, on the env's countdown
            assert np.linalg.norm(push[:2]) == pytest.approx(1.0, rel=1e-6) and push[2] == 0.0
            change = pushed.data.qvel[v : v + 2] - calm.data.qvel[v : v + 2]
            # Within the 10 ms of the step the ground's friction takes a little of it back.
            assert np.linalg.norm(change - push[:2]) < 0.25, (change, push)
        else:
            assert not push.any()
        pushed.data.qvel[v : v + 3] = calm.data.qvel[v : v + 3]  # the next push from the same state


@pytest.mark.slow
def test_the_perturbed_native_loop_observes_and_acts_as_our_env(files, env_config):
    import torch

    from manyquad.evaluation.policy_env import make_policy_env
    from manyquad.sim.terrain_config import TerrainConfig

    terms = {
        "action_latency_steps": [1, 1],
        "push_velocity": [0.5, 0.5],
        "push_interval_s": [0.03, 0.03],
        "observation_noise": {"root_ang_vel_b": 0.2, "foot_pos_b": 0.01},
        "friction": [0.7, 0.7],
        "base_mass_fraction": [0.1, 0.1],
        "motor_strength": [0.8, 0.8],
        "kp_scale": [0.9, 0.9],
        "kd_scale": [1.1, 1.1],
    }
    reset = dataclasses.replace(
        env_config.reset, yaw_range=0.0, joint_noise=0.0, random_phase=False, spread_time_outs=False
    )
    policy_env = make_policy_env(
        POLICY, ["a1"], reset=reset, terrain=TerrainConfig(), perturbations=PerturbationConfig(**terms)
    )
    env, actor = policy_env.env, policy_env.actor
    loop = _loop(files, policy_env.env_config, **terms)
    obs, worst, pushes = env.get_observations(), 0.0, 0
    with torch.inference_mode():
        for step in range(8):
            ours = obs["policy"][0].numpy().copy()
            obs, *_ = env.step(actor(obs))
            loop.control_step()
            worst = max(worst, np.abs(loop.controller.observation - ours).max())
            worst = max(worst, np.abs(loop.controller.applied - env.applied_actions[0].numpy()).max())
            np.testing.assert_allclose(loop.push_velocity, env.push_velocity[0].numpy(), atol=1e-6, err_msg=str(step))
            pushes += bool(loop.push_velocity.any())
    print(f"a1, 8 control steps under {terms}: worst |MuJoCo - ours| {worst:.1e}")
    assert pushes == 2
    assert worst < EQUIVALENCE_TOLERANCE


def test_sim2sim_perturb_runs_the_native_side_perturbed_and_reports_the_terms(files, tmp_path):
    import json

    mjcf, onnx = files
    out = tmp_path / "s2s.json"
    text = run_cli(["sim2sim", "--onnx", onnx, "--robots", "a1", "--seconds", "0.3", "--mjcf-dir", mjcf.parent,
                    "--perturb", "friction=0.6", "--perturb", "action_latency_steps=1", "--json", out])  # fmt: skip
    assert "perturbed on both sides: friction=[0.6, 0.6], action_latency_steps=[1, 1]" in text
    report = json.loads(out.read_text())
    assert report["perturb"] == [{"friction": [0.6, 0.6]}, {"action_latency_steps": [1, 1]}]
    (row,) = report["rows"]
    assert np.isfinite(row["native"]["forward_velocity"]) and row["env"] is None


def test_an_estimator_free_policy_gets_the_noise_of_its_entries_only():
    from types import SimpleNamespace

    from manyquad.evaluation.native_perturbations import NativePerturbations

    p = NativePerturbations(PerturbationConfig(observation_noise={"root_lin_vel_b": 1.0, "cpg_r": 0.5}), 3, 77, 0.01)
    full = SimpleNamespace(action_dim=8, observes_heading=False, observes_command=True, observes_lin_vel=True)
    free = SimpleNamespace(**{**vars(full), "observes_lin_vel": False})
    with_velocity, without = p.actor_noise(5, full), p.actor_noise(5, free)
    layout = observation_layout(8, False, True)
    velocity = layout_slice(layout, "root_lin_vel_b")
    assert len(with_velocity) == sum(size for _, size in layout) and np.all(with_velocity[velocity] != 0.0)
    np.testing.assert_array_equal(without, np.delete(with_velocity, np.arange(len(with_velocity))[velocity]))
    r = layout_slice(layout, "cpg_r")
    assert np.all(np.abs(with_velocity[r]) <= 0.5) and np.any(with_velocity[r] != 0.0)
    assert np.count_nonzero(with_velocity) == 7  # the other blocks stay clean
