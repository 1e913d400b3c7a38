"""Leg kinematics: forward kinematics (measured joints -> feet in the base frame) and analytic, clamped IK.

Geometry per (world, leg), float32 ``wp.vec3`` arrays of shape (world_count, 4), already mirrored for the
leg, in the base frame at zero joint angles (every leg hangs straight down at zero, ``RobotSpec.leg_geometry``):
``hip_pos`` (base -> HAA), ``abd_offset`` (HAA -> HFE), ``thigh`` (HFE -> KFE), ``calf`` (KFE -> foot centre
for 2-segment legs, KFE -> ankle for 3-segment legs), ``foot`` (ankle -> foot centre; zero for 2-segment
legs). Abduction turns about +x, hip pitch, knee and ankle about +y; ``Ry(q) (0, 0, -1) = (-sin q, 0, -cos q)``:

    foot_b = hip_pos + Rx(q_abd) (abd_offset + Ry(q_hip) (thigh + Ry(q_knee) (calf + Ry(q_ankle) foot)))

Joint arrays are leg-major, ``[abd, hip, knee(, ankle)]`` for FL, FR, HL, HR: ``joints_per_leg = J / 4`` with
J = 12 or 16 the width of the joint-indexed arrays. A leg without an ankle joint (``joints_per_leg = 3``)
uses ``q_ankle = 0``.
"""

import warp as wp

from .constants import FOLD_MARGIN, LATERAL_MARGIN, PI, REACH_MARGIN, TINY

wp.set_module_options({"enable_backward": False})


@wp.func
def rot_x(q: float, v: wp.vec3) -> wp.vec3:
    """Rotate ``v`` about +x by ``q`` [rad]."""
    c = wp.cos(q)
    s = wp.sin(q)
    return wp.vec3(v[0], c * v[1] - s * v[2], s * v[1] + c * v[2])


@wp.func
def rot_y(q: float, v: wp.vec3) -> wp.vec3:
    """Rotate ``v`` about +y by ``q`` [rad]: ``(0, 0, -1) -> (-sin q, 0, -cos q)``."""
    c = wp.cos(q)
    s = wp.sin(q)
    return wp.vec3(c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])


@wp.func
def wrap_pi(x: float) -> float:
    """Wrap an angle [rad] into [-pi, pi)."""
    return x - 2.0 * PI * wp.floor((x + PI) / (2.0 * PI))


@wp.func
def clamp_angle(q: float, lower: float, upper: float) -> float:
    """Clamp an angle [rad] to the joint range [lower, upper], modulo 2 pi.

    The representative of ``q`` nearest the range's centre is taken first, so that a solution inside the range
    is found whatever its 2 pi offset (A1's hip range reaches 4.19 rad), and one outside it goes to the
    nearer limit around the circle.
    """
    mid = 0.5 * (lower + upper)
    return wp.clamp(mid + wrap_pi(q - mid), lower, upper)


@wp.func
def leg_fk(
    hip_pos: wp.vec3,
    abd_offset: wp.vec3,
    thigh: wp.vec3,
    calf: wp.vec3,
    foot: wp.vec3,
    q_abd: float,
    q_hip: float,
    q_knee: float,
    q_ankle: float,
) -> wp.vec3:
    """Foot centre in the base frame [m]: ``hip_pos + Rx(qa) (abd + Ry(qh) (thigh + Ry(qk) (calf + Ry(qan) foot)))``."""
    shank = calf + rot_y(q_ankle, foot)
    return hip_pos + rot_x(q_abd, abd_offset + rot_y(q_hip, thigh + rot_y(q_knee, shank)))


@wp.func
def sagittal_angle(x: float, z: float) -> float:
    """``ang(v) = atan2(-x, -z)``: the angle with ``Ry(ang) (0, 0, -|v|) = v`` for ``v = (x, ., z)`` [rad]."""
    return wp.atan2(-x, -z)


