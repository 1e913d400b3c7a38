"""The CPG command filter (``kernels/constants.py``: ``low_pass_gain``; ``kernels/cpg.py``: ``low_pass_command``)
against float64 numpy."""

import decimal
import math

import numpy as np
import pytest
import warp as wp

from manyquad.kernels import constants, cpg

W = 32
OMEGA_MAX = 2.0 * math.pi * 5.0
"""[rad/s], the largest phase rate command."""


def _arr(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def test_gain_is_the_exact_discretization(rng):
    for _ in range(20):
        dt, tau = rng.gen.uniform(1e-4, 0.05), rng.gen.uniform(1e-3, 5.0)
        # The reference in 40 decimal digits: 1 - np.exp(-x) itself loses ~1e-12 relative for x ~ 1e-5.
        exact = float(1 - (-decimal.Decimal(dt) / decimal.Decimal(tau)).exp(decimal.Context(prec=40)))
        assert constants.low_pass_gain(dt, tau) == pytest.approx(exact, rel=1e-12, abs=0.0), rng.msg
    assert constants.low_pass_gain(0.01, 0.0) == 1.0  # off: the command itself
    assert constants.low_pass_gain(0.01, 1e-9) == 1.0  # a tiny tau passes the command through, without a NaN
    for dt, tau in ((0.01, -0.1), (0.01, math.nan), (0.01, math.inf), (0.0, 0.1)):
        with pytest.raises(ValueError, match="low_pass_gain"):
            constants.low_pass_gain(dt, tau)


def test_filter_steps_follow_the_float64_reference_and_stay_bounded(device, rng):
    """Many control steps of random commands (bang-bang and in between) from random states, in place."""
    steps, control_dt = 200, 0.01
    gain = constants.low_pass_gain(control_dt, rng.gen.uniform(0.02, 1.0))
    omega0 = rng.gen.uniform(0.0, OMEGA_MAX, size=(W, 4))
    commands = rng.gen.uniform(0.0, OMEGA_MAX, size=(steps, W, 4))
    commands[:, : W // 2] = OMEGA_MAX * rng.gen.integers(0, 2, size=(steps, W // 2, 4))  # 0 or 5 Hz, as trained
    omega, omega_cmd = _arr(omega0, device), wp.zeros((W, 4), dtype=float, device=device)
    ref = omega0.astype(np.float32).astype(np.float64)
    worst = 0.0
    for command in commands:
        previous = omega.numpy().astype(np.float64)
        omega_cmd.assign(command.astype(np.float32))
        wp.launch(cpg.low_pass_command, dim=(W, 4), inputs=[omega_cmd, omega, gain], outputs=[omega], device=device)
        ref = ref + gain * (command.astype(np.float32).astype(np.float64) - ref)
        got = omega.numpy().astype(np.float64)
        worst = max(worst, float(np.abs(got - ref).max()))
        # Each step moves by at most gain * |command - last| <= gain * OMEGA_MAX and stays in the command's range.
        change = np.abs(got - previous)
        assert (change <= gain * np.abs(command - previous) + 1e-5).all(), rng.msg
        assert got.min() >= 0.0 and got.max() <= OMEGA_MAX * (1.0 + 1e-6), rng.msg
    # float32 rounding of one multiply-add per step, contracted by (1 - gain): a few ulp of OMEGA_MAX.
    assert worst < 2e-5, f"{worst:.2e}, {rng.msg}"


def test_a_held_command_is_approached_exponentially(device):
    """tau = 0.2 s: after t = tau the gap is 1/e of the initial one (63 % of a step), after 3 tau 5 %."""
    tau, control_dt = 0.2, 0.01
    gain = constants.low_pass_gain(control_dt, tau)
    omega, command = wp.zeros((1, 4), dtype=float, device=device), _arr(np.full((1, 4), OMEGA_MAX), device)
    gaps = []
    for _ in range(60):
        wp.launch(cpg.low_pass_command, dim=(1, 4), inputs=[command, omega, gain], outputs=[omega], device=device)
        gaps.append(1.0 - float(omega.numpy()[0, 0]) / OMEGA_MAX)
    np.testing.assert_allclose(gaps[19], math.exp(-1.0), rtol=1e-5)
    np.testing.assert_allclose(gaps[59], math.exp(-3.0), rtol=1e-4)
