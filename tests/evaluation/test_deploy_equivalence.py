"""The numpy deployment controller, driven in simulation, gives the Warp controller's joint targets.

A ``ManyQuadrupedEnv`` with one robot of each morphology (a1: 1, anymal_c: 2, dog1: 3) runs the torch actor; before
each physics substep the test reads that substep's sensors from the state (base quaternion, base velocities
rotated into the base frame, joint angles) and the env's last observation (foot contacts), steps two
``DeploymentController`` per robot and, after the env's controller has run its substep, compares joint targets:

- ``onnx``: the full deployment path, its own ONNX policy every 10th call;
- ``mirror``: the same controller fed the env's (torch) action instead of its ONNX output, which isolates the
  numpy CPG, pattern formation and IK from the policy's float32 differences.

Resets after a fall re-sync the oscillators (the env draws random phases). ``paper_obs_filtered`` runs the paper
policy with the CPG frequency and amplitude filters on both sides (``[env.cpg]``), ``paper_obs_coupled``
with the phase coupling towards a walk. The omni policy
(commands, steering: 16 actions, 64 observations) runs with a different held command per env, given to each
controller as well. The estimator-free policy (``actor_observes_lin_vel = false``: 50 observations) is compared with
the env's actor observation (``get_observations()["policy"]``), its controllers given no base velocity at all.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from evaluation_helpers import linear_policy

from manyquad.control import numpy_control as nc
from manyquad.envs import CpgConfig
from manyquad.evaluation.policy_env import make_policy_env, run_policy
from manyquad.kernels.observation_layout import layout_slice
from manyquad.policy.deploy import DeploymentController, SensorReadings

ROBOTS = ("a1", "anymal_c", "dog1")
SECONDS = 1.0
TOLERANCE = {
    # The full path. q*: 1e-5 [rad] (observed over 1 s: 2e-6 to 6e-6; over 5 s: 6e-6). The action: ONNX on the numpy
    # observation vs torch on the Warp one (observed: 1e-6 to 2e-6 with the tiny test policy, whose one-iteration
    # normalizer has small variances; 2e-7 with a 30-iteration policy). The controller's own observation entries
    # (previous action, r, r', phase, omega) inherit that action difference: mu moves by 1.75 times it and r', the
    # fast variable of r'' = a (a/4 (mu - r) - r'), by about a/2 = 75 times that; the observation holds 0.01 r', so
    # about 1.3 times the action's difference: 1.3 x 1e-5, rounded up (observed: 3e-6).
    "onnx": {"q_des": 1e-5, "action": 1e-5, "sensor_obs": 1e-5, "cpg_obs": 2e-5},
    # The same controller fed the env's action: the numpy port alone (observed: q* 5e-7, CPG entries 6e-8).
    "mirror": {"q_des": 1e-6, "action": 0.0, "sensor_obs": 1e-5, "cpg_obs": 1e-6},
}
"""Worst absolute differences allowed; ``sensor_obs``: gravity, velocities, contacts, FK foot positions
(observed: 7e-7)."""
LONG_RUN_TOLERANCE = {"onnx": {"q_des": 3e-5, "cpg_obs": 5e-5}}
"""Over 5 s instead of 1: the oscillators integrate the ONNX-vs-torch action difference (2.6e-6, as over 1 s) into
their phases and amplitudes, so the CPG entries and q* drift further (observed over 5 s: 2.5e-5 and 1.3e-5); twice
that is allowed. The numpy port alone ("mirror") keeps its 1 s limits."""


POLICIES = {
    # name: (checkpoint fixture, ONNX fixture, observation size, action count)
    "paper_obs": ("checkpoint", "onnx_policy", 53, 8),
    "heading_obs": ("heading_checkpoint", "heading_onnx_policy", 55, 8),
    "omni": ("omni_checkpoint", "omni_onnx_policy", 64, 16),
    "paper_obs_filtered": ("checkpoint", "onnx_policy", 53, 8),
    "paper_obs_coupled": ("checkpoint", "onnx_policy", 53, 8),
    "omni_lift": ("omni_checkpoint", "omni_onnx_policy", 64, 16),
    "estimator_free": ("estimator_free_checkpoint", "estimator_free_onnx_policy", 50, 8),
}
CPG_FILTERS = {
    "paper_obs_filtered": CpgConfig(frequency_tau_s=0.2, amplitude_tau_s=0.1),
    "paper_obs_coupled": CpgConfig(phase_coupling=3.0, coupling_gait="walk"),
    "omni_lift": CpgConfig(frequency_min_hz=1.0, swing_lift_full_hz=3.0),  # full above 3 Hz: acts while walking
}
"""The CPG filters of a run (default: none); different time constants, so that one applied for the other shows."""
COMMANDS = ((0.5, 0.0, 0.0), (0.0, 0.3, 0.2), (-0.4, 0.1, -0.5))
"""The omni run's command of each env (a1, anymal_c, dog1): different, so that a row mixed up shows."""


