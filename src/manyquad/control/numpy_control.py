"""The CPG-RL control layer in numpy, for deployment and the robot checks: a line-by-line twin of the kernels
``kernels/cpg.py``, ``pattern.py`` and ``leg_kinematics.py`` (read their docstrings for the equations; each function
here names its kernel function).

No warp, no torch: a robot's computer needs only numpy. Arrays hold one robot; the leading axis of a per-leg
array is the leg (FL, FR, HL, HR). Every function computes in the dtype of its inputs: float32 reproduces the
Warp kernels to rounding (same operations, same order, float32 constants), float64 gives the exact maths.
Transcendental functions are evaluated in float64 and rounded to the input dtype. Measured against Warp's CPU
kernels (which call the C library's float32 functions): numpy's own float32 ``exp``, ``sin``, ``acos``, ``atan2``
differ by 1-3 ulp on 12-39 % of inputs; the float64 value rounded to float32 differs by 1 ulp on 0.1-12 %. (On
CUDA, Warp's functions round differently again; the float32 match is tested on the CPU device.)
The constants are the kernels' own (``manyquad.control.constants``).
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np

from manyquad.control.constants import (  # noqa: F401 (the layer's constants, importable with its maths)
    ACTION_DIM,
    ACTION_REST,
    CONVERGENCE_A,
    F_MAX_HZ,
    F_MIN_HZ,
    FOLD_MARGIN,
    GAIT_PHASE_OFFSETS,
    LATERAL_MARGIN,
    LEG_COUNT,
    MU_MAX,
    MU_MIN,
    PI,
    REACH_MARGIN,
    STEERING_ACTION_DIM,
    TINY,
    TWO_PI,
    gait_phase_offsets,
    low_pass_gain,
)

X_OFFSET_SIGN = np.array([1.0, 1.0, -1.0, -1.0])
"""+x_off on the front legs, -x_off on the hind legs (``pattern.leg_x_offset_sign``)."""
PAPER_STRIDE_DIRECTION = np.array([[1.0, 0.0]] * LEG_COUNT)
"""Every leg's stride along +x: the paper's pattern formation (``pattern.foot_target_hip``)."""


def _c(value: float, like: np.ndarray) -> np.floating:
    """A constant in the dtype of ``like`` (as the kernels hold their constants in float32)."""
    return cast(np.floating, np.asarray(like).dtype.type(value))  # ``like`` is a float array


def _rounded(fn):
    """``fn`` evaluated in float64, its result rounded to the dtype of the first argument."""

    def wrapped(x, *args):
        dtype = np.asarray(x).dtype
        return fn(np.asarray(x, dtype=np.float64), *(np.asarray(a, dtype=np.float64) for a in args)).astype(dtype)

    wrapped.__doc__ = f"``numpy.{fn.__name__}`` in float64, rounded to the input's dtype."
    return wrapped


_exp, _sin, _cos, _arccos, _arctan2 = (_rounded(f) for f in (np.exp, np.sin, np.cos, np.arccos, np.arctan2))


# ----------------------------------------------------------------------------------------------
# Rhythm generator (kernels/cpg.py)


def map_unit_interval(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``lo + (clip(x, -1, 1) + 1) / 2 (hi - lo)`` (``cpg.map_unit_interval``)."""
    u = np.clip(x, _c(-1.0, x), _c(1.0, x))
    return _c(lo, x) + _c(0.5, x) * (u + _c(1.0, x)) * (_c(hi, x) - _c(lo, x))


def action_to_cpg_command(
    action: np.ndarray,
    f_min_hz: float = F_MIN_HZ,
    velocity_command: np.ndarray | None = None,
    stand_on_zero_command: bool = False,
    f_max_hz: float = F_MAX_HZ,
) -> tuple[np.ndarray, np.ndarray]:
    """Raw policy action (8,) or (16,) -> (mu (4,) [-], omega (4,) [rad/s]) from its first 8 entries, the frequency
    mapped onto [f_min_hz, f_max_hz], or onto [F_MIN_HZ, f_max_hz] with ``stand_on_zero_command`` where
    ``velocity_command`` (3,) is exactly zero (``cpg.action_to_cpg_command``; ``f_max_hz``: the robot's ceiling,
    ``EnvConfig.frequency_max_hz``, the paper's F_MAX_HZ by default)."""
    if stand_on_zero_command:
        if velocity_command is None:
            raise ValueError("action_to_cpg_command: stand_on_zero_command needs the velocity command")
        if not np.any(velocity_command):
            f_min_hz = F_MIN_HZ
    mu = map_unit_interval(action[:LEG_COUNT], MU_MIN, MU_MAX)
    f_hz = map_unit_interval(action[LEG_COUNT:ACTION_DIM], f_min_hz, f_max_hz)
    return mu, _c(TWO_PI, action) * f_hz


