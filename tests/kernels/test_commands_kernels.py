"""kernels/commands.py: when commands are drawn, what they are drawn from, and the hold."""

import numpy as np
import warp as wp

from manyquad.kernels import commands as cm

W = 4096
RANGES = ((-1.0, 1.5), (-0.5, 0.5), (-1.0, 1.0))


def _launch(device, done, steps_left, command, hold=0, counter=0, zero_fraction=0.2, resample_steps=7, seed=3):
    keys = wp.array(np.arange(W, dtype=np.int32) * 7919, dtype=int, device=device)
    wp.launch(
        cm.resample_commands,
        dim=W,
        inputs=[
            seed,
            resample_steps,
            zero_fraction,
            *(wp.vec2(*r) for r in RANGES),
            keys,
            wp.array(done.astype(np.int32), dtype=int, device=device),
            wp.array(np.array([counter], dtype=np.int32), dtype=int, device=device),
            wp.array(np.array([hold], dtype=np.int32), dtype=int, device=device),
            steps_left,
        ],
        outputs=[command],
        device=device,
    )
    return steps_left.numpy(), command.numpy()


def test_reset_envs_draw_from_the_ranges_with_zero_commands(device, rng):
    steps_left = wp.zeros(W, dtype=int, device=device)
    command = wp.zeros((W, 3), dtype=float, device=device)
    left, c = _launch(device, np.ones(W), steps_left, command, zero_fraction=0.2)
    assert (left == 7).all()
    zero = (c == 0.0).all(axis=1)
    assert 0.17 < zero.mean() < 0.23  # zero_fraction of the draws, about
    for k, (lo, hi) in enumerate(RANGES):
        x = c[~zero, k]
        assert lo <= x.min() and x.max() <= hi
        assert abs(x.mean() - 0.5 * (lo + hi)) < 0.05 * (hi - lo)  # uniform: centred
        assert x.std() > 0.25 * (hi - lo)  # and spread (uniform's std is 0.29 of the range)


def test_commands_are_redrawn_when_their_time_is_up_and_held_on_request(device, rng):
    g = rng.gen
    start = g.integers(1, 5, W).astype(np.int32)
    steps_left = wp.array(start, dtype=int, device=device)
    before = g.uniform(-1.0, 1.0, (W, 3)).astype(np.float32)
    command = wp.array(before, dtype=float, device=device)
    done = (g.uniform(size=W) < 0.1).astype(np.int32)
    left, c = _launch(device, done, steps_left, command, counter=5)
    redrawn = (done == 1) | (start == 1)
    np.testing.assert_array_equal(left, np.where(redrawn, 7, start - 1), err_msg=rng.msg)
    np.testing.assert_array_equal(c[~redrawn], before[~redrawn])
    assert (c[redrawn] != before[redrawn]).any(axis=1).all(), rng.msg
    # While held nothing changes: neither the commands nor the timers.
    left2, c2 = _launch(device, np.ones(W), steps_left, command, hold=1, counter=6)
    np.testing.assert_array_equal(left2, left)
    np.testing.assert_array_equal(c2, c)


def test_draws_depend_on_the_seed_and_the_step(device):
    def draw(seed, counter):
        return _launch(
            device,
            np.ones(W),
            wp.zeros(W, dtype=int, device=device),
            wp.zeros((W, 3), dtype=float, device=device),
            counter=counter,
            seed=seed,
        )[1]

    a = draw(3, 0)
    np.testing.assert_array_equal(a, draw(3, 0))
    assert not np.array_equal(a, draw(4, 0)) and not np.array_equal(a, draw(3, 1))