def _sync(controller: DeploymentController, rt, world: int) -> None:
    c = rt.controller
    controller.reset(
        theta=c.theta.numpy()[world],
        r=c.r.numpy()[world],
        dr=c.dr.numpy()[world],
        omega=c.omega.numpy()[world],
        mu=c.mu.numpy()[world],
    )


@pytest.mark.parametrize(
    ("seconds", "policy"),
    [
        (SECONDS, "paper_obs"),
        (SECONDS, "heading_obs"),
        (SECONDS, "omni"),
        # The CPG filters', coupling's and swing lift's kernels are checked against float64 references in
        # tests/kernels; the whole controller under each (30 s a case on 2 cores) runs in `make test-all`.
        pytest.param(SECONDS, "paper_obs_filtered", marks=pytest.mark.slow),
        pytest.param(SECONDS, "paper_obs_coupled", marks=pytest.mark.slow),
        pytest.param(SECONDS, "omni_lift", marks=pytest.mark.slow),
        (SECONDS, "estimator_free"),
        pytest.param(5.0, "paper_obs", marks=pytest.mark.slow),
    ],
)
def test_deployment_controller_matches_the_warp_controller(request, seconds, policy):
    checkpoint_fixture, onnx_fixture, obs_dim, action_dim = POLICIES[policy]
    checkpoint = request.getfixturevalue(checkpoint_fixture)
    onnx_policy = request.getfixturevalue(onnx_fixture)
    cpg = CPG_FILTERS.get(policy, CpgConfig())
    policy_env = make_policy_env(checkpoint, ROBOTS, use_graph=False, cpg=cpg)
    env = policy_env.env
    assert (env.actor_obs_dim, env.num_actions) == (obs_dim, action_dim)
    commanded = policy in ("omni", "omni_lift")
    if commanded:
        env.set_command(torch.tensor(COMMANDS))
    worst = {kind: dict.fromkeys(limits, 0.0) for kind, limits in TOLERANCE.items()}
    compared = {"substeps": 0}
    deployed = []
    for rt in env._runtimes:
        g = rt.group
        pairs = []
        for w, r in enumerate(g.world_robot_np):
            asset = g.assets[r]
            pair = {kind: DeploymentController(asset.params, asset.geometry, onnx_policy, cpg=cpg) for kind in worst}
            row = rt.rows.start + w
            pair["mirror"].policy = lambda _obs, row=row: env._action_t[row].numpy().copy()
            for controller in pair.values():
                assert (controller.steering, controller.observes_command) == (commanded, commanded)
                assert controller.observes_lin_vel == env.cfg.actor_observes_lin_vel
                if commanded:
                    controller.set_command(COMMANDS[row])
                _sync(controller, rt, w)
            pairs.append(pair)
        deployed.append(pairs)
        rt.stepper.before_substep = _comparing_substep(env, rt, pairs, worst, compared)

    def resync_after_reset(_step: int, _action) -> None:
        done = env._done_t.numpy()
        for rt, pairs in zip(env._runtimes, deployed, strict=True):
            for w, pair in enumerate(pairs):
                if done[rt.rows.start + w]:
                    for controller in pair.values():
                        _sync(controller, rt, w)

    run_policy(policy_env, round(seconds / env.cfg.control_dt), after_step=resync_after_reset)
    assert all(
        c.observation.shape == (env.actor_obs_dim,) for pairs in deployed for pair in pairs for c in pair.values()
    )
    print(f"worst differences over {compared['substeps']} robot-substeps: {worst}")
    assert compared["substeps"] == round(seconds / env.cfg.physics_dt) * len(ROBOTS)
    for kind, limits in TOLERANCE.items():
        for key, limit in limits.items():
            if seconds > SECONDS:
                limit = LONG_RUN_TOLERANCE.get(kind, {}).get(key, limit)
            assert worst[kind][key] <= limit, f"{kind}: {key} differs by {worst[kind][key]:.2e} > {limit:.1e}"


def _comparing_substep(env, rt, pairs, worst, compared):
    g, c, substep = rt.group, rt.controller, rt.stepper.before_substep
    worlds = g.world_count
    q_index = g.q_index.numpy()
    contact = layout_slice(env.actor_obs_layout, "foot_contact")
    sensor_block = layout_slice(env.actor_obs_layout, "previous_action").start  # gravity, velocities, contacts, FK

    def compare(state, control):
        joint_q = state.joint_q.numpy().reshape(worlds, g.coord_stride)
        joint_qd = state.joint_qd.numpy().reshape(worlds, g.dof_stride)
        # the actor's, written at the end of the previous control step
        last_obs = env.get_observations()["policy"][rt.rows].numpy()
        actions = env._action_t[rt.rows].numpy()  # this control step's torch action
        q_deploy = {kind: [] for kind in worst}
        for w, pair in enumerate(pairs):
            quat = joint_q[w, 3:7] / np.sqrt(np.dot(joint_q[w, 3:7], joint_q[w, 3:7]))
            sensors = SensorReadings(
                base_quat=joint_q[w, 3:7],
                base_lin_vel_b=nc.quat_rotate_inv(quat, joint_qd[w, 0:3]) if env.cfg.actor_observes_lin_vel else None,
                base_ang_vel_b=nc.quat_rotate_inv(quat, joint_qd[w, 3:6]),
                joint_q=joint_q[w, q_index[w]],
                foot_contact=last_obs[w, contact],
            )
            for kind, controller in pair.items():
                policy_step = controller.step_count % controller.decimation == 0
                q_deploy[kind].append(controller.step(sensors).copy())
                if policy_step:
                    diff = np.abs(controller.observation - last_obs[w])
                    k = worst[kind]
                    k["sensor_obs"] = max(k["sensor_obs"], float(diff[:sensor_block].max()))
                    k["cpg_obs"] = max(k["cpg_obs"], float(diff[sensor_block:].max()))
                    k["action"] = max(k["action"], float(np.abs(controller.action - actions[w]).max()))
        substep(state, control)
        q_warp = c.q_des.numpy()
        for kind, values in q_deploy.items():
            worst[kind]["q_des"] = max(worst[kind]["q_des"], float(np.abs(np.stack(values) - q_warp).max()))
        compared["substeps"] += worlds

    return compare