def first_order_low_pass(x: np.ndarray, u: np.ndarray, gain: float) -> np.ndarray:
    """One step of ``tau x' = u - x`` with ``u`` held: ``x + gain (u - x)`` (``cpg.low_pass_command``)."""
    return x + _c(gain, x) * (u - x)


def wrap_two_pi(x: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] into [0, 2 pi) as ``cpg.wrap_two_pi`` does (a value rounding to 2 pi maps to 0)."""
    two_pi = _c(TWO_PI, x)
    y = x - two_pi * np.floor(x / two_pi)
    y = np.where(y < 0.0, y + two_pi, y)
    return np.where((y >= two_pi) | (y < 0.0), _c(0.0, x), y)


def oscillator_step(
    mu: np.ndarray, omega: np.ndarray, r: np.ndarray, dr: np.ndarray, theta: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One physics step of every leg's oscillator, the exact flow of ``r'' = a (a/4 (mu - r) - r')``,
    ``theta' = omega`` (``cpg.oscillator_step``). Returns ``(r [-], r' [1/s], theta [rad] in [0, 2 pi))``."""
    k = _c(0.5, r) * _c(CONVERGENCE_A, r)
    t = _c(dt, r)
    e0 = r - mu
    c = dr + k * e0
    decay = _exp(-k * t)
    e = (e0 + c * t) * decay
    de = (dr - k * c * t) * decay
    return mu + e, de, wrap_two_pi(theta + omega * t)


def phase_coupling_rate(theta: np.ndarray, gait_offsets: np.ndarray, weight: float) -> np.ndarray:
    """Each leg's coupling term [rad/s] (``cpg.coupled_oscillator_step``):
    ``weight sum_{j != i} sin(theta_j - theta_i - (psi_j - psi_i))``, with ``psi = gait_offsets`` [rad]; summed over
    ``j`` in leg order, as the kernel does."""
    psi = np.asarray(gait_offsets).astype(theta.dtype)
    pull = np.zeros_like(theta)
    for i in range(LEG_COUNT):
        for j in range(LEG_COUNT):
            if j != i:
                pull[i] = pull[i] + _sin(theta[j] - theta[i] - (psi[j] - psi[i]))
    return _c(weight, theta) * pull


