"""kernels/cpg.py ``coupled_oscillator_step`` (the optional phase coupling) against float64 numpy references."""

import numpy as np
import pytest
import warp as wp

from manyquad.control import numpy_control as nc
from manyquad.kernels import cpg

DT = 1.0e-3
W = 32


def _arr(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _angle_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| as angles [rad], in [0, pi]."""
    return np.abs(np.angle(np.exp(1j * (np.asarray(a, np.float64) - np.asarray(b, np.float64)))))


def _reference_pull(theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """sum_{j != i} sin(theta_j - theta_i - (psi_j - psi_i)) per world and leg, float64, written independently of
    ``numpy_control`` (a matrix of all pairs; the diagonal term is sin(0) = 0)."""
    delta = theta - psi  # (W, 4)
    return np.sin(delta[:, None, :] - delta[:, :, None]).sum(axis=-1)


class _Coupled:
    """Oscillator state on the device, stepped in place by the coupled kernel (aliased ``*_in`` / ``*_out``)."""

    def __init__(self, r0: np.ndarray, dr0: np.ndarray, theta0: np.ndarray, device: str):
        self.device = device
        self.r, self.dr, self.theta = _arr(r0, device), _arr(dr0, device), _arr(theta0, device)

    def step(self, mu: wp.array, omega: wp.array, psi: np.ndarray, weight: float, dt: float = DT) -> None:
        wp.launch(
            cpg.coupled_oscillator_step,
            dim=self.r.shape[0],
            inputs=[mu, omega, self.r, self.dr, self.theta, wp.vec4(*psi.astype(np.float32)), weight, dt],
            outputs=[self.r, self.dr, self.theta],
            device=self.device,
        )


@pytest.mark.parametrize("gait", sorted(nc.GAIT_PHASE_OFFSETS))
def test_one_step_follows_the_float64_reference(device, rng, gait):
    g = rng.gen
    psi = nc.gait_phase_offsets(gait)
    theta0 = g.uniform(0.0, 2.0 * np.pi, (W, 4))
    omega = 2.0 * np.pi * g.uniform(0.0, 5.0, (W, 4))
    mu, r0, dr0 = g.uniform(0.5, 4.0, (W, 4)), g.uniform(0.0, 4.5, (W, 4)), g.uniform(-50.0, 50.0, (W, 4))
    weight = float(g.uniform(0.5, 20.0))
    state = [x.astype(np.float32).astype(np.float64) for x in (theta0, omega, mu, r0, dr0)]
    theta0, omega, mu, r0, dr0 = state
    osc = _Coupled(r0, dr0, theta0, device)
    osc.step(_arr(mu, device), _arr(omega, device), psi, weight)

    expected_theta = np.mod(theta0 + (omega + weight * _reference_pull(theta0, psi)) * DT, 2.0 * np.pi)
    err = _angle_error(osc.theta.numpy(), expected_theta).max()
    assert err < 2e-6, f"{gait}: phase error {err:.3g} rad after one step (w = {weight:.3g}); {rng.msg}"
    theta = osc.theta.numpy()
    assert theta.min() >= 0.0 and theta.max() < 2.0 * np.pi, f"theta left [0, 2 pi); {rng.msg}"
    # The amplitude keeps the uncoupled exact flow: compare with the port's float64 step.
    r_ref, dr_ref, _ = nc.oscillator_step(mu, omega, r0, dr0, theta0, DT)
    np.testing.assert_allclose(osc.r.numpy(), r_ref, atol=2e-6, rtol=1e-6, err_msg=rng.msg)
    np.testing.assert_allclose(osc.dr.numpy(), dr_ref, atol=2e-4, rtol=1e-5, err_msg=rng.msg)


def test_the_numpy_port_is_the_same_function_in_float64(rng):
    """``numpy_control.coupled_oscillator_step`` (the deployment path) against the matrix form above."""
    g = rng.gen
    psi = nc.gait_phase_offsets("walk")
    for _ in range(20):
        theta, omega = g.uniform(0.0, 2.0 * np.pi, 4), g.uniform(0.0, 30.0, 4)
        weight = float(g.uniform(0.0, 20.0))
        _, _, got = nc.coupled_oscillator_step(np.ones(4), omega, np.ones(4), np.zeros(4), theta, DT, psi, weight)
        want = theta + (omega + weight * _reference_pull(theta[None], psi)[0]) * DT
        assert _angle_error(got, want).max() < 1e-12, rng.msg


def test_zero_weight_is_the_uncoupled_step_bit_for_bit(device, rng):
    g = rng.gen
    theta0, r0, dr0 = g.uniform(0.0, 2.0 * np.pi, (W, 4)), g.uniform(0.0, 4.5, (W, 4)), g.uniform(-9.0, 9.0, (W, 4))
    mu, omega = _arr(g.uniform(0.5, 4.0, (W, 4)), device), _arr(g.uniform(0.0, 31.4, (W, 4)), device)
    coupled = _Coupled(r0, dr0, theta0, device)
    plain = [_arr(x, device) for x in (r0, dr0, theta0)]
    for _ in range(50):
        coupled.step(mu, omega, nc.gait_phase_offsets("trot"), 0.0)
        wp.launch(cpg.oscillator_step, dim=(W, 4), inputs=[mu, omega, *plain, DT], outputs=plain, device=device)
    for got, want in zip((coupled.r, coupled.dr, coupled.theta), plain, strict=True):
        np.testing.assert_array_equal(got.numpy(), want.numpy(), err_msg=rng.msg)


@pytest.mark.parametrize("gait", ["trot", "walk"])
def test_the_phases_settle_into_the_gait_at_the_predicted_rate(device, rng, gait):
    """Legs at one frequency from random phases: the differences reach the gait's, and a small error decays as
    ``exp(-4 w t)`` (the float64 linearization); without coupling the random differences stay."""
    g = rng.gen
    psi, weight, f_hz = nc.gait_phase_offsets(gait), 2.0, 2.0
    theta0 = g.uniform(0.0, 2.0 * np.pi, (W, 4))
    # Keep away from the unstable equilibria (e.g. two legs exactly opposite their target): start within 0.8 pi.
    theta0 = psi + (theta0[:, :1] - psi[:1]) + g.uniform(-0.4 * np.pi, 0.4 * np.pi, (W, 4))
    omega = _arr(np.full((W, 4), 2.0 * np.pi * f_hz), device)
    mu = _arr(np.ones((W, 4)), device)
    coupled, uncoupled = _Coupled(np.ones((W, 4)), np.zeros((W, 4)), theta0, device), None
    uncoupled = _Coupled(np.ones((W, 4)), np.zeros((W, 4)), theta0, device)

    def gait_error(theta: np.ndarray) -> np.ndarray:
        """Largest distance of the legs' phases from the gait, relative to leg FL, per world [rad]."""
        rel = (theta - theta[:, :1]) - (psi - psi[0])
        return _angle_error(rel, 0.0).max(axis=1)

    errors = []
    for _ in range(3):  # 3 x 0.5 s
        for _ in range(500):
            coupled.step(mu, omega, psi, weight)
            uncoupled.step(mu, omega, psi, 0.0)
        errors.append(gait_error(coupled.theta.numpy()))
    start = gait_error(theta0)
    assert errors[-1].max() < 1e-3, f"{gait}: phases still {errors[-1].max():.3g} rad from the gait; {rng.msg}"
    np.testing.assert_allclose(gait_error(uncoupled.theta.numpy()), start, atol=2e-3, err_msg=rng.msg)
    # Linear regime (errors below 0.1 rad): over 0.5 s the error shrinks by exp(-4 w 0.5) = exp(-4). Above 0.01 rad,
    # so that 0.5 s later it is still far above the float32 floor (phase rounding of ~2.4e-7 rad a step, which the
    # coupling holds at about 2.4e-7 / (4 w dt) = 3e-5 rad).
    small = (errors[0] < 0.1) & (errors[0] > 0.01)
    assert small.any(), f"no world in the linear regime after 0.5 s: {errors[0]}; {rng.msg}"
    ratio = errors[1][small] / errors[0][small]
    np.testing.assert_allclose(ratio, np.exp(-4.0 * weight * 0.5), rtol=0.1, err_msg=rng.msg)