def _level_at_rest() -> SensorReadings:
    """A 12-joint robot's readings: base level and at rest, joints at 0, every foot in contact."""
    return SensorReadings(
        base_quat=np.array([0.0, 0.0, 0.0, 1.0]),
        base_lin_vel_b=np.zeros(3),
        base_ang_vel_b=np.zeros(3),
        joint_q=np.zeros(12),
        foot_contact=np.ones(4),
    )


@pytest.mark.parametrize(
    ("obs_dim", "action_dim", "message"),
    [
        (40, 8, r"wrong\.onnx: the policy takes 40 observation entries; with 8 actions this controller assembles 53"),
        (55, 16, r"wrong\.onnx: the policy takes 55 observation entries; with 16 actions .* 61, 63, 64, 66"),
        (64, 12, r"wrong\.onnx: the policy gives 12 actions"),
    ],
)
def test_a_policy_of_another_size_is_named(tmp_path, obs_dim, action_dim, message):
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

    path = linear_policy(tmp_path / "wrong.onnx", obs_dim, action_dim)
    asset = load_robot_usd(robot_usd_path("a1"))
    with pytest.raises(ValueError, match=message):
        DeploymentController(asset.params, asset.geometry, path)


def test_the_layout_follows_the_policy_s_sizes_and_the_command_is_observed_last(tmp_path):
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

    asset = load_robot_usd(robot_usd_path("a1"))
    sizes = {(53, 8): (False, False, False), (58, 8): (False, True, True), (64, 16): (True, False, True)}
    for (obs_dim, action_dim), (steering, heading, command) in sizes.items():
        path = linear_policy(tmp_path / f"p{obs_dim}.onnx", obs_dim, action_dim)
        controller = DeploymentController(asset.params, asset.geometry, path)
        assert (controller.steering, controller.observes_heading, controller.observes_command) == (
            steering, heading, command,
        )  # fmt: skip
        assert controller.action.tolist() == [-1.0] * 8 + [0.0] * (action_dim - 8)
        sensors = _level_at_rest()
        if not command:
            with pytest.raises(ValueError, match="observes no velocity command"):
                controller.set_command((0.5, 0.0, 0.0))
            continue
        with pytest.raises(ValueError, match="3 finite numbers"):
            controller.set_command((0.5, float("nan"), 0.0))
        controller.set_command((0.5, -0.25, 0.75))
        obs = controller.observe(sensors)
        assert obs.shape == (obs_dim,) and obs[-3:].tolist() == [0.5, -0.25, 0.75]
        assert obs[25 : 25 + action_dim].tolist() == controller.action.tolist()  # previous_action of 16 entries


def test_the_deployed_stand_lifts_the_floor_only_under_a_zero_command(tmp_path):
    """``CpgConfig.stand_on_zero_command``: a policy whose frequency actions are 0 (the middle of the range) runs at
    2.5 Hz under a zero command (range [0, 5]) and at 3 Hz under any other (the floor's [1, 5])."""
    from manyquad.envs import CpgConfig
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

    asset = load_robot_usd(robot_usd_path("a1"))
    stand = CpgConfig(frequency_min_hz=1.0, stand_on_zero_command=True)
    controller = DeploymentController(
        asset.params, asset.geometry, linear_policy(tmp_path / "p.onnx", 64, 16), cpg=stand
    )
    sensors = _level_at_rest()
    for command, f_hz in (((0.0, 0.0, 0.0), 2.5), ((0.0, 0.0, 0.3), 3.0), ((0.0, 0.0, 0.0), 2.5)):
        controller.set_command(command)
        for _ in range(controller.decimation):  # one policy step
            controller.step(sensors)
        np.testing.assert_allclose(controller.omega, 2.0 * np.pi * f_hz, rtol=1e-6, err_msg=str(command))
    with pytest.raises(ValueError, match=r"p53\.onnx: cpg\.stand_on_zero_command needs a policy that observes"):
        DeploymentController(asset.params, asset.geometry, linear_policy(tmp_path / "p53.onnx", 53, 8), cpg=stand)
