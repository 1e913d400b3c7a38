"""kernels/perturbations.py: the draws' ranges, the action's ring, the pushes and the observation noise, against
float64 numpy on random inputs."""

import numpy as np
import warp as wp

from manyquad.kernels import perturbations as kp
from manyquad.kernels.structs import filled

W = 64
RANGES = ((0.5, 1.5), (0.8, 1.2), (0.7, 1.3))
"""The actuator factors' ranges of ``_model``: motor strength, Kp, Kd."""


def _model(device: str, g: np.random.Generator, **ranges) -> kp.PerturbationModel:
    values = {
        "motor_strength": wp.vec2(0.5, 1.5),
        "kp_scale": wp.vec2(0.8, 1.2),
        "kd_scale": wp.vec2(0.7, 1.3),
        "latency_steps": wp.vec2i(0, 2),
        "push_velocity": wp.vec2(0.5, 1.0),
        "push_direction": wp.vec2(0.3, 1.9),
        "push_interval_steps": wp.vec2i(3, 7),
    } | ranges
    keys = wp.array(g.integers(0, 2**31 - 1, W).astype(np.int32), dtype=int, device=device)
    return filled(kp.PerturbationModel, seed=int(g.integers(0, 1000)), world_seed_key=keys, **values)


def test_reset_draws_stay_in_range_cover_it_and_touch_only_done_worlds(device, rng):
    g = rng.gen
    model = _model(device, g)
    done = g.integers(0, 2, W).astype(np.int32)
    done[:2] = 1
    actions = 8
    action = g.uniform(-1, 1, (W, actions)).astype(np.float32)
    outs = [wp.full(W, -5.0, dtype=float, device=device) for _ in range(3)]
    latency = wp.full(W, -5, dtype=int, device=device)
    history = wp.full((W, 3, actions), -5.0, dtype=float, device=device)
    push_left = wp.full(W, -5, dtype=int, device=device)
    counter = wp.array([int(g.integers(0, 1000))], dtype=int, device=device)
    wp.launch(
        kp.draw_reset_perturbations,
        dim=W,
        inputs=[model, wp.array(done, dtype=int, device=device), counter, wp.array(action, dtype=float, device=device)],
        outputs=[*outs, latency, history, push_left],
        device=device,
    )
    d = done == 1
    for out, (lo, hi) in zip(outs, ((0.5, 1.5), (0.8, 1.2), (0.7, 1.3)), strict=True):
        values = out.numpy()
        assert np.all((lo <= values[d]) & (values[d] <= hi)) and np.all(values[~d] == -5.0), rng.msg
        assert np.ptp(values[d]) > 0.0, rng.msg
    # Each factor its own draw: mapped back to u in [0, 1), the three differ (one shared draw would make them equal).
    u = [(out.numpy()[d] - lo) / (hi - lo) for out, (lo, hi) in zip(outs, RANGES, strict=True)]
    assert np.abs(u[0] - u[1]).max() > 0.1 and np.abs(u[1] - u[2]).max() > 0.1, rng.msg
    k, left = latency.numpy(), push_left.numpy()
    assert set(k[d]) <= {0, 1, 2} and np.all(k[~d] == -5), rng.msg
    assert set(left[d]) <= set(range(3, 8)) and np.all(left[~d] == -5), rng.msg
    np.testing.assert_array_equal(history.numpy()[d], np.broadcast_to(action[d][:, None], (d.sum(), 3, actions)))
    assert np.all(history.numpy()[~d] == -5.0)


