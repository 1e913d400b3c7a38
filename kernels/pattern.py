"""Pattern formation of the CPG-RL layer: oscillator state (r, theta) -> foot target in the leg's hip frame.

Per leg (the paper's pattern formation), in the leg's HFE frame (origin at the hip-pitch axis at zero
abduction, axes aligned with the base: x forward, y left, z up):

    s = clip((r - MU_MIN) / (MU_MAX - MU_MIN), 0, 1)          stride fraction (our reading of L_step(r))
    x = x_off_signed - L_step s cos(theta)
    z = -h + L_clrnc sin(theta)   if sin(theta) > 0           (swing)
        -h + L_pntr  sin(theta)   otherwise                   (stance)
    y = y_lateral                                             (nominal lateral foot offset of the leg)

``x_off_signed = +x_off`` for the front legs (0, 1), ``-x_off`` for the hind legs (2, 3).

Steering (not in the paper; ``EnvConfig.steering``, for velocity commands): each leg strides along its own
horizontal direction ``u = (u_x, u_y)``, a vector in the unit disk that the policy sets per leg and control step
(:func:`stride_direction`), and the stride term moves the foot along ``u`` instead of x:

    x = x_off_signed - L_step s u_x cos(theta),    y = y_lateral - L_step s u_y cos(theta),    z as above.

Swing lift that follows the frequency (not in the paper; ``[env.cpg] swing_lift_full_hz``): with
steering the lift and the stance depth may scale with the leg's phase rate, ``L_clrnc, L_pntr x
min(1, omega / omega_full)``, so that a leg the policy stops (omega -> 0, allowed under a zero command with
``stand_on_zero_command``) puts its foot down at -h wherever its phase stopped, instead of holding it in the air.
``omega_full`` = 0: off (a factor of exactly 1, the earlier steered targets bit for bit).

``u = (1, 0)`` is the paper's pattern; ``u = (-1, 0)`` walks backward, ``(0, +-1)`` sideways; front and hind legs
striding sideways in opposite directions turn the body in place; ``u = 0`` steps in place at any amplitude.
Why a Cartesian vector and not an angle ``phi`` (``u = (cos phi, sin phi)``): the phase runs one way only
(f >= 0), so covering every direction with an angle takes ``phi`` in [-pi, pi], and the two ends are the same
direction (backward): a command that turns from backward-left to backward-right would need the action to jump
across its whole range, which the action-rate term punishes and a hardware user cannot use. The vector map is
continuous everywhere, linear in the action (uniform gradients), and its magnitude lets a leg shorten its stride
in one direction without touching the amplitude oscillator.
"""

import warp as wp

from .action_layout import STRIDE_X_OFFSET, STRIDE_Y_OFFSET
from .constants import MU_MAX, MU_MIN

wp.set_module_options({"enable_backward": False})


@wp.func
def stride_fraction(r: float) -> float:
    """``s = clip((r - MU_MIN) / (MU_MAX - MU_MIN), 0, 1)`` [-]."""
    return wp.clamp((r - MU_MIN) / (MU_MAX - MU_MIN), 0.0, 1.0)


@wp.func
def leg_x_offset_sign(legid: int) -> float:
    """+1 for the front legs (FL = 0, FR = 1), -1 for the hind legs (HL = 2, HR = 3)."""
    if legid < 2:
        return 1.0
    return -1.0


@wp.func
def foot_height(theta: float, h: float, clearance: float, penetration: float) -> float:
    """``z = -h + L_clrnc sin(theta)`` if ``sin(theta) > 0`` (swing), else ``-h + L_pntr sin(theta)`` [m]."""
    s = wp.sin(theta)
    if s > 0.0:
        return -h + clearance * s
    return -h + penetration * s


@wp.func
def swing_lift(omega: float, full_rate: float) -> float:
    """The factor on the lift and the stance depth, ``clip(omega / full_rate, 0, 1)`` [-]; ``full_rate`` [rad/s]
    <= 0: off, exactly 1."""
    if full_rate <= 0.0:
        return 1.0
    return wp.clamp(omega / full_rate, 0.0, 1.0)


@wp.func
def foot_target_hip_steered(
    r: float,
    theta: float,
    h: float,
    step_length: float,
    clearance: float,
    penetration: float,
    x_off_signed: float,
    y_lateral: float,
    direction: wp.vec2,
    lift: float,
) -> wp.vec3:
    """Foot target in the leg's HFE frame [m] with the stride along ``direction`` (unit disk, base axes):
    ``(x_off_signed - L_step s u_x cos(theta), y_lateral - L_step s u_y cos(theta), foot_height(theta))``, the
    height's lift and depth times ``lift`` [-] (:func:`swing_lift`; 1: the paper's height)."""
    stride = step_length * stride_fraction(r) * wp.cos(theta)
    return wp.vec3(
        x_off_signed - stride * direction[0],
        y_lateral - stride * direction[1],
        foot_height(theta, h, clearance * lift, penetration * lift),
    )


