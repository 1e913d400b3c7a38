"""Rhythm generator of the CPG-RL layer: action mapping and the per-leg amplitude/phase oscillators.

One oscillator per leg, no coupling (the paper's rhythm generator):

    r'' = a (a/4 (mu - r) - r'),    theta' = omega,    a = CONVERGENCE_A = 150 [1/s].

The policy's amplitude and frequency entries per world (``kernels/action_layout.py``: the paper's 8 actions
``[mu_FL, mu_FR, mu_HL, mu_HR, f_FL, f_FR, f_HL, f_HR]``, which later layouts extend) are clipped to [-1, 1] and
mapped linearly to ``mu in [MU_MIN, MU_MAX]`` and ``f in [f_min, f_max]``, ``omega = 2 pi f`` (``f_min`` =
``F_MIN_HZ`` = 0 in the paper; ``CpgConfig.frequency_min_hz`` raises it, and ``stand_on_zero_command`` lowers it
back to 0 under a zero velocity command; ``f_max`` = ``F_MAX_HZ`` = 5 Hz in the paper, per robot
``EnvConfig.frequency_max_hz``). Arrays are
world-major, legs ordered FL, FR, HL, HR.

Optionally (not in the paper: for smooth CPG commands) the frequency and the amplitude command each pass a first-order
low-pass filter once per control step before the oscillators see them (``constants.low_pass_gain``,
:func:`low_pass_command`; ``EnvConfig.cpg``), and the phases may be coupled towards a gait
(:func:`coupled_oscillator_step`; the paper deliberately has no coupling, so it is off by default).
"""

import warp as wp

from .action_layout import AMPLITUDE_OFFSET, FREQUENCY_OFFSET, PAPER_ACTION_LAYOUT, action_dim
from .commands import is_zero_command
from .constants import CONVERGENCE_A, F_MIN_HZ, LEG_COUNT, MU_MAX, MU_MIN, TWO_PI

wp.set_module_options({"enable_backward": False})

ACTION_DIM = action_dim(PAPER_ACTION_LAYOUT)
"""The paper's action size per world: 4 amplitudes then 4 frequencies (``action_layout.PAPER_ACTION_LAYOUT``)."""


@wp.struct
class CpgState:
    """The oscillators' state and commands per (world, leg), shape (world_count, 4) each: what a reset writes and the
    observation reads (``manyquad.control.controller.CpgController.state`` holds the controller's arrays)."""

    r: wp.array2d[float]
    """Amplitude r [-]."""
    dr: wp.array2d[float]
    """Its rate r' [1/s]."""
    theta: wp.array2d[float]
    """Phase theta [rad], in [0, 2 pi)."""
    mu: wp.array2d[float]
    """The amplitude r converges to [-] (the command, or its filter's state)."""
    omega: wp.array2d[float]
    """The phase rate [rad/s] (the command, or its filter's state)."""


@wp.func
def map_unit_interval(x: float, lo: float, hi: float) -> float:
    """Clip ``x`` to [-1, 1] and map it linearly onto [lo, hi]: ``lo + (clip(x) + 1) / 2 (hi - lo)``."""
    u = wp.clamp(x, -1.0, 1.0)
    return lo + 0.5 * (u + 1.0) * (hi - lo)


@wp.func
def critically_damped_step(e0: float, de0: float, k: float, t: float) -> wp.vec2:
    """Exact flow over time ``t`` of ``e'' + 2 k e' + k^2 e = 0`` (double root ``s = -k``).

    ``e(t) = (e0 + (de0 + k e0) t) exp(-k t)``, ``e'(t) = (de0 - k (de0 + k e0) t) exp(-k t)``.
    Returns ``(e(t), e'(t))``.
    """
    c = de0 + k * e0
    decay = wp.exp(-k * t)
    return wp.vec2((e0 + c * t) * decay, (de0 - k * c * t) * decay)


@wp.func
def wrap_two_pi(x: float) -> float:
    """Wrap an angle [rad] into [0, 2 pi), strictly below float32's 2 pi (and so below the real 2 pi).

    ``x - 2 pi floor(x / 2 pi)`` can land one rounding error outside the interval in float32 (just below 0 or
    at 2 pi); both cases are folded back, mapping a value that rounds to 2 pi onto 0 (the same angle).
    """
    y = x - TWO_PI * wp.floor(x / TWO_PI)
    if y < 0.0:
        y = y + TWO_PI
    if y >= TWO_PI or y < 0.0:
        y = 0.0
    return y