def test_int_in_draws_every_integer_of_the_range_equally(device, rng):
    """``int_in`` over many worlds and steps: each of lo..hi about equally often, nothing outside."""
    g = rng.gen
    model = _model(device, g, latency_steps=wp.vec2i(1, 4))
    n = 4000
    counts = np.zeros(6, dtype=np.int64)
    for step in range(n // W):
        latency = wp.zeros(W, dtype=int, device=device)
        scratch = [wp.zeros(W, dtype=float, device=device) for _ in range(3)]
        wp.launch(
            kp.draw_reset_perturbations,
            dim=W,
            inputs=[
                model,
                wp.ones(W, dtype=int, device=device),
                wp.array([step], dtype=int, device=device),
                wp.zeros((W, 1), dtype=float, device=device),
            ],
            outputs=[
                *scratch,
                latency,
                wp.zeros((W, 1, 1), dtype=float, device=device),
                wp.zeros(W, dtype=int, device=device),
            ],
            device=device,
        )
        counts += np.bincount(latency.numpy(), minlength=6)
    assert counts[0] == 0 and counts[5] == 0, counts
    share = counts[1:5] / counts.sum()
    np.testing.assert_allclose(share, 0.25, atol=0.03, err_msg=rng.msg)


def test_delay_action_returns_the_action_of_k_steps_ago(device, rng):
    g = rng.gen
    slots, actions, steps = 3, 5, 9
    k = g.integers(0, slots, W).astype(np.int32)
    history = wp.zeros((W, slots, actions), dtype=float, device=device)
    out = wp.zeros((W, actions), dtype=float, device=device)
    sent = g.uniform(-1, 1, (steps, W, actions)).astype(np.float32)
    start = int(g.integers(0, 100))
    for t in range(steps):
        wp.launch(
            kp.delay_action,
            dim=W,
            inputs=[
                wp.array(k, dtype=int, device=device),
                wp.array([start + t], dtype=int, device=device),
                wp.array(sent[t], dtype=float, device=device),
            ],
            outputs=[history, out],
            device=device,
        )
        if t >= slots - 1:  # the ring is full
            np.testing.assert_array_equal(out.numpy(), sent[t - k, np.arange(W)], err_msg=rng.msg)


def test_push_bases_adds_the_drawn_horizontal_push_when_its_timer_runs_out(device, rng):
    g = rng.gen
    model = _model(device, g)
    dof_stride = 18
    left0 = g.integers(1, 4, W).astype(np.int32)
    qd0 = g.uniform(-2, 2, (W, dof_stride)).astype(np.float32)
    left, qd = wp.array(left0, dtype=int, device=device), wp.array(qd0, dtype=float, device=device)
    push = wp.zeros(W, dtype=wp.vec3, device=device)
    # Bases at random poses (quaternions xyzw, of any yaw and some roll and pitch).
    q0 = g.uniform(-1, 1, (W, 7 + 12)).astype(np.float32)
    yaw, tilt = g.uniform(-np.pi, np.pi, W), g.uniform(-0.3, 0.3, W)
    q0[:, 3:7] = np.stack([np.sin(tilt / 2), np.zeros(W), np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)
    q0[:, 3:7] /= np.linalg.norm(q0[:, 3:7], axis=1, keepdims=True)
    joint_q = wp.array(q0, dtype=float, device=device)
    counter = wp.array([int(g.integers(0, 1000))], dtype=int, device=device)
    wp.launch(kp.push_bases, dim=W, inputs=[model, counter, joint_q], outputs=[left, qd, push], device=device)
    pushed = left0 == 1
    assert pushed.any() and (~pushed).any(), rng.msg
    dv = push.numpy().astype(np.float64)
    np.testing.assert_array_equal(dv[~pushed], 0.0)
    np.testing.assert_array_equal(left.numpy()[~pushed], left0[~pushed] - 1)
    assert set(left.numpy()[pushed]) <= set(range(3, 8)), rng.msg
    magnitude = np.linalg.norm(dv[pushed, :2], axis=1)
    assert np.all((0.5 - 1e-6 <= magnitude) & (magnitude <= 1.0 + 1e-6)) and np.all(dv[:, 2] == 0.0), rng.msg
    # The direction from the base's heading (its yaw, float64 from the quaternion) lies in [0.3, 1.9] rad.
    x, y, z, w = (q0[pushed, 3:7].astype(np.float64) / np.linalg.norm(q0[pushed, 3:7], axis=1, keepdims=True)).T
    heading = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    relative = np.mod(np.arctan2(dv[pushed, 1], dv[pushed, 0]) - heading, 2 * np.pi)
    assert np.all((0.3 - 1e-4 <= relative) & (relative <= 1.9 + 1e-4)), rng.msg
    # Magnitude and direction are separate draws: as fractions of their ranges they differ.
    assert np.abs((magnitude - 0.5) / 0.5 - (relative - 0.3) / 1.6).max() > 0.1, rng.msg
    expected = qd0.astype(np.float64)
    expected[:, :3] += dv
    np.testing.assert_allclose(qd.numpy(), expected, rtol=0, atol=1e-6, err_msg=rng.msg)


def test_push_velocity_change_against_numpy(device, rng):
    g = rng.gen
    magnitude, angle = g.uniform(0, 3, W).astype(np.float32), g.uniform(-7, 7, W).astype(np.float32)

    @wp.kernel
    def change(m: wp.array[float], a: wp.array[float], out: wp.array[wp.vec3]):
        i = wp.tid()
        out[i] = kp.push_velocity_change(m[i], a[i])

    out = wp.zeros(W, dtype=wp.vec3, device=device)
    wp.launch(
        change,
        dim=W,
        inputs=[wp.array(magnitude, device=device), wp.array(angle, device=device)],
        outputs=[out],
        device=device,
    )
    m, a = magnitude.astype(np.float64), angle.astype(np.float64)
    ref = np.stack([m * np.cos(a), m * np.sin(a), np.zeros(W)], axis=1)
    np.testing.assert_allclose(out.numpy(), ref, rtol=0, atol=2e-6, err_msg=rng.msg)


def test_observation_noise_is_bounded_by_its_scale_and_absent_where_it_is_zero(device, rng):
    g = rng.gen
    dim = 20
    scale = np.where(g.random(dim) < 0.5, g.uniform(0.01, 1.0, dim), 0.0).astype(np.float32)
    scale[:2] = (0.0, 0.5)
    obs = g.uniform(-3, 3, (W, dim)).astype(np.float32)
    keys = wp.array(g.integers(0, 2**31 - 1, W).astype(np.int32), dtype=int, device=device)
    for gaussian in (0, 1):
        out = wp.zeros((W, dim), dtype=float, device=device)
        wp.launch(
            kp.add_observation_noise,
            dim=W,
            inputs=[
                3,
                keys,
                wp.array(scale, device=device),
                gaussian,
                wp.array([7], dtype=int, device=device),
                wp.array(obs, device=device),
            ],
            outputs=[out],
            device=device,
        )
        noise = (out.numpy().astype(np.float64) - obs) / np.where(scale > 0, scale, 1.0)
        np.testing.assert_array_equal(out.numpy()[:, scale == 0.0], obs[:, scale == 0.0])
        if gaussian:
            assert np.abs(noise).max() > 2.0, rng.msg
        else:
            assert np.abs(noise).max() <= 1.0 + 1e-5, rng.msg
        assert np.abs(noise[:, 1]).mean() > 0.2 and len(np.unique(noise[:, 1])) == W, rng.msg
