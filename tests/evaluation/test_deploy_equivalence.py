"""The numpy deployment controller, driven in simulation, gives the Warp controller's joint targets.

A ``ManyQuadrupedEnv`` with one robot of each morphology (a1: 1, anymal_c: 2, dog1: 3) runs the torch actor; before
each physics substep the test reads that substep's sensors from the state (base quaternion, base velocities
rotated into the base frame, joint angles) and the env's last observation (foot contacts), steps two
``DeploymentController`` per robot and, after the env's controller has run its substep, compares joint targets:

- ``onnx``: the full deployment path, its own ONNX policy every 10th call;
- ``mirror``: the same controller fed the env's (torch) action instead of its ONNX output, which isolates the
  numpy CPG, pattern formation and IK from the policy's float32 differences.

Resets after a fall re-sync the oscillators (the env draws random phases).
"""

from __future__ import annotations

import numpy as np
import pytest

from manyquad.evaluation import numpy_control as nc
from manyquad.evaluation.deploy import DeploymentController, SensorReadings
from manyquad.evaluation.policy_env import make_policy_env, run_policy

ROBOTS = ("a1", "anymal_c", "dog1")
SECONDS = 1.0
SENSOR_BLOCK = 25
"""Observation entries from the sensors (gravity, velocities, contacts, foot positions by FK): ``OBS_LAYOUT``."""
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


def _sync(controller: DeploymentController, rt, world: int) -> None:
    c = rt.controller
    controller.reset(
        theta=c.theta.numpy()[world], r=c.r.numpy()[world], dr=c.dr.numpy()[world], omega=c.omega.numpy()[world]
    )


@pytest.mark.parametrize(
    ("seconds", "policy"),
    [(SECONDS, "paper_obs"), (SECONDS, "heading_obs"), pytest.param(5.0, "paper_obs", marks=pytest.mark.slow)],
)
def test_deployment_controller_matches_the_warp_controller(request, seconds, policy):
    prefix = "heading_" if policy == "heading_obs" else ""
    checkpoint = request.getfixturevalue(f"{prefix}checkpoint")
    onnx_policy = request.getfixturevalue(f"{prefix}onnx_policy")
    policy_env = make_policy_env(checkpoint, ROBOTS, use_graph=False)
    assert policy_env.env.obs_dim == (55 if prefix else 53)
    env = policy_env.env
    worst = {kind: dict.fromkeys(limits, 0.0) for kind, limits in TOLERANCE.items()}
    compared = {"substeps": 0}
    deployed = []
    for rt in env._runtimes:
        g = rt.group
        pairs = []
        for w, r in enumerate(g.world_robot_np):
            pair = {kind: DeploymentController(g.assets[r].params, g.assets[r].geometry, onnx_policy) for kind in worst}
            row = rt.rows.start + w
            pair["mirror"].policy = lambda _obs, row=row: env._action_t[row].numpy().copy()
            for controller in pair.values():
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
    assert all(c.observation.shape == (env.obs_dim,) for pairs in deployed for pair in pairs for c in pair.values())
    print(f"worst differences over {compared['substeps']} robot-substeps: {worst}")
    assert compared["substeps"] == round(seconds / env.cfg.physics_dt) * len(ROBOTS)
    for kind, limits in TOLERANCE.items():
        for key, limit in limits.items():
            assert worst[kind][key] <= limit, f"{kind}: {key} differs by {worst[kind][key]:.2e} > {limit:.1e}"


def _comparing_substep(env, rt, pairs, worst, compared):
    g, c, substep = rt.group, rt.controller, rt.stepper.before_substep
    worlds = g.world_count
    q_index = g.q_index.numpy()

    def compare(state, control):
        joint_q = state.joint_q.numpy().reshape(worlds, g.coord_stride)
        joint_qd = state.joint_qd.numpy().reshape(worlds, g.dof_stride)
        last_obs = env._obs_t[rt.rows].numpy()  # written at the end of the previous control step
        actions = env._action_t[rt.rows].numpy()  # this control step's torch action
        q_deploy = {kind: [] for kind in worst}
        for w, pair in enumerate(pairs):
            quat = joint_q[w, 3:7] / np.sqrt(np.dot(joint_q[w, 3:7], joint_q[w, 3:7]))
            sensors = SensorReadings(
                base_quat=joint_q[w, 3:7],
                base_lin_vel_b=nc.quat_rotate_inv(quat, joint_qd[w, 0:3]),
                base_ang_vel_b=nc.quat_rotate_inv(quat, joint_qd[w, 3:6]),
                joint_q=joint_q[w, q_index[w]],
                foot_contact=last_obs[w, 9:13],
            )
            for kind, controller in pair.items():
                policy_step = controller.step_count % controller.decimation == 0
                q_deploy[kind].append(controller.step(sensors).copy())
                if policy_step:
                    diff = np.abs(controller.observation - last_obs[w])
                    k = worst[kind]
                    k["sensor_obs"] = max(k["sensor_obs"], float(diff[:SENSOR_BLOCK].max()))
                    k["cpg_obs"] = max(k["cpg_obs"], float(diff[SENSOR_BLOCK:].max()))
                    k["action"] = max(k["action"], float(np.abs(controller.action - actions[w]).max()))
        substep(state, control)
        q_warp = c.q_des.numpy()
        for kind, values in q_deploy.items():
            worst[kind]["q_des"] = max(worst[kind]["q_des"], float(np.abs(np.stack(values) - q_warp).max()))
        compared["substeps"] += worlds

    return compare


def test_a_policy_of_another_observation_size_is_named(tmp_path):
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

    weight = numpy_helper.from_array(np.zeros((40, nc.ACTION_DIM), dtype=np.float32), name="w")
    graph = helper.make_graph(
        [helper.make_node("MatMul", ["obs", "w"], ["actions"])],
        "wrong_size",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", 40])],
        [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["batch", nc.ACTION_DIM])],
        initializer=[weight],
    )
    path = tmp_path / "wrong.onnx"
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)
    asset = load_robot_usd(robot_usd_path("a1"))
    with pytest.raises(ValueError, match=r"wrong\.onnx: the policy takes 40 observation entries"):
        DeploymentController(asset.params, asset.geometry, path)
