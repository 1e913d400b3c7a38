"""The numpy twin of the control layer (``manyquad.control.numpy_control``) against the Warp kernels.

Fresh random inputs for every robot of the library (both topology groups, all leg branches), float32 numpy
against the float32 kernels; IK targets include points outside the workspace and inside the lateral cylinder, so
that the clamping paths are compared too. The deployment module must not pull in warp, torch or newton.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import warp as wp

from manyquad.control import controller
from manyquad.control import numpy_control as nc
from manyquad.control.config import CpgConfig
from manyquad.control.controller import CpgController
from manyquad.kernels import action_layout, constants, cpg, env_step, leg_kinematics, observation
from manyquad.policy import deploy

TOL = 2e-6
"""float32 numpy vs float32 Warp: the same operations; transcendental functions round differently in rare cases."""
IK_TOL = 1e-5
"""[rad]: acos near the reach boundary amplifies one ulp of its argument."""


def test_the_twin_and_the_kernels_share_one_set_of_constants():
    """The constants are written once (``kernels/constants.py``); the twin, the controller and the deployment read
    them from there, and the kernels' own layout tables agree with the twin's sizes."""
    for name in ("MU_MIN", "MU_MAX", "F_MIN_HZ", "F_MAX_HZ", "CONVERGENCE_A", "TWO_PI", "LEG_COUNT", "PI", "TINY"):
        assert getattr(nc, name) is getattr(constants, name), name
    for name in ("REACH_MARGIN", "FOLD_MARGIN", "LATERAL_MARGIN"):
        assert getattr(nc, name) is getattr(constants, name) is getattr(leg_kinematics, name), name
    assert nc.low_pass_gain is constants.low_pass_gain is controller.low_pass_gain
    assert cpg.MU_MIN is constants.MU_MIN and cpg.ACTION_DIM == nc.ACTION_DIM
    assert (deploy.OBS_DIM, deploy.HEADING_OBS_DIM, deploy.OBS_SCALE_DR, deploy.OBS_SCALE_OMEGA) == (
        env_step.OBS_DIM, env_step.HEADING_OBS_DIM, env_step.OBS_SCALE_DR, env_step.OBS_SCALE_OMEGA,
    )  # fmt: skip
    assert deploy.COMMAND_OBS_DIM == observation.COMMAND_OBS_DIM
    layout = action_layout.STEERING_ACTION_LAYOUT
    assert nc.STEERING_ACTION_DIM == action_layout.action_dim(layout)
    assert (nc.ACTION_DIM, nc.ACTION_DIM + nc.LEG_COUNT) == (
        action_layout.block_offset(layout, "stride_x"), action_layout.block_offset(layout, "stride_y"),
    )  # fmt: skip
    for steering in (False, True):
        rest = [value for _, size, value in action_layout.action_layout(steering) for _ in range(size)]
        assert nc.ACTION_REST[len(rest)].tolist() == rest


def test_the_frequency_filter_matches_the_kernel():
    """``first_order_low_pass`` in float32 against ``cpg.low_pass_command`` on the CPU, bit for bit, on fresh
    random inputs."""
    seed = int(np.random.SeedSequence().entropy % (2**32))
    rng, worlds = np.random.default_rng(seed), 16
    # 0.0358 s: numpy's expm1 once gave a gain 1 ulp off math's; the gain is now computed once, with math's.
    for dt, tau in ((0.01, 0.2), (0.01, 0.035797167089845545), (0.01, rng.uniform(1e-3, 2.0)), (0.002, 0.0)):
        gain = nc.low_pass_gain(dt, tau)
        omega = rng.uniform(0.0, 31.5, size=(worlds, 4)).astype(np.float32)
        command = rng.uniform(0.0, 31.5, size=(worlds, 4)).astype(np.float32)
        out = wp.zeros((worlds, 4), dtype=float, device="cpu")
        wp.launch(
            cpg.low_pass_command,
            dim=(worlds, 4),
            inputs=[wp.array(command, dtype=float, device="cpu"), wp.array(omega, dtype=float, device="cpu"), gain],
            outputs=[out],
            device="cpu",
        )
        got = np.stack([nc.first_order_low_pass(omega[w], command[w], gain) for w in range(worlds)])
        np.testing.assert_array_equal(got, out.numpy(), err_msg=f"seed={seed}")
    with pytest.raises(ValueError, match="finite tau >= 0"):
        nc.low_pass_gain(0.01, float("nan"))


def test_deployment_imports_neither_warp_nor_torch_nor_newton():
    code = (
        "import sys\nimport manyquad.policy.deploy\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('warp', 'torch', 'newton', 'mujoco_warp'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"manyquad.policy.deploy imported: {out.stdout.strip()}"


@pytest.fixture(scope="module")
def controllers(library_groups):
    return [CpgController(g, 0.001) for g in library_groups]


def _geometry(c: CpgController, w: int) -> dict[str, np.ndarray]:
    keys = ("hip_pos", "abd_offset", "thigh", "calf", "foot")
    geometry = {key: getattr(c, key).numpy()[w] for key in keys}
    return geometry | {"segments": c.segments.numpy()[w], "knee_sign": c.knee_sign.numpy()[w]}


def test_oscillator_and_action_mapping_match(controllers):
    rng = np.random.default_rng(1)
    for c in controllers:
        n, dev = c.world_count, c.group.device
        action = rng.uniform(-1.5, 1.5, (n, 8)).astype(np.float32)
        r = rng.uniform(0.0, 4.5, (n, 4)).astype(np.float32)
        dr = rng.uniform(-50, 50, (n, 4)).astype(np.float32)
        theta = rng.uniform(0.0, 2 * np.pi, (n, 4)).astype(np.float32)
        f_min = float(rng.uniform(0.1, 4.5))  # a frequency floor (``CpgConfig.frequency_min_hz``) ...
        command = rng.uniform(-1.0, 1.0, (n, 3)).astype(np.float32)
        command[rng.random(n) < 0.5] = 0.0  # ... lifted under a zero command (``stand_on_zero_command``)
        stand = bool(rng.random() < 0.5)
        f_max = rng.uniform(f_min + 0.1, 20.0, n).astype(np.float32)  # per-world ceilings (``frequency_max_hz``)
        mu, omega = wp.zeros((n, 4), dtype=float, device=dev), wp.zeros((n, 4), dtype=float, device=dev)
        inputs = [wp.array(action, device=dev), wp.array(command, device=dev), wp.array(f_max, device=dev), f_min]
        inputs.append(int(stand))
        wp.launch(cpg.action_to_cpg_command, dim=n, inputs=inputs, outputs=[mu, omega])
        out = [wp.zeros((n, 4), dtype=float, device=dev) for _ in range(3)]
        ins = [wp.array(x, device=dev) for x in (r, dr, theta)]
        wp.launch(cpg.oscillator_step, dim=(n, 4), inputs=[mu, omega, *ins, 0.001], outputs=out)
        for w in range(n):
            mu_np, omega_np = nc.action_to_cpg_command(action[w], f_min, command[w], stand, float(f_max[w]))
            np.testing.assert_allclose(mu_np, mu.numpy()[w], atol=TOL, rtol=0)
            np.testing.assert_allclose(omega_np, omega.numpy()[w], atol=TOL * 10, rtol=0)
            for got, want in zip(nc.oscillator_step(mu_np, omega_np, r[w], dr[w], theta[w], 0.001), out, strict=True):
                np.testing.assert_allclose(got, want.numpy()[w], atol=TOL * 10, rtol=1e-6)


def test_the_coupled_oscillator_step_matches_the_kernel(controllers):
    rng = np.random.default_rng(2)
    for c in controllers:
        n, dev = c.world_count, c.group.device
        mu, r = rng.uniform(0.5, 4.0, (n, 4)).astype(np.float32), rng.uniform(0.0, 4.5, (n, 4)).astype(np.float32)
        dr = rng.uniform(-50, 50, (n, 4)).astype(np.float32)
        theta = rng.uniform(0.0, 2 * np.pi, (n, 4)).astype(np.float32)
        omega = rng.uniform(0.0, 31.4, (n, 4)).astype(np.float32)
        for gait in nc.GAIT_PHASE_OFFSETS:
            psi, weight = nc.gait_phase_offsets(gait).astype(np.float32), float(rng.uniform(0.5, 10.0))
            out = [wp.zeros((n, 4), dtype=float, device=dev) for _ in range(3)]
            ins = [wp.array(x, device=dev) for x in (mu, omega, r, dr, theta)]
            wp.launch(cpg.coupled_oscillator_step, dim=n, inputs=[*ins, wp.vec4(*psi), weight, 0.001], outputs=out)
            for w in range(n):
                got = nc.coupled_oscillator_step(mu[w], omega[w], r[w], dr[w], theta[w], 0.001, psi, weight)
                for port, kernel in zip(got, out, strict=True):
                    np.testing.assert_allclose(port, kernel.numpy()[w], atol=TOL * 10, rtol=1e-6, err_msg=gait)


def test_pattern_ik_and_fk_match(controllers):
    rng = np.random.default_rng(2)
    for c in controllers:
        n, dev = c.world_count, c.group.device
        # Foot targets from the pattern (inside the workspace) ...
        c.r.assign(rng.uniform(0.0, 4.5, (n, 4)).astype(np.float32))
        c.theta.assign(rng.uniform(0.0, 2 * np.pi, (n, 4)).astype(np.float32))
        c.compute_targets()
        r, theta = c.r.numpy(), c.theta.numpy()
        for w in range(n):
            p = c.group.assets[c.group.world_robot_np[w]].params.paper
            target = nc.foot_target_hip(
                r[w], theta[w], p.h, p.step_length, p.clearance, p.penetration, p.x_offset, c.y_lateral.numpy()[w]
            )
            np.testing.assert_allclose(target, c.foot_pos_h.numpy()[w], atol=TOL, rtol=0)
            q = nc.leg_ik(_geometry(c, w), target, c.joint_lower.numpy()[w], c.joint_upper.numpy()[w])
            np.testing.assert_allclose(q, c.q_des.numpy()[w], atol=IK_TOL, rtol=0)
        # ... and anywhere, far outside it or near the HAA axis (the clamping paths).
        scale = rng.choice([0.02, 0.3, 2.0], size=(n, 4, 1))
        wild = (rng.normal(size=(n, 4, 3)) * scale).astype(np.float32)
        foot_pos_h = wp.array(wild, dtype=wp.vec3, device=dev)
        q_des = wp.zeros_like(c.q_des)
        wp.launch(leg_kinematics.leg_ik, dim=(n, 4), inputs=[c.legs, foot_pos_h], outputs=[q_des])
        for w in range(n):
            q = nc.leg_ik(_geometry(c, w), wild[w], c.joint_lower.numpy()[w], c.joint_upper.numpy()[w])
            np.testing.assert_allclose(q, q_des.numpy()[w], atol=IK_TOL, rtol=0)
        # FK of random joint angles.
        g = c.group
        joint_q = g.state_0.joint_q.numpy().reshape(n, g.coord_stride)
        q_index = g.q_index.numpy()
        for w in range(n):
            joint_q[w, q_index[w]] = rng.uniform(-1.0, 1.0, q_index.shape[1])
        g.state_0.joint_q.assign(joint_q.reshape(-1))
        feet = c.measure_feet(g.state_0).numpy()
        for w in range(n):
            np.testing.assert_allclose(nc.leg_fk(_geometry(c, w), joint_q[w, q_index[w]]), feet[w], atol=TOL, rtol=0)


def _random_steering_state(c: CpgController, rng: np.random.Generator) -> np.ndarray:
    """Random steering actions (their control step begun) and oscillator states in ``c``; returns the actions."""
    n = c.world_count
    action = rng.uniform(-1.5, 1.5, (n, nc.STEERING_ACTION_DIM)).astype(np.float32)
    c.action.assign(action)
    c.begin_control_step()
    c.r.assign(rng.uniform(0.0, 4.5, (n, 4)).astype(np.float32))
    c.theta.assign(rng.uniform(0.0, 2 * np.pi, (n, 4)).astype(np.float32))
    return action


def test_steering_stride_direction_and_foot_targets_match(library_groups):
    rng = np.random.default_rng(3)
    for g in library_groups:
        c = CpgController(g, 0.001, steering=True)
        n = c.world_count
        action = _random_steering_state(c, rng)
        c.compute_targets()
        r, theta, direction = c.r.numpy(), c.theta.numpy(), c.stride_direction.numpy()
        assert (np.linalg.norm(direction, axis=-1) > 0.99).any()  # some directions clamped onto the unit circle
        for w in range(n):
            u = nc.stride_direction(action[w])
            np.testing.assert_allclose(u, direction[w], atol=TOL, rtol=0)
            p = g.assets[g.world_robot_np[w]].params.paper
            pattern = (r[w], theta[w], p.h, p.step_length, p.clearance, p.penetration, p.x_offset)
            target = nc.foot_target_hip(*pattern, c.y_lateral.numpy()[w], u)
            np.testing.assert_allclose(target, c.foot_pos_h.numpy()[w], atol=TOL, rtol=0)
            q = nc.leg_ik(_geometry(c, w), target, c.joint_lower.numpy()[w], c.joint_upper.numpy()[w])
            np.testing.assert_allclose(q, c.q_des.numpy()[w], atol=IK_TOL, rtol=0)
    # u = (1, 0) is the paper's pattern (no direction given), bit for bit.
    r, theta = np.array([0.5, 1.5, 3.0, 4.0]), np.array([0.1, 1.7, 3.3, 5.0])
    args = (r, theta, 0.3, 0.08, 0.07, 0.01, 0.02, np.array([0.1, -0.1, 0.1, -0.1]))
    forward = np.tile([1.0, 0.0], (4, 1))
    np.testing.assert_array_equal(nc.foot_target_hip(*args, forward), nc.foot_target_hip(*args))


def test_swing_lift_foot_targets_match_the_controller(library_groups):
    """``cpg.swing_lift_full_hz``: the numpy port's lifted targets are the controller's (deployment = training)."""
    rng = np.random.default_rng(5)
    cpg = CpgConfig(frequency_min_hz=1.0, swing_lift_full_hz=2.0)
    full_rate = 2.0 * np.pi * 2.0
    for g in library_groups[:1]:
        c = CpgController(g, 0.001, steering=True, cpg=cpg)
        n = c.world_count
        _random_steering_state(c, rng)
        omega = rng.uniform(0.0, 2.0 * full_rate, (n, 4)).astype(np.float32)
        c.omega.assign(omega)
        c.compute_targets()
        r, theta, direction = c.r.numpy(), c.theta.numpy(), c.stride_direction.numpy()
        for w in range(n):
            p = g.assets[g.world_robot_np[w]].params.paper
            pattern = (r[w], theta[w], p.h, p.step_length, p.clearance, p.penetration, p.x_offset)
            lift = nc.swing_lift(omega[w], full_rate)
            target = nc.foot_target_hip(*pattern, c.y_lateral.numpy()[w], direction[w], lift)
            np.testing.assert_allclose(target, c.foot_pos_h.numpy()[w], atol=TOL, rtol=0)
    np.testing.assert_array_equal(nc.swing_lift(np.array([-1.0, 0.0, 6.0, 30.0]), 12.0), [0.0, 0.0, 0.5, 1.0])
    np.testing.assert_array_equal(nc.swing_lift(np.array([0.0, 3.0]), 0.0), [1.0, 1.0])  # off
    with pytest.raises(ValueError, match="swing_lift_full_hz scales steering"):
        CpgController(library_groups[0], 0.001, steering=False, cpg=cpg)


def test_float64_port_is_close_to_float32():
    """The float64 mode computes the same maths (no dtype leaks into float32 and back)."""
    theta = np.array([0.1, 1.0, 3.0, 6.0])
    r = np.array([0.5, 1.0, 2.0, 4.0])
    t64 = nc.foot_target_hip(r, theta, 0.3, 0.08, 0.07, 0.01, 0.02, np.array([0.1, -0.1, 0.1, -0.1]))
    t32 = nc.foot_target_hip(
        r.astype(np.float32), theta.astype(np.float32), 0.3, 0.08, 0.07, 0.01, 0.02, np.array([0.1, -0.1, 0.1, -0.1])
    )
    assert t64.dtype == np.float64 and t32.dtype == np.float32
    np.testing.assert_allclose(t64, t32, atol=1e-6)