def coupled_oscillator_step(
    mu: np.ndarray,
    omega: np.ndarray,
    r: np.ndarray,
    dr: np.ndarray,
    theta: np.ndarray,
    dt: float,
    gait_offsets: np.ndarray,
    weight: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`oscillator_step` with the phases pulled towards a gait, ``theta' = omega + phase_coupling_rate``
    (explicit Euler over ``dt``; ``cpg.coupled_oscillator_step``)."""
    return oscillator_step(mu, omega + phase_coupling_rate(theta, gait_offsets, weight), r, dr, theta, dt)


# ----------------------------------------------------------------------------------------------
# Pattern formation (kernels/pattern.py)


def stride_fraction(r: np.ndarray) -> np.ndarray:
    """``s = clip((r - MU_MIN) / (MU_MAX - MU_MIN), 0, 1)`` [-] (``pattern.stride_fraction``)."""
    return np.clip((r - _c(MU_MIN, r)) / (_c(MU_MAX, r) - _c(MU_MIN, r)), _c(0.0, r), _c(1.0, r))


def foot_target_hip(
    r: np.ndarray,
    theta: np.ndarray,
    h: float,
    step_length: float,
    clearance: float,
    penetration: float,
    x_offset: float,
    y_lateral: np.ndarray,
    direction: np.ndarray | None = None,
    lift: np.ndarray | None = None,
) -> np.ndarray:
    """Foot targets (4, 3) [m] in each leg's HFE frame, lengths in [m] (``pattern.foot_target_hip_steered``, the one
    formula): ``(x_off_signed - L_step s u_x cos(theta), y_lateral - L_step s u_y cos(theta), z)`` with each leg's
    stride along ``direction`` (4, 2) (None: every stride along +x, the paper's pattern), and z the paper's with its
    lift and depth times ``lift`` (4,) [-] (:func:`swing_lift`; None: 1)."""
    u = PAPER_STRIDE_DIRECTION.astype(r.dtype) if direction is None else np.asarray(direction, dtype=r.dtype)
    stride = _c(step_length, r) * stride_fraction(r) * _cos(theta)
    x = X_OFFSET_SIGN.astype(r.dtype) * _c(x_offset, r) - stride * u[:, 0]
    y = np.asarray(y_lateral, dtype=r.dtype) - stride * u[:, 1]
    sin_theta = _sin(theta)
    factor = np.ones_like(r) if lift is None else np.asarray(lift, dtype=r.dtype)
    lifted, depth = _c(clearance, r) * factor, _c(penetration, r) * factor
    z = np.where(sin_theta > 0.0, -_c(h, r) + lifted * sin_theta, -_c(h, r) + depth * sin_theta)
    return np.stack([x, y, z], axis=-1)


def stride_direction(action: np.ndarray) -> np.ndarray:
    """Each leg's stride direction (4, 2) [-] from a steering action's entries 8-15 (``pattern.stride_direction``):
    ``d = clip((a_x, a_y), -1, 1)``, ``u = d / max(1, |d|)``."""
    one = _c(1.0, action)
    d = np.clip(
        np.stack([action[ACTION_DIM : ACTION_DIM + LEG_COUNT], action[ACTION_DIM + LEG_COUNT :]], axis=-1), -one, one
    )
    length = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    return d / np.maximum(one, length)[:, None]


def swing_lift(omega: np.ndarray, full_rate: float) -> np.ndarray:
    """The factor (4,) [-] on each leg's lift and stance depth, ``clip(omega / full_rate, 0, 1)``
    (``pattern.swing_lift``); ``full_rate`` [rad/s] <= 0: off, exactly 1."""
    if full_rate <= 0.0:
        return np.ones_like(omega)
    return np.clip(omega / _c(full_rate, omega), _c(0.0, omega), _c(1.0, omega))


# ----------------------------------------------------------------------------------------------
# Leg kinematics (kernels/leg_kinematics.py)


def rot_x(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) about +x by ``q`` (...) [rad]."""
    c, s = _cos(q), _sin(q)
    return np.stack([v[..., 0], c * v[..., 1] - s * v[..., 2], s * v[..., 1] + c * v[..., 2]], axis=-1)


def rot_y(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) about +y by ``q`` (...) [rad]: ``(0, 0, -1) -> (-sin q, 0, -cos q)``."""
    c, s = _cos(q), _sin(q)
    return np.stack([c * v[..., 0] + s * v[..., 2], v[..., 1], -s * v[..., 0] + c * v[..., 2]], axis=-1)


def wrap_pi(x: np.ndarray) -> np.ndarray:
    """Wrap angles [rad] into [-pi, pi) (``leg_kinematics.wrap_pi``)."""
    two_pi = _c(2.0, x) * _c(PI, x)
    return x - two_pi * np.floor((x + _c(PI, x)) / two_pi)


def clamp_angle(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Clamp angles [rad] to [lower, upper] modulo 2 pi, via the representative nearest the range's centre."""
    mid = _c(0.5, q) * (lower + upper)
    return np.clip(mid + wrap_pi(q - mid), lower, upper)


def leg_arrays(geometry: Any, dtype: Any = np.float64) -> dict[str, np.ndarray]:
    """The ``geometry`` dict of :func:`leg_fk` and :func:`leg_ik` from a ``LegGeometry``: the link vectors (4, 3)
    and the knee signs (4,) in ``dtype``, the segment counts (4,) as int32."""
    arrays = {
        key: np.asarray(getattr(geometry, key), dtype=dtype).reshape(LEG_COUNT, 3)
        for key in ("hip_pos", "abd_offset", "thigh", "calf", "foot")
    }
    arrays["segments"] = np.asarray(geometry.segments, dtype=np.int32)
    arrays["knee_sign"] = np.asarray(geometry.knee_sign, dtype=dtype)
    return arrays


def leg_fk(geometry: dict[str, np.ndarray], joint_q: np.ndarray) -> np.ndarray:
    """Foot centres (4, 3) in the base frame [m] from leg-major joint angles (J,) (``foot_position_base``).

    ``geometry``: ``hip_pos, abd_offset, thigh, calf, foot``, each (4, 3) [m]; a leg without ankle uses 0.
    """
    q = joint_q.reshape(LEG_COUNT, -1)
    ankle = q[:, 3] if q.shape[1] == 4 else np.zeros(LEG_COUNT, dtype=q.dtype)
    shank = geometry["calf"] + rot_y(ankle, geometry["foot"])
    inner = geometry["abd_offset"] + rot_y(q[:, 1], geometry["thigh"] + rot_y(q[:, 2], shank))
    return geometry["hip_pos"] + rot_x(q[:, 0], inner)


def sagittal_angle(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``atan2(-x, -z)`` [rad]: the angle with ``Ry(ang) (0, 0, -|v|) = v``."""
    return _arctan2(-x, -z)


def abduction_ik(py: np.ndarray, pz: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Abduction angle [rad] and the foot's depth ``w`` [m] below the hip in the abducted frame
    (``leg_kinematics.abduction_ik``, including its radial clamp onto the lateral cylinder)."""
    abs_d = np.abs(d)
    rho_min = abs_d + _c(LATERAL_MARGIN, py)
    rho = np.sqrt(py * py + pz * pz)
    w2 = (rho - abs_d) * (rho + abs_d)
    inside = rho < rho_min
    degenerate = rho <= _c(TINY, py)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = rho_min / rho
    y = np.where(inside, np.where(degenerate, _c(0.0, py), py * ratio), py)
    z = np.where(inside, np.where(degenerate, -rho_min, pz * ratio), pz)
    margin = _c(LATERAL_MARGIN, py)
    w2 = np.where(inside, margin * (_c(2.0, py) * abs_d + margin), w2)
    w = -np.sqrt(np.maximum(w2, _c(0.0, py)))
    return wrap_pi(_arctan2(z, y) - _arctan2(w, d)), w


def clamp_reach(sx: np.ndarray, sz: np.ndarray, r_min: np.ndarray, r_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale ``(sx, sz)`` [m] radially into the annulus [r_min, r_max]; too short a vector points straight down."""
    dist = np.sqrt(sx * sx + sz * sz)
    short = dist < _c(REACH_MARGIN, sx)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.clip(dist, r_min, r_max) / dist
    return np.where(short, _c(0.0, sx), sx * scale), np.where(short, -r_min, sz * scale)


def two_link_ik(
    sx: np.ndarray, sz: np.ndarray, t: np.ndarray, c: np.ndarray, knee_sign: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Planar two-link IK ``Ry(qh) (t + Ry(qk) c) = (sx, ., sz)``: ``(qh, qk)`` [rad] (``two_link_ik`` kernel func).

    ``t``, ``c``: the two links (4, 3) [m]; ``knee_sign`` (4,) picks the branch.
    """
    lt = np.sqrt(t[:, 0] * t[:, 0] + t[:, 2] * t[:, 2])
    lc = np.sqrt(c[:, 0] * c[:, 0] + c[:, 2] * c[:, 2])
    alpha_t = sagittal_angle(t[:, 0], t[:, 2])
    alpha_c = sagittal_angle(c[:, 0], c[:, 2])
    r_min = np.abs(lt - lc) + _c(FOLD_MARGIN, sx) * (lt + lc)
    r_max = np.maximum(lt + lc - _c(REACH_MARGIN, sx), r_min)
    s0, s1 = clamp_reach(sx, sz, r_min, r_max)
    dist2 = s0 * s0 + s1 * s1
    denominator = np.maximum(_c(2.0, sx) * lt * lc, _c(TINY, sx))
    cos_phi = np.clip((dist2 - lt * lt - lc * lc) / denominator, _c(-1.0, sx), _c(1.0, sx))
    phi = _arccos(cos_phi)
    phi = np.where(knee_sign < 0.0, -phi, phi)
    vx = -lc * _sin(phi)
    vz = -lt - lc * _cos(phi)
    q_hip = wrap_pi(sagittal_angle(s0, s1) - sagittal_angle(vx, vz) - alpha_t)
    return q_hip, phi - alpha_c + alpha_t


def leg_ik(
    geometry: dict[str, np.ndarray],
    foot_pos_h: np.ndarray,
    joint_lower: np.ndarray,
    joint_upper: np.ndarray,
) -> np.ndarray:
    """Joint targets (J,) [rad], leg-major, from foot targets (4, 3) in the HFE frames (``leg_kinematics.leg_ik``).

    ``geometry``: ``abd_offset, thigh, calf, foot`` (4, 3) [m], ``segments`` (4,) int, ``knee_sign`` (4,);
    ``joint_lower``/``joint_upper``: (J,) [rad]. Workspace and joint-limit clamping as in the kernel.
    """
    a, thigh, calf, foot = (geometry[k] for k in ("abd_offset", "thigh", "calf", "foot"))
    three = (geometry["segments"] == 3)[:, None]
    t = np.where(three, thigh + foot, thigh)
    c = np.where(three, calf, calf + foot)
    p = a + foot_pos_h
    d = a[:, 1] + thigh[:, 1] + calf[:, 1] + foot[:, 1]
    q_abd, w = abduction_ik(p[:, 1], p[:, 2], d)
    q_hip, q_knee_raw = two_link_ik(p[:, 0] - a[:, 0], w - a[:, 2], t, c, geometry["knee_sign"])
    per_leg = joint_lower.size // LEG_COUNT
    lower = joint_lower.reshape(LEG_COUNT, per_leg)
    upper = joint_upper.reshape(LEG_COUNT, per_leg)
    q = np.empty((LEG_COUNT, per_leg), dtype=foot_pos_h.dtype)
    q_knee = clamp_angle(q_knee_raw, lower[:, 2], upper[:, 2])
    q[:, 0] = clamp_angle(q_abd, lower[:, 0], upper[:, 0])
    q[:, 1] = clamp_angle(q_hip, lower[:, 1], upper[:, 1])
    q[:, 2] = q_knee
    if per_leg == 4:
        q_ankle = np.where(three[:, 0], -q_knee, _c(0.0, q_knee))
        q[:, 3] = clamp_angle(q_ankle, lower[:, 3], upper[:, 3])
    return q.reshape(-1)


# ----------------------------------------------------------------------------------------------
# Observation pieces (kernels/observation_layout.py, kernels/base_state.py)


def phase_features(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(cos(theta), sin(theta))`` of the oscillator phases [rad], as the observation holds them."""
    return _cos(theta), _sin(theta)


def quat_yaw(q_xyzw: np.ndarray) -> np.floating:
    """Yaw [rad] (ZYX Euler angles) of the unit quaternion ``q`` (x, y, z, w), as ``kernels.base_state.quat_to_rpy``."""
    x, y, z, w = q_xyzw
    one, two = _c(1.0, q_xyzw), _c(2.0, q_xyzw)
    return np.arctan2(two * (w * z + x * y), one - two * (y * y + z * z))


def quat_rotate_inv(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate ``v`` (3,) by the inverse of the unit quaternion ``q`` (x, y, z, w): ``R(q)^T v`` (Warp's formula)."""
    x, y, z, w = q_xyzw
    two = _c(2.0, v)
    c = two * w * w - _c(1.0, v)
    d = two * (x * v[0] + y * v[1] + z * v[2])
    return np.array(
        [
            v[0] * c + x * d - (y * v[2] - z * v[1]) * w * two,
            v[1] * c + y * d - (z * v[0] - x * v[2]) * w * two,
            v[2] * c + z * d - (x * v[1] - y * v[0]) * w * two,
        ],
        dtype=v.dtype,
    )
