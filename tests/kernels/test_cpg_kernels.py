"""kernels/cpg.py against float64 numpy references: action mapping, exact oscillator flow, phase wrapping."""

import numpy as np
import pytest
import warp as wp

from manyquad.kernels import constants, cpg

DT = 1.0e-3
W = 64


def _arr(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _exact_flow(r0: np.ndarray, dr0: np.ndarray, mu: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form solution of r'' = a (a/4 (mu - r) - r') in float64."""
    k = 0.5 * constants.CONVERGENCE_A
    e0 = r0 - mu
    c = dr0 + k * e0
    decay = np.exp(-k * t)
    return mu + (e0 + c * t) * decay, (dr0 - k * c * t) * decay


def _rk4(r: np.ndarray, dr: np.ndarray, mu: np.ndarray, t: float, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """Fine-step classical RK4 of the same ODE in float64, mu held constant over ``t``."""
    a = constants.CONVERGENCE_A
    h = t / substeps

    def f(x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return v, a * (0.25 * a * (mu - x) - v)

    for _ in range(substeps):
        k1 = f(r, dr)
        k2 = f(r + 0.5 * h * k1[0], dr + 0.5 * h * k1[1])
        k3 = f(r + 0.5 * h * k2[0], dr + 0.5 * h * k2[1])
        k4 = f(r + h * k3[0], dr + h * k3[1])
        r = r + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        dr = dr + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    return r, dr


class _Oscillators:
    """Oscillator state on the device, stepped in place (the ``*_in`` and ``*_out`` arrays alias)."""

    def __init__(self, r0: np.ndarray, dr0: np.ndarray, theta0: np.ndarray, device: str):
        self.device = device
        self.r, self.dr, self.theta = _arr(r0, device), _arr(dr0, device), _arr(theta0, device)

    def step(self, mu: wp.array, omega: wp.array, dt: float = DT) -> None:
        wp.launch(
            cpg.oscillator_step,
            dim=self.r.shape,
            inputs=[mu, omega, self.r, self.dr, self.theta, dt],
            outputs=[self.r, self.dr, self.theta],
            device=self.device,
        )


def test_constants_are_the_paper_s_values():
    c = constants
    assert (c.MU_MIN, c.MU_MAX, c.F_MIN_HZ, c.F_MAX_HZ, c.CONVERGENCE_A) == (0.5, 4.0, 0.0, 5.0, 150.0)
    assert cpg.ACTION_DIM == 8


@pytest.mark.parametrize(
    "f_min_hz, stand, ceilings",
    [(0.0, False, False), ("random", False, False), ("random", True, False), (0.0, False, True)],
)
def test_action_mapping_clips_and_maps_linearly(device, rng, f_min_hz, stand, ceilings):
    """The paper's range (f_min = 0), a random frequency floor in (0, 5) Hz (``CpgConfig.frequency_min_hz``), the
    floor lifted where the velocity command is exactly zero (``stand_on_zero_command``), and random per-world
    ceilings in (f_min, 20] Hz (``EnvConfig.frequency_max_hz``; else the paper's 5 Hz everywhere)."""
    f_min = float(rng.gen.uniform(0.1, 4.9)) if f_min_hz == "random" else f_min_hz
    f_max = rng.gen.uniform(f_min + 0.1, 20.0, W) if ceilings else np.full(W, 5.0)
    f_max = f_max.astype(np.float32).astype(np.float64)
    action = rng.gen.uniform(-3.0, 3.0, size=(W, 8))
    action[0] = [-1.0, 1.0, -1.0, 1.0, 1.0, -1.0, 0.0, -5.0]  # the end points and beyond
    action[1] = [0.0, -1e-7, 1e-7, 10.0, -10.0, 0.5, -0.5, 1.0]
    command = rng.gen.uniform(-1.0, 1.0, size=(W, 3))
    zero = rng.gen.random(W) < 0.5
    zero[:2] = True, False  # both kinds whatever the draw
    command[zero] = 0.0
    command[1] = [0.0, 0.0, 1e-30]  # not zero: one component is enough to keep the floor
    mu, omega = wp.zeros((W, 4), dtype=float, device=device), wp.zeros((W, 4), dtype=float, device=device)
    wp.launch(
        cpg.action_to_cpg_command,
        dim=W,
        inputs=[_arr(action, device), _arr(command, device), _arr(f_max, device), f_min, int(stand)],
        outputs=[mu, omega],
        device=device,
    )

    u = np.clip(action.astype(np.float32).astype(np.float64), -1.0, 1.0)
    f_lo = np.where(zero & stand, 0.0, f_min)[:, None]
    mu_ref = 0.5 + (u[:, :4] + 1.0) / 2.0 * (4.0 - 0.5)
    omega_ref = 2.0 * np.pi * (f_lo + (u[:, 4:] + 1.0) / 2.0 * (f_max[:, None] - f_lo))
    np.testing.assert_allclose(mu.numpy(), mu_ref, rtol=1e-6, atol=1e-6, err_msg=rng.msg)
    np.testing.assert_allclose(omega.numpy(), omega_ref, rtol=1e-6, atol=1e-5, err_msg=rng.msg)
    assert mu.numpy().min() >= 0.5 and mu.numpy().max() <= 4.0, rng.msg
    omega_np = omega.numpy()
    assert (omega_np.min(axis=1) >= 2.0 * np.pi * f_lo[:, 0] * (1.0 - 1e-6)).all(), rng.msg
    assert (omega_np.max(axis=1) <= 2.0 * np.pi * f_max * (1.0 + 1e-6)).all(), rng.msg
    assert omega_np[0, 0] == pytest.approx(2.0 * np.pi * f_max[0], rel=1e-6), rng.msg  # a = 1: the world's ceiling
    stopped = omega_np[0, 1] == 0.0  # world 0: a zero command and a[5] = -1, the bottom of the range
    assert stopped == (stand or f_min == 0.0), rng.msg


def test_amplitude_follows_the_exact_critically_damped_solution(device, rng):
    g = rng.gen
    r0, dr0 = g.uniform(0.0, 5.0, (W, 4)), g.uniform(-60.0, 60.0, (W, 4))
    mu_np, theta0 = g.uniform(0.5, 4.0, (W, 4)), g.uniform(0.0, 6.28, (W, 4))
    r0, dr0, mu_np = (x.astype(np.float32).astype(np.float64) for x in (r0, dr0, mu_np))
    osc = _Oscillators(r0, dr0, theta0, device)
    mu, omega = _arr(mu_np, device), _arr(np.zeros((W, 4)), device)

    steps = 200  # 0.2 s
    worst_r, worst_dr = 0.0, 0.0
    for n in range(1, steps + 1):
        osc.step(mu, omega)
        if n % 10 == 0:
            r_ref, dr_ref = _exact_flow(r0, dr0, mu_np, n * DT)
            worst_r = max(worst_r, np.abs(osc.r.numpy() - r_ref).max())
            worst_dr = max(worst_dr, (np.abs(osc.dr.numpy() - dr_ref) / (1.0 + np.abs(dr0))).max())
    assert worst_r < 1e-4, f"r deviates from the closed form by {worst_r:.3g}; {rng.msg}"
    assert worst_dr < 1e-4, f"r' deviates from the closed form by {worst_dr:.3g} (relative); {rng.msg}"
    np.testing.assert_allclose(osc.r.numpy(), mu_np, atol=1e-4, err_msg=f"r has not converged to mu; {rng.msg}")
    np.testing.assert_allclose(osc.theta.numpy(), theta0.astype(np.float32), atol=0.0, err_msg="omega = 0 moved theta")


def test_amplitude_matches_fine_rk4_with_piecewise_constant_mu(device, rng):
    """mu changes every 10 physics steps (the 100 Hz policy); RK4 at 10 us integrates the same ODE in float64."""
    g = rng.gen
    r, dr = g.uniform(0.0, 5.0, (W, 4)), g.uniform(-30.0, 30.0, (W, 4))
    r, dr = r.astype(np.float32).astype(np.float64), dr.astype(np.float32).astype(np.float64)
    osc = _Oscillators(r, dr, np.zeros((W, 4)), device)
    omega = _arr(np.zeros((W, 4)), device)
    worst = 0.0
    for _ in range(8):  # 80 ms, 8 commands
        mu_np = g.uniform(0.5, 4.0, (W, 4)).astype(np.float32).astype(np.float64)
        mu = _arr(mu_np, device)
        for _ in range(10):
            osc.step(mu, omega)
            r, dr = _rk4(r, dr, mu_np, DT, substeps=20)
            worst = max(worst, np.abs(osc.r.numpy() - r).max(), (np.abs(osc.dr.numpy() - dr) / 100.0).max())
    assert worst < 1e-4, f"deviation from RK4 {worst:.3g} (r [-], r'/100 [1/s]); {rng.msg}"


def test_phase_advances_by_omega_t_and_stays_in_range(device, rng):
    g = rng.gen
    theta0 = g.uniform(0.0, 2.0 * np.pi, (W, 4)).astype(np.float32)
    theta0[0] = [0.0, np.nextafter(np.float32(2.0 * np.pi), np.float32(0.0)), 1e-30, 3.0]
    f_hz = g.uniform(0.0, 5.0, (W, 4))
    f_hz[1] = [0.0, 5.0, 1.0, 2.5]
    omega_np = (2.0 * np.pi * f_hz).astype(np.float32)
    osc = _Oscillators(np.ones((W, 4)), np.zeros((W, 4)), theta0, device)
    mu, omega = _arr(np.ones((W, 4)), device), _arr(omega_np, device)

    steps = 3000
    lo, hi = np.inf, -np.inf
    for _ in range(steps):
        osc.step(mu, omega)
        th = osc.theta.numpy()
        lo, hi = min(lo, th.min()), max(hi, th.max())
    assert lo >= 0.0 and hi < 2.0 * np.pi, f"theta left [0, 2 pi): [{lo!r}, {hi!r}]; {rng.msg}"

    expected = np.mod(theta0.astype(np.float64) + omega_np.astype(np.float64) * DT * steps, 2.0 * np.pi)
    diff = np.angle(np.exp(1j * (osc.theta.numpy().astype(np.float64) - expected)))
    assert np.abs(diff).max() < 2e-3, f"phase error {np.abs(diff).max():.3g} rad after {steps} steps; {rng.msg}"


def test_phase_wrap_edge_cases(device):
    """theta_out = wrap(theta_in) with omega = 0: the float32 edge cases land in [0, 2 pi) on the right angle."""
    two_pi32 = np.float32(2.0 * np.pi)
    below = np.nextafter(two_pi32, np.float32(0.0))
    cases = np.array(
        [0.0, -0.0, -1e-30, -1e-8, -1e-6, two_pi32, below, 2.0 * np.pi, -two_pi32, 4.0 * np.pi, -below, 20.0, -20.0],
        dtype=np.float32,
    )
    theta0 = np.resize(cases, 16).reshape(4, 4)
    osc = _Oscillators(np.ones((4, 4)), np.zeros((4, 4)), theta0, device)
    zeros = _arr(np.zeros((4, 4)), device)
    osc.step(_arr(np.ones((4, 4)), device), zeros)
    th = osc.theta.numpy()
    assert th.min() >= 0.0 and th.max() < 2.0 * np.pi, th
    diff = np.angle(np.exp(1j * (th.astype(np.float64) - theta0.astype(np.float64))))
    assert np.abs(diff).max() < 1e-5, diff