@wp.func
def foot_target_hip(
    r: float,
    theta: float,
    h: float,
    step_length: float,
    clearance: float,
    penetration: float,
    x_off_signed: float,
    y_lateral: float,
) -> wp.vec3:
    """Foot target in the leg's HFE frame [m] from the oscillator state (r [-], theta [rad]) and the gait params.

    ``(x_off_signed - L_step s(r) cos(theta), y_lateral, foot_height(theta))``; lengths in [m]: the paper's form,
    :func:`foot_target_hip_steered` with every stride forward and no lift factor (the same floats: ``stride * 1``,
    ``y - stride * 0`` and ``clearance * 1`` are exact).
    """
    return foot_target_hip_steered(
        r, theta, h, step_length, clearance, penetration, x_off_signed, y_lateral, wp.vec2(1.0, 0.0), 1.0
    )


@wp.struct
class PatternModel:
    """Pattern formation's parameters per world (a robot's Table I values; ``CpgController.pattern``)."""

    height: wp.array[float]
    """h, the nominal height of the HFE axis above the foot centre, shape (world_count,) [m]."""
    step_length: wp.array[float]
    """L_step, shape (world_count,) [m]."""
    clearance: wp.array[float]
    """L_clrnc, swing foot lift, shape (world_count,) [m]."""
    penetration: wp.array[float]
    """L_pntr, stance foot depth below -h, shape (world_count,) [m]."""
    x_offset: wp.array[float]
    """Unsigned x_off, applied as +x_off on the front legs and -x_off on the hind legs, shape (world_count,) [m]."""
    y_lateral: wp.array2d[float]
    """The leg's nominal lateral foot offset in its HFE frame (+ left legs, - right legs), shape (world_count, 4)
    [m]."""


@wp.kernel
def foot_target(
    # Model:
    pattern: PatternModel,
    # Data in:
    r_in: wp.array2d[float],
    theta_in: wp.array2d[float],
    # Data out:
    foot_pos_h_out: wp.array2d[wp.vec3],
):
    """Foot targets of every leg in its HFE frame (``foot_target_hip``). Launch with ``dim = (world_count, 4)``.

    Args:
        pattern: each world's h, L_step, L_clrnc, L_pntr, x_off and lateral offsets (:class:`PatternModel`).
        r_in: oscillator amplitude r, shape (world_count, 4) [-].
        theta_in: oscillator phase theta, shape (world_count, 4) [rad].
        foot_pos_h_out: foot target relative to the HFE joint at zero abduction, base-aligned axes,
            shape (world_count, 4) [m].
    """
    worldid, legid = wp.tid()
    foot_pos_h_out[worldid, legid] = foot_target_hip(
        r_in[worldid, legid],
        theta_in[worldid, legid],
        pattern.height[worldid],
        pattern.step_length[worldid],
        pattern.clearance[worldid],
        pattern.penetration[worldid],
        leg_x_offset_sign(legid) * pattern.x_offset[worldid],
        pattern.y_lateral[worldid, legid],
    )


@wp.func
def stride_direction(a_x: float, a_y: float) -> wp.vec2:
    """A leg's stride direction ``u`` from its two raw action entries: each clipped to [-1, 1], then the vector
    scaled into the unit disk, ``u = d / max(1, |d|)`` (so the stride never exceeds L_step in any direction)."""
    d = wp.vec2(wp.clamp(a_x, -1.0, 1.0), wp.clamp(a_y, -1.0, 1.0))
    return d / wp.max(1.0, wp.length(d))


@wp.kernel
def action_to_stride_direction(
    # Data in:
    action_in: wp.array2d[float],
    # Data out:
    direction_out: wp.array2d[wp.vec2],
):
    """Each leg's stride direction (:func:`stride_direction`) from the steering blocks of the raw action
    (``action_layout.STEERING_ACTION_LAYOUT``: ``stride_x`` then ``stride_y``). Launch with ``dim = (world_count,
    4)``; ``direction_out`` (world_count, 4) [-], in the base's horizontal axes (x forward, y left)."""
    worldid, legid = wp.tid()
    direction_out[worldid, legid] = stride_direction(
        action_in[worldid, STRIDE_X_OFFSET + legid], action_in[worldid, STRIDE_Y_OFFSET + legid]
    )


@wp.kernel
def foot_target_steered(
    # Model:
    pattern: PatternModel,
    # Data in:
    r_in: wp.array2d[float],
    theta_in: wp.array2d[float],
    direction_in: wp.array2d[wp.vec2],
    omega_in: wp.array2d[float],
    swing_lift_full_rate: float,
    # Data out:
    foot_pos_h_out: wp.array2d[wp.vec3],
):
    """:func:`foot_target` with each leg's stride along ``direction_in`` (world_count, 4) [-]
    (``foot_target_hip_steered``), and its lift and depth times :func:`swing_lift` of the leg's phase rate
    ``omega_in`` (world_count, 4) [rad/s] against ``swing_lift_full_rate`` [rad/s] (0: off). Launch with
    ``dim = (world_count, 4)``; the other arguments as :func:`foot_target`'s."""
    worldid, legid = wp.tid()
    foot_pos_h_out[worldid, legid] = foot_target_hip_steered(
        r_in[worldid, legid],
        theta_in[worldid, legid],
        pattern.height[worldid],
        pattern.step_length[worldid],
        pattern.clearance[worldid],
        pattern.penetration[worldid],
        leg_x_offset_sign(legid) * pattern.x_offset[worldid],
        pattern.y_lateral[worldid, legid],
        direction_in[worldid, legid],
        swing_lift(omega_in[worldid, legid], swing_lift_full_rate),
    )
