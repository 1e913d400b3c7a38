"""Pattern formation of the CPG-RL layer: oscillator state (r, theta) -> foot target in the leg's hip frame.

Per leg (DESIGN.md, "Pattern formation"), in the leg's HFE frame (origin at the hip-pitch axis at zero
abduction, axes aligned with the base: x forward, y left, z up):

    s = clip((r - MU_MIN) / (MU_MAX - MU_MIN), 0, 1)          stride fraction (our reading of L_step(r))
    x = x_off_signed - L_step s cos(theta)
    z = -h + L_clrnc sin(theta)   if sin(theta) > 0           (swing)
        -h + L_pntr  sin(theta)   otherwise                   (stance)
    y = y_lateral                                             (nominal lateral foot offset of the leg)

``x_off_signed = +x_off`` for the front legs (0, 1), ``-x_off`` for the hind legs (2, 3).
"""

import warp as wp

from .cpg import MU_MAX, MU_MIN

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

    ``(x_off_signed - L_step s(r) cos(theta), y_lateral, foot_height(theta))``; lengths in [m].
    """
    x = x_off_signed - step_length * stride_fraction(r) * wp.cos(theta)
    return wp.vec3(x, y_lateral, foot_height(theta, h, clearance, penetration))


@wp.kernel
def foot_target(
    # Model:
    height: wp.array[float],
    step_length: wp.array[float],
    clearance: wp.array[float],
    penetration: wp.array[float],
    x_offset: wp.array[float],
    y_lateral: wp.array2d[float],
    # Data in:
    r_in: wp.array2d[float],
    theta_in: wp.array2d[float],
    # Data out:
    foot_pos_h_out: wp.array2d[wp.vec3],
):
    """Foot targets of every leg in its HFE frame (``foot_target_hip``). Launch with ``dim = (world_count, 4)``.

    Args:
        height: h, the nominal height of the HFE axis above the foot centre, shape (world_count,) [m].
        step_length: L_step, shape (world_count,) [m].
        clearance: L_clrnc, swing foot lift, shape (world_count,) [m].
        penetration: L_pntr, stance foot depth below -h, shape (world_count,) [m].
        x_offset: unsigned x_off; applied as +x_off on the front legs and -x_off on the hind legs,
            shape (world_count,) [m].
        y_lateral: the leg's nominal lateral foot offset in its HFE frame (+ left legs, - right legs),
            shape (world_count, 4) [m].
        r_in: oscillator amplitude r, shape (world_count, 4) [-].
        theta_in: oscillator phase theta, shape (world_count, 4) [rad].
        foot_pos_h_out: foot target relative to the HFE joint at zero abduction, base-aligned axes,
            shape (world_count, 4) [m].
    """
    worldid, legid = wp.tid()
    foot_pos_h_out[worldid, legid] = foot_target_hip(
        r_in[worldid, legid],
        theta_in[worldid, legid],
        height[worldid],
        step_length[worldid],
        clearance[worldid],
        penetration[worldid],
        leg_x_offset_sign(legid) * x_offset[worldid],
        y_lateral[worldid, legid],
    )