@wp.func
def abduction_ik(py: float, pz: float, d: float) -> wp.vec2:
    """Abduction angle for a foot at ``(py, pz)`` from the HAA axis with total lateral offset ``d`` [m].

    Pitch joints keep y, so in the abduction-rotated frame the foot is at ``(., d, w)`` and
    ``Rx(qa) (d, w) = (py, pz)``: ``w = -sqrt(py^2 + pz^2 - d^2)`` (foot below the hip),
    ``qa = atan2(pz, py) - atan2(w, d)``. A target inside the cylinder ``py^2 + pz^2 < d^2`` is first moved
    radially (in the y-z plane) onto radius ``|d| + LATERAL_MARGIN``; a target on the axis moves straight down.
    Returns ``(qa [rad] in [-pi, pi), w [m])``.
    """
    abs_d = wp.abs(d)
    rho_min = abs_d + LATERAL_MARGIN
    rho = wp.sqrt(py * py + pz * pz)
    y = py
    z = pz
    # w^2 = rho^2 - d^2 = (rho - |d|) (rho + |d|): on the clamped cylinder rho - |d| is LATERAL_MARGIN exactly
    # (in float32 the difference of the rounded squares would lose most of w, and w sets qa).
    w2 = (rho - abs_d) * (rho + abs_d)
    if rho < rho_min:
        if rho > TINY:
            y = py * (rho_min / rho)
            z = pz * (rho_min / rho)
        else:
            y = 0.0
            z = -rho_min
        w2 = LATERAL_MARGIN * (2.0 * abs_d + LATERAL_MARGIN)
    w = -wp.sqrt(wp.max(w2, 0.0))
    return wp.vec2(wrap_pi(wp.atan2(z, y) - wp.atan2(w, d)), w)


@wp.func
def clamp_reach(sx: float, sz: float, r_min: float, r_max: float) -> wp.vec2:
    """Scale the sagittal vector ``(sx, sz)`` [m] radially so that its norm lies in [r_min, r_max].

    The nearest point of the annulus along the same direction; a vector shorter than ``REACH_MARGIN`` has no
    reliable direction in float32 and is replaced by one straight down.
    """
    dist = wp.sqrt(sx * sx + sz * sz)
    if dist < REACH_MARGIN:
        return wp.vec2(0.0, -r_min)
    scale = wp.clamp(dist, r_min, r_max) / dist
    return wp.vec2(sx * scale, sz * scale)


@wp.func
def two_link_ik(sx: float, sz: float, t: wp.vec3, c: wp.vec3, knee_sign: float) -> wp.vec2:
    """Planar (x-z) two-link IK: ``Ry(qh) (t + Ry(qk) c) = (sx, ., sz)`` [m]; returns ``(qh, qk)`` [rad],
    ``qh`` in [-pi, pi), ``qk`` unwrapped (in [-pi, pi] shifted by ``alpha_t - alpha_c``, on its branch).

    Each link is ``Ry(alpha) (0, 0, -L)`` with ``alpha = atan2(-vx, -vz)``, ``L = |(vx, vz)|``. The effective
    knee angle ``phi = qk + alpha_c - alpha_t`` (the angle between the thigh's and the calf's sagittal lines)
    obeys ``|s|^2 = Lt^2 + Lc^2 + 2 Lt Lc cos(phi)``; the branch is ``sign(phi) = knee_sign`` (-1: knee apex
    backward, +1: forward), so ``qk = phi - alpha_c + alpha_t``. With ``v = (0, -Lt) + Ry(phi) (0, -Lc)``,
    ``qh = ang(s) - ang(v) - alpha_t``. The target is first clamped radially to
    ``[|Lt - Lc| + FOLD_MARGIN (Lt + Lc), Lt + Lc - REACH_MARGIN]`` and ``cos(phi)`` to [-1, 1]: never NaN.
    """
    lt = wp.sqrt(t[0] * t[0] + t[2] * t[2])
    lc = wp.sqrt(c[0] * c[0] + c[2] * c[2])
    alpha_t = sagittal_angle(t[0], t[2])
    alpha_c = sagittal_angle(c[0], c[2])
    r_min = wp.abs(lt - lc) + FOLD_MARGIN * (lt + lc)
    r_max = wp.max(lt + lc - REACH_MARGIN, r_min)
    s = clamp_reach(sx, sz, r_min, r_max)
    dist2 = s[0] * s[0] + s[1] * s[1]
    cos_phi = wp.clamp((dist2 - lt * lt - lc * lc) / wp.max(2.0 * lt * lc, TINY), -1.0, 1.0)
    phi = wp.acos(cos_phi)
    if knee_sign < 0.0:
        phi = -phi
    vx = -lc * wp.sin(phi)
    vz = -lt - lc * wp.cos(phi)
    q_hip = wrap_pi(sagittal_angle(s[0], s[1]) - sagittal_angle(vx, vz) - alpha_t)
    return wp.vec2(q_hip, phi - alpha_c + alpha_t)


