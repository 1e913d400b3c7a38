"""kernels/perturbation_streams.py: the plain-Python replica of the perturbation kernels' streams draws the kernels'
numbers (reset draws, pushes, uniform and Gaussian observation noise), so that native MuJoCo gets the env's."""

import numpy as np
import pytest
import warp as wp

from manyquad.kernels import perturbation_streams as ps
from manyquad.kernels import perturbations as kp
from manyquad.kernels.structs import filled

W = 16


def _model(device: str, g: np.random.Generator) -> tuple[kp.PerturbationModel, np.ndarray, int]:
    keys = g.integers(0, 2**31 - 1, W).astype(np.int32)
    seed = int(g.integers(0, 1000))
    model = filled(
        kp.PerturbationModel,
        seed=seed,
        world_seed_key=wp.array(keys, dtype=int, device=device),
        motor_strength=wp.vec2(0.5, 1.5),
        kp_scale=wp.vec2(0.8, 1.2),
        kd_scale=wp.vec2(0.7, 1.3),
        latency_steps=wp.vec2i(0, 4),
        push_velocity=wp.vec2(0.5, 1.0),
        push_direction=wp.vec2(0.2, 2.5),
        push_interval_steps=wp.vec2i(3, 7),
    )
    return model, keys, seed


def test_the_reset_draws_and_the_pushes_are_the_kernels(device, rng):
    g = rng.gen
    model, keys, seed = _model(device, g)
    counter = int(g.integers(0, 10**6))
    counter_wp = wp.array([counter], dtype=int, device=device)
    scales = [wp.zeros(W, dtype=float, device=device) for _ in range(3)]
    latency, push_left = wp.zeros(W, dtype=int, device=device), wp.zeros(W, dtype=int, device=device)
    wp.launch(
        kp.draw_reset_perturbations,
        dim=W,
        inputs=[model, wp.ones(W, dtype=int, device=device), counter_wp, wp.zeros((W, 8), dtype=float, device=device)],
        outputs=[*scales, latency, wp.zeros((W, 5, 8), dtype=float, device=device), push_left],
        device=device,
    )
    for w, key in enumerate(keys):
        actuator = ps.WorldStream(seed, ps.SALT_ACTUATOR, int(key), counter)
        for out, lo_hi in zip(scales, ((0.5, 1.5), (0.8, 1.2), (0.7, 1.3)), strict=True):
            assert actuator.uniform_in(*lo_hi) == out.numpy()[w], rng.msg
        assert ps.WorldStream(seed, ps.SALT_LATENCY, int(key), counter).int_in(0, 4) == latency.numpy()[w], rng.msg
        assert ps.WorldStream(seed, ps.SALT_PUSH, int(key), counter).int_in(3, 7) == push_left.numpy()[w], rng.msg

    joint_qd = wp.zeros((W, 18), dtype=float, device=device)
    yaw = g.uniform(-np.pi, np.pi, W)  # bases turned about z: the push's direction is from the heading
    joint_q = np.zeros((W, 19), dtype=np.float32)
    joint_q[:, 5], joint_q[:, 6] = np.sin(yaw / 2), np.cos(yaw / 2)
    left = wp.ones(W, dtype=int, device=device)  # every world pushed now
    dv = wp.zeros(W, dtype=wp.vec3, device=device)
    wp.launch(
        kp.push_bases,
        dim=W,
        inputs=[model, counter_wp, wp.array(joint_q, dtype=float, device=device)],
        outputs=[left, joint_qd, dv],
        device=device,
    )
    for w, key in enumerate(keys):
        stream = ps.WorldStream(seed, ps.SALT_PUSH + 1, int(key), counter)
        magnitude, angle = stream.uniform_in(0.5, 1.0), yaw[w] + stream.uniform_in(0.2, 2.5)
        expected = [magnitude * np.cos(angle), magnitude * np.sin(angle), 0.0]
        np.testing.assert_allclose(dv.numpy()[w], expected, atol=2e-6, err_msg=rng.msg)
        assert stream.int_in(3, 7) == left.numpy()[w], rng.msg


@pytest.mark.parametrize("gaussian", [0, 1])
def test_the_observation_noise_is_the_kernel_s(device, rng, gaussian):
    g = rng.gen
    _, keys, seed = _model(device, g)
    counter, entries = int(g.integers(0, 10**6)), 20
    scale = g.uniform(0.0, 1.0, entries).astype(np.float32)
    obs = wp.zeros((W, entries), dtype=float, device=device)
    wp.launch(
        kp.add_observation_noise,
        dim=W,
        inputs=[
            *(seed, wp.array(keys, dtype=int, device=device), wp.array(scale, dtype=float, device=device), gaussian),
            *(wp.array([counter], dtype=int, device=device), wp.zeros((W, entries), dtype=float, device=device)),
        ],
        outputs=[obs],
        device=device,
    )
    for w, key in enumerate(keys):
        stream = ps.WorldStream(seed, ps.SALT_NOISE, int(key), counter)
        n = [stream.randn() if gaussian else 2.0 * stream.randf() - 1.0 for _ in range(entries)]
        np.testing.assert_allclose(obs.numpy()[w], scale * np.array(n), atol=1e-5, err_msg=rng.msg)