@wp.kernel
def action_to_cpg_command(
    # Data in:
    action_in: wp.array2d[float],
    velocity_command_in: wp.array2d[float],
    f_max_hz_in: wp.array[float],
    # In:
    f_min_hz: float,
    stand_on_zero_command: int,
    # Data out:
    mu_out: wp.array2d[float],
    omega_out: wp.array2d[float],
):
    """Map the raw policy action to the oscillators' commands. Launch with ``dim = world_count``.

    ``mu = MU_MIN + (clip(a_leg, -1, 1) + 1) / 2 (MU_MAX - MU_MIN)`` [-],
    ``omega = 2 pi (f_lo + (clip(a_4+leg, -1, 1) + 1) / 2 (f_hi - f_lo))`` [rad/s], with ``f_hi`` the world's
    ceiling (``F_MAX_HZ`` in the paper), ``f_lo = f_min_hz``,
    or ``F_MIN_HZ`` where ``stand_on_zero_command`` is set and the world's velocity command is exactly zero.

    Args:
        action_in: raw policy output, shape (world_count, action size): ``[mu_FL, .., mu_HR, f_FL, .., f_HR, ..]``
            (the blocks at ``AMPLITUDE_OFFSET`` and ``FREQUENCY_OFFSET``; other blocks are not read here).
        velocity_command_in: each world's velocity command (v_x, v_y, yaw rate), shape (world_count, 3); read only
            with ``stand_on_zero_command``.
        f_max_hz_in: each world's highest frequency command [Hz], shape (world_count,), above ``f_min_hz`` (the
            paper's: ``F_MAX_HZ`` everywhere; ``EnvConfig.frequency_max_hz``).
        f_min_hz: the lowest frequency command [Hz], in [F_MIN_HZ, F_MAX_HZ) (the paper's: F_MIN_HZ = 0;
            ``CpgConfig.frequency_min_hz``).
        stand_on_zero_command: 1: lift the floor to F_MIN_HZ under a zero command, so that the legs can stop
            (``CpgConfig.stand_on_zero_command``); 0: ``f_min_hz`` everywhere.
        mu_out: amplitude command mu, shape (world_count, 4) [-].
        omega_out: phase rate command, shape (world_count, 4) [rad/s].
    """
    worldid = wp.tid()
    f_lo = f_min_hz
    f_hi = f_max_hz_in[worldid]
    if stand_on_zero_command != 0:
        if is_zero_command(velocity_command_in, worldid):
            f_lo = F_MIN_HZ
    for legid in range(LEG_COUNT):
        mu_out[worldid, legid] = map_unit_interval(action_in[worldid, AMPLITUDE_OFFSET + legid], MU_MIN, MU_MAX)
        f_hz = map_unit_interval(action_in[worldid, FREQUENCY_OFFSET + legid], f_lo, f_hi)
        omega_out[worldid, legid] = TWO_PI * f_hz


@wp.func
def first_order_low_pass(x: float, u: float, gain: float) -> float:
    """One step of the filter ``tau x' = u - x`` with ``u`` held over the step: ``x + gain (u - x)``,
    ``gain = 1 - exp(-dt / tau)`` (``constants.low_pass_gain``)."""
    return x + gain * (u - x)


@wp.kernel
def low_pass_command(
    # Data in:
    command_in: wp.array2d[float],
    filtered_in: wp.array2d[float],
    # In:
    gain: float,
    # Data out:
    filtered_out: wp.array2d[float],
):
    """Low-pass one per-leg CPG command (the phase rate omega or the amplitude mu), once per control step. Launch
    with ``dim = (world_count, 4)``.

    ``filtered_out = filtered_in + gain (command_in - filtered_in)``, ``gain = 1 - exp(-control_dt / tau)``: the exact
    step of ``tau x' = command - x`` over one control step with the command held (as the policy holds it). The
    result stays between the last value and the command, so inside the command's range ([0, 2 pi F_MAX_HZ] for
    omega, [MU_MIN, MU_MAX] for mu); per step it moves by at most ``gain`` times that range.
    ``filtered_in`` and ``filtered_out`` may be the same array (the filter's state).

    Args:
        command_in: the command from the action (``action_to_cpg_command``), shape (world_count, 4).
        filtered_in: the filtered command of the last control step, shape (world_count, 4).
        gain: ``low_pass_gain(control_dt, tau)`` [-], in (0, 1].
        filtered_out: the filtered command the oscillators run with over this control step, (world_count, 4).
    """
    worldid, legid = wp.tid()
    filtered_out[worldid, legid] = first_order_low_pass(filtered_in[worldid, legid], command_in[worldid, legid], gain)


@wp.func
def amplitude_flow(r: float, dr: float, mu: float, dt: float) -> wp.vec2:
    """Exact flow over ``dt`` of ``r'' = a (a/4 (mu - r) - r')`` with ``mu`` held (:func:`oscillator_step` says
    why): ``(r(dt), r'(dt))``."""
    e = critically_damped_step(r - mu, dr, 0.5 * CONVERGENCE_A, dt)
    return wp.vec2(mu + e[0], e[1])