@wp.struct
class LegModel:
    """Each world's leg geometry and joint limits (module docstring; ``CpgController.legs``)."""

    hip_pos: wp.array2d[wp.vec3]
    """Base -> HAA, shape (world_count, 4) [m]."""
    abd_offset: wp.array2d[wp.vec3]
    """HAA -> HFE, shape (world_count, 4) [m]."""
    thigh: wp.array2d[wp.vec3]
    """HFE -> KFE, shape (world_count, 4) [m]."""
    calf: wp.array2d[wp.vec3]
    """KFE -> foot centre (2 segments) or ankle (3 segments), shape (world_count, 4) [m]."""
    foot: wp.array2d[wp.vec3]
    """Ankle -> foot centre (zero for 2 segments), shape (world_count, 4) [m]."""
    segments: wp.array2d[int]
    """2 or 3 leg segments, shape (world_count, 4)."""
    knee_sign: wp.array2d[float]
    """The IK's branch, -1 (knee apex backward) or +1 (forward), shape (world_count, 4) (``two_link_ik``)."""
    joint_lower: wp.array2d[float]
    joint_upper: wp.array2d[float]
    """Joint limits, shape (world_count, J) [rad], leg-major."""


@wp.kernel
def foot_position_base(
    # Model:
    q_index: wp.array2d[int],
    legs: LegModel,
    # Data in:
    joint_q_in: wp.array2d[float],
    # Data out:
    foot_pos_b_out: wp.array2d[wp.vec3],
):
    """Forward kinematics of the measured joints (``leg_fk``). Launch with ``dim = (world_count, 4)``.

    Args:
        q_index: column of each of our joints in ``joint_q_in``, shape (world_count, J), J = 12 or 16,
            leg-major ``[abd, hip, knee(, ankle)]``; ``joints_per_leg = J / 4``.
        legs: each world's leg geometry at zero angles, base frame (:class:`LegModel`; its ``hip_pos``,
            ``abd_offset``, ``thigh``, ``calf``, ``foot`` are read).
        joint_q_in: joint coordinates, shape (world_count, coord_stride) [rad] (Newton's ``state.joint_q``
            reshaped per world: 7 free-joint coordinates, then the revolute ones; or any layout ``q_index``
            describes).
        foot_pos_b_out: foot centres in the base frame, shape (world_count, 4) [m].
    """
    worldid, legid = wp.tid()
    joints_per_leg = q_index.shape[1] // 4
    j0 = legid * joints_per_leg
    q_abd = joint_q_in[worldid, q_index[worldid, j0]]
    q_hip = joint_q_in[worldid, q_index[worldid, j0 + 1]]
    q_knee = joint_q_in[worldid, q_index[worldid, j0 + 2]]
    q_ankle = wp.float32(0.0)
    if joints_per_leg == 4:
        q_ankle = joint_q_in[worldid, q_index[worldid, j0 + 3]]
    foot_pos_b_out[worldid, legid] = leg_fk(
        legs.hip_pos[worldid, legid],
        legs.abd_offset[worldid, legid],
        legs.thigh[worldid, legid],
        legs.calf[worldid, legid],
        legs.foot[worldid, legid],
        q_abd,
        q_hip,
        q_knee,
        q_ankle,
    )