@wp.kernel
def oscillator_step(
    # Data in:
    mu_in: wp.array2d[float],
    omega_in: wp.array2d[float],
    r_in: wp.array2d[float],
    dr_in: wp.array2d[float],
    theta_in: wp.array2d[float],
    # In:
    dt: float,
    # Data out:
    r_out: wp.array2d[float],
    dr_out: wp.array2d[float],
    theta_out: wp.array2d[float],
):
    """Advance every leg's oscillator by one physics step ``dt``. Launch with ``dim = (world_count, 4)``.

    Amplitude: ``r'' = a (a/4 (mu - r) - r')`` with ``a = CONVERGENCE_A``. With ``e = r - mu`` this is the
    critically damped ``e'' + a e' + (a/2)^2 e = 0`` (double root ``s = -a/2``, ``k = a/2``), whose exact
    solution over the step is used:
    ``e(dt) = (e0 + (de0 + k e0) dt) exp(-k dt)``, ``r'(dt) = (de0 - k (de0 + k e0) dt) exp(-k dt)``.
    mu and omega are held constant over the step (they change at the policy rate), so this update is the
    exact flow of the ODE, not an approximation: it has no step-size stability limit (explicit Euler needs
    ``a dt < 2``-type bounds, here ``k dt = 0.075``), adds no truncation error and does not drift; only
    float32 rounding remains. Phase: ``theta += omega dt``, wrapped into [0, 2 pi).

    ``*_in`` and ``*_out`` may be the same arrays (in-place update: each thread reads and writes only its own
    element). ``dt`` is a plain float: the physics step is constant, so baking it into a captured CUDA graph
    is intended.

    Args:
        mu_in: amplitude command, shape (world_count, 4) [-].
        omega_in: phase rate command, shape (world_count, 4) [rad/s].
        r_in, dr_in, theta_in: oscillator state r [-], r' [1/s], theta [rad], shape (world_count, 4).
        dt: physics step [s].
        r_out, dr_out, theta_out: the state after the step, shape (world_count, 4); theta in [0, 2 pi).
    """
    worldid, legid = wp.tid()
    amplitude = amplitude_flow(r_in[worldid, legid], dr_in[worldid, legid], mu_in[worldid, legid], dt)
    r_out[worldid, legid] = amplitude[0]
    dr_out[worldid, legid] = amplitude[1]
    theta_out[worldid, legid] = wrap_two_pi(theta_in[worldid, legid] + omega_in[worldid, legid] * dt)


@wp.kernel
def coupled_oscillator_step(
    # Data in:
    mu_in: wp.array2d[float],
    omega_in: wp.array2d[float],
    r_in: wp.array2d[float],
    dr_in: wp.array2d[float],
    theta_in: wp.array2d[float],
    # In:
    gait_offset: wp.vec4,
    coupling_weight: float,
    dt: float,
    # Data out:
    r_out: wp.array2d[float],
    dr_out: wp.array2d[float],
    theta_out: wp.array2d[float],
):
    """:func:`oscillator_step` with each leg's phase pulled towards a gait (optional, not in the paper: for smooth
    CPG commands). Launch with ``dim = world_count``: a thread reads all four phases of its world before writing any,
    so the arrays may still alias.

    ``theta_i' = omega_i + w sum_{j != i} sin(theta_j - theta_i - (psi_j - psi_i))``, ``w = coupling_weight``
    [rad/s], ``psi = gait_offset`` [rad]: with ``delta_i = theta_i - psi_i`` this is Kuramoto's
    ``delta_i' = omega_i + w sum_j sin(delta_j - delta_i)``, which for ``w > 0`` draws the legs' phase differences
    to the gait's (a small error decays at rate ``4 w`` when the legs share one frequency). Integrated by explicit
    Euler over ``dt`` (``w dt`` is of order 1e-2: the phase error of the step is far below float32's); the amplitude
    keeps its exact flow.

    Args:
        mu_in, omega_in, r_in, dr_in, theta_in: as :func:`oscillator_step`, shape (world_count, 4).
        gait_offset: the gait's phase of each leg FL, FR, HL, HR [rad] (``numpy_control.GAIT_PHASE_OFFSETS``).
        coupling_weight: w [rad/s], >= 0 (``CpgConfig.phase_coupling``).
        dt: physics step [s].
        r_out, dr_out, theta_out: the state after the step, shape (world_count, 4); theta in [0, 2 pi).
    """
    worldid = wp.tid()
    theta = wp.vec4(theta_in[worldid, 0], theta_in[worldid, 1], theta_in[worldid, 2], theta_in[worldid, 3])
    for legid in range(LEG_COUNT):
        pull = float(0.0)
        for other in range(LEG_COUNT):
            if other != legid:
                pull += wp.sin(theta[other] - theta[legid] - (gait_offset[other] - gait_offset[legid]))
        amplitude = amplitude_flow(r_in[worldid, legid], dr_in[worldid, legid], mu_in[worldid, legid], dt)
        r_out[worldid, legid] = amplitude[0]
        dr_out[worldid, legid] = amplitude[1]
        omega = omega_in[worldid, legid] + coupling_weight * pull
        theta_out[worldid, legid] = wrap_two_pi(theta[legid] + omega * dt)