@wp.kernel
def leg_ik(
    # Model:
    legs: LegModel,
    # Data in:
    foot_pos_h_in: wp.array2d[wp.vec3],
    # Data out:
    q_des_out: wp.array2d[float],
):
    """Analytic leg IK, clamped to the workspace and the joint limits. Launch with ``dim = (world_count, 4)``.

    Target relative to HAA: ``p = abd_offset + foot_pos_h``. Lateral (``abduction_ik``): with the total lateral
    offset ``d = abd.y + thigh.y + calf.y + foot.y``, ``w = -sqrt(p.y^2 + p.z^2 - d^2)``,
    ``qa = atan2(p.z, p.y) - atan2(w, d)``. Sagittal target (HFE -> foot in the abduction-rotated frame):
    ``(sx, sz) = (p.x - abd.x, w - abd.z)``, solved by ``two_link_ik`` with links
    ``t = thigh + foot, c = calf`` for 3-segment legs (pantograph rule ``ankle = -knee``:
    ``Ry(qk) (calf + Ry(-qk) foot) = Ry(qk) calf + foot``) and ``t = thigh, c = calf + foot`` for 2-segment legs
    (``foot`` is zero there; an ankle column, if any, gets 0). Unreachable targets: a target inside the lateral
    cylinder moves radially onto it (y-z plane about the HAA axis, radius ``|d| + LATERAL_MARGIN``); a sagittal
    distance outside the reach annulus ``[|Lt - Lc| + FOLD_MARGIN (Lt + Lc), Lt + Lc - REACH_MARGIN]`` is scaled
    radially about the HFE joint in the abduction-rotated frame, giving the nearest point of the reach boundary
    along the same direction. Then every angle is clamped to [joint_lower, joint_upper]
    modulo 2 pi (``clamp_angle``; the ankle after ``ankle = -clamped knee``). Never NaN for finite inputs.

    Args:
        legs: each world's leg geometry at zero angles (base frame), segments, knee branches and joint limits
            (:class:`LegModel`). The branch ``knee_sign`` is exactly the sign of the effective knee angle ``phi``
            (see ``two_link_ik``), which is the knee angle's sign when thigh and calf have no x offsets.
        foot_pos_h_in: foot target relative to the HFE joint at zero abduction, base-aligned axes, shape
            (world_count, 4) [m] (output of ``pattern.foot_target``).
        q_des_out: joint targets, shape (world_count, J) [rad], leg-major ``[abd, hip, knee(, ankle)]``,
            ``joints_per_leg = J / 4``.
    """
    worldid, legid = wp.tid()
    a = legs.abd_offset[worldid, legid]
    t = legs.thigh[worldid, legid]
    c = legs.calf[worldid, legid]
    f = legs.foot[worldid, legid]
    three_segments = legs.segments[worldid, legid] == 3
    if three_segments:
        t = t + f
    else:
        c = c + f
    p = a + foot_pos_h_in[worldid, legid]
    d = a[1] + legs.thigh[worldid, legid][1] + legs.calf[worldid, legid][1] + f[1]
    lateral = abduction_ik(p[1], p[2], d)
    sagittal = two_link_ik(p[0] - a[0], lateral[1] - a[2], t, c, legs.knee_sign[worldid, legid])

    joints_per_leg = q_des_out.shape[1] // 4
    j0 = legid * joints_per_leg
    q_knee = clamp_angle(sagittal[1], legs.joint_lower[worldid, j0 + 2], legs.joint_upper[worldid, j0 + 2])
    q_des_out[worldid, j0] = clamp_angle(lateral[0], legs.joint_lower[worldid, j0], legs.joint_upper[worldid, j0])
    q_des_out[worldid, j0 + 1] = clamp_angle(
        sagittal[0], legs.joint_lower[worldid, j0 + 1], legs.joint_upper[worldid, j0 + 1]
    )
    q_des_out[worldid, j0 + 2] = q_knee
    if joints_per_leg == 4:
        q_ankle = wp.float32(0.0)
        if three_segments:
            q_ankle = -q_knee
        q_des_out[worldid, j0 + 3] = clamp_angle(
            q_ankle, legs.joint_lower[worldid, j0 + 3], legs.joint_upper[worldid, j0 + 3]
        )
