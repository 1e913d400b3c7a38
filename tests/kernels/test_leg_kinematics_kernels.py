"""kernels/leg_kinematics.py: FK against a float64 numpy chain, IK round trips through FK on random geometries,
workspace clamping, joint-limit clamping, and every leg of every robot of the spec table."""

import numpy as np
import pytest
import warp as wp

from manyquad.kernels import leg_kinematics as lk
from manyquad.kernels.structs import filled

VEC_KEYS = ("hip_pos", "abd_offset", "thigh", "calf", "foot")
W = 128
POS_TOL = 1e-5  # [m]
ANGLE_TOL = 1e-4  # [rad]


# ---------------------------------------------------------------- float64 numpy references


def _rx(q: np.ndarray) -> np.ndarray:
    c, s, o, i = np.cos(q), np.sin(q), np.zeros_like(q), np.ones_like(q)
    return np.stack([np.stack([i, o, o], -1), np.stack([o, c, -s], -1), np.stack([o, s, c], -1)], -2)


def _ry(q: np.ndarray) -> np.ndarray:
    c, s, o, i = np.cos(q), np.sin(q), np.zeros_like(q), np.ones_like(q)
    return np.stack([np.stack([c, o, s], -1), np.stack([o, i, o], -1), np.stack([-s, o, c], -1)], -2)


def _mv(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("...ij,...j->...i", m, v)


def _fk_ref(geom: dict, q: np.ndarray) -> np.ndarray:
    """foot_b = hip + Rx(qa) (abd + Ry(qh) (thigh + Ry(qk) (calf + Ry(qan) foot))); q (W, 4, 3 or 4)."""
    qan = q[..., 3] if q.shape[-1] == 4 else np.zeros(q.shape[:-1])
    inner = geom["thigh"] + _mv(_ry(q[..., 2]), geom["calf"] + _mv(_ry(qan), geom["foot"]))
    return geom["hip_pos"] + _mv(_rx(q[..., 0]), geom["abd_offset"] + _mv(_ry(q[..., 1]), inner))


def _effective_links(geom: dict) -> tuple[np.ndarray, np.ndarray]:
    """Sagittal two-link vectors: (thigh + foot, calf) with the pantograph rule, (thigh, calf + foot) otherwise."""
    three = (geom["segments"] == 3)[..., None]
    return geom["thigh"] + three * geom["foot"], geom["calf"] + (~three) * geom["foot"]


def _clamped_target_ref(geom: dict, target_h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where FK(IK(target)) must land: the target moved radially out of the lateral cylinder (y-z plane about the
    HAA axis), then its HFE -> foot vector in the abduction-rotated frame scaled into the reach annulus
    [|Lt - Lc| + FOLD_MARGIN (Lt + Lc), Lt + Lc - REACH_MARGIN]. Returns (foot_b, |HFE -> target| in the leg's
    sagittal plane before the clamp, inner reach radius)."""
    a = geom["abd_offset"]
    p = a + target_h
    d = a[..., 1] + geom["thigh"][..., 1] + geom["calf"][..., 1] + geom["foot"][..., 1]
    rho = np.hypot(p[..., 1], p[..., 2])
    rho_min = np.abs(d) + lk.LATERAL_MARGIN
    inside = rho < rho_min
    safe = np.where(rho > 0.0, rho, 1.0)
    y = np.where(inside, np.where(rho > 0.0, p[..., 1] / safe * rho_min, 0.0), p[..., 1])
    z = np.where(inside, np.where(rho > 0.0, p[..., 2] / safe * rho_min, -rho_min), p[..., 2])
    rho = np.maximum(rho, rho_min)
    w = -np.sqrt(np.maximum(rho**2 - d**2, 0.0))
    qa = np.arctan2(z, y) - np.arctan2(w, d)
    t, c = _effective_links(geom)
    lt, lc = np.hypot(t[..., 0], t[..., 2]), np.hypot(c[..., 0], c[..., 2])
    s = np.stack([p[..., 0] - a[..., 0], w - a[..., 2]], -1)
    dist = sagittal_dist = np.linalg.norm(s, axis=-1)
    r_min = np.abs(lt - lc) + lk.FOLD_MARGIN * (lt + lc)
    undefined = dist < lk.REACH_MARGIN  # no direction: straight down, at the inner boundary
    s = np.where(undefined[..., None], [0.0, -1.0], s)
    dist = np.where(undefined, 0.0, dist)
    clamped = np.clip(dist, r_min, lt + lc - lk.REACH_MARGIN)
    s = s * (clamped / np.where(undefined, 1.0, dist))[..., None]
    local = np.stack([a[..., 0] + s[..., 0], d, a[..., 2] + s[..., 1]], -1)
    return geom["hip_pos"] + _mv(_rx(qa), local), sagittal_dist, r_min


# ---------------------------------------------------------------- random geometry and branch-consistent angles


def _random_geometry(g: np.random.Generator, world_count: int, segments: int) -> dict:
    """Robot-sized legs; each world cycles through the abduction-link shapes (lateral, vertical as on HyQ,
    x + y as on ANYmal, general) and randomly carries x/y offsets on thigh and calf; right legs mirror y."""
    n = (world_count, 4)
    scale = g.uniform(0.08, 0.6, world_count)[:, None] * np.ones(n)
    u = lambda lo, hi: g.uniform(lo, hi, n) * scale  # noqa: E731
    shape = np.arange(world_count)[:, None] % 4 * np.ones(n, dtype=int)
    ax = np.where(shape >= 2, u(-0.3, 0.3), 0.0)
    ay = np.where(shape == 1, 0.0, u(0.1, 0.4))
    az = np.where(shape == 1, -u(0.1, 0.4), np.where(shape == 3, u(-0.2, 0.2), 0.0))
    offsets = g.random((world_count, 1)) < 0.75
    thigh = np.stack([offsets * u(-0.15, 0.15), offsets * u(0.0, 0.25), -u(0.8, 1.2)], -1)
    calf = np.stack([offsets * u(-0.35, 0.35), offsets * u(-0.1, 0.1), -u(0.7, 1.3)], -1)
    foot = np.stack([u(-0.1, 0.1), u(-0.05, 0.05), -u(0.3, 0.6)], -1) * (segments == 3)
    hip = np.stack([g.uniform(0.1, 0.5, n), g.uniform(0.03, 0.2, n), np.zeros(n)], -1)
    geom = {"hip_pos": hip, "abd_offset": np.stack([ax, ay, az], -1), "thigh": thigh, "calf": calf, "foot": foot}
    side = np.array([1.0, -1.0, 1.0, -1.0])[None, :, None]
    hind = np.array([1.0, 1.0, -1.0, -1.0])[None, :, None]
    hind_x = np.where(g.random((world_count, 1, 1)) < 0.5, hind, 1.0)
    for key in VEC_KEYS:
        x_sign = hind if key == "hip_pos" else hind_x
        geom[key] = geom[key] * np.concatenate(np.broadcast_arrays(x_sign, side, np.ones_like(side)), -1)
    geom["segments"] = np.full(n, segments, dtype=np.int32)
    geom["knee_sign"] = np.where(g.random(n) < 0.5, -1.0, 1.0)
    return _as_float32(geom)


def _as_float32(geom: dict) -> dict:
    """Round the geometry to what the kernels see, so that the float64 references use the same legs."""
    return {k: (v.astype(np.float32).astype(np.float64) if v.dtype.kind == "f" else v) for k, v in geom.items()}


def _wrap(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2.0 * np.pi) - np.pi


def _sample_branch_q(g: np.random.Generator, geom: dict, jpl: int, ranges=None) -> np.ndarray:
    """Random angles (W, 4, jpl) on each leg's knee branch (|phi| in [0.25, 2.6]), ankle = -knee for 3-segment
    legs, inside the per-joint ``ranges`` (lo, hi) arrays (W, 4, jpl) if given, and with the foot well below
    the HAA axis in the abduction frame (the IK's ``w < 0`` branch). Rejection sampling, leg by leg."""
    t, c = _effective_links(geom)
    alpha = np.arctan2(-t[..., 0], -t[..., 2]) - np.arctan2(-c[..., 0], -c[..., 2])  # alpha_t - alpha_c
    three = geom["segments"] == 3
    lo = np.full((*geom["knee_sign"].shape, jpl), -3.0) if ranges is None else np.maximum(ranges[0], -3.0)
    hi = np.full_like(lo, 3.0) if ranges is None else np.minimum(ranges[1], 3.0)
    ks = geom["knee_sign"]
    knee_lo, knee_hi = np.where(ks < 0, -2.6, 0.25) + alpha, np.where(ks < 0, -0.25, 2.6) + alpha
    knee_lo, knee_hi = np.maximum(knee_lo, lo[..., 2]), np.minimum(knee_hi, hi[..., 2])
    if jpl == 4:
        knee_lo = np.where(three, np.maximum(knee_lo, -hi[..., 3]), knee_lo)
        knee_hi = np.where(three, np.minimum(knee_hi, -lo[..., 3]), knee_hi)
    assert np.all(knee_lo < knee_hi), "a leg's knee limits exclude its own branch"
    q = np.zeros((*ks.shape, jpl))
    todo = np.ones(ks.shape, dtype=bool)
    for _ in range(200):
        m = todo.sum()
        q[todo, 0] = g.uniform(np.maximum(lo[todo, 0], -0.6), np.minimum(hi[todo, 0], 0.6))
        q[todo, 1] = g.uniform(np.maximum(lo[todo, 1], -1.2), np.minimum(hi[todo, 1], 1.2))
        q[todo, 2] = g.uniform(knee_lo[todo], knee_hi[todo], m)
        if jpl == 4:
            q[todo, 3] = np.where(three[todo], -q[todo, 2], 0.0)
        abd_frame = _mv(_rx(-q[..., 0]), _fk_ref(geom, q) - geom["hip_pos"])
        leg_length = np.linalg.norm(t, axis=-1) + np.linalg.norm(c, axis=-1)
        todo = abd_frame[..., 2] > -0.1 * leg_length
        if not todo.any():
            return q
    raise AssertionError("could not sample foot positions below the hip")


# ---------------------------------------------------------------- kernel launches


def _vec3(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.vec3, device=device)


def _f32(x: np.ndarray, device: str) -> wp.array:
    return wp.array(np.ascontiguousarray(x, dtype=np.float32), dtype=wp.float32, device=device)


def _legs(device: str, geom: dict, lower: np.ndarray, upper: np.ndarray) -> lk.LegModel:
    """The kernels' per-world leg geometry and limits (``geom``'s arrays, float32 on ``device``)."""
    return filled(
        lk.LegModel,
        **{key: _vec3(geom[key], device) for key in VEC_KEYS},
        segments=wp.array(geom["segments"].astype(np.int32), dtype=wp.int32, device=device),
        knee_sign=_f32(geom["knee_sign"], device),
        joint_lower=_f32(lower, device),
        joint_upper=_f32(upper, device),
    )


def _run_fk(device: str, geom: dict, joint_q: np.ndarray, q_index: np.ndarray) -> np.ndarray:
    out = wp.zeros((joint_q.shape[0], 4), dtype=wp.vec3, device=device)
    q_idx = wp.array(q_index.astype(np.int32), dtype=wp.int32, device=device)
    no_limits = np.zeros((joint_q.shape[0], q_index.shape[1]))  # the FK reads no limits
    legs = _legs(
        device,
        {"segments": np.full((joint_q.shape[0], 4), 2), "knee_sign": np.ones((joint_q.shape[0], 4)), **geom},
        no_limits,
        no_limits,
    )
    wp.launch(lk.foot_position_base, dim=out.shape, inputs=[q_idx, legs, _f32(joint_q, device)], outputs=[out])
    return out.numpy().astype(np.float64)


def _fk_of(device: str, geom: dict, q_flat: np.ndarray) -> np.ndarray:
    """FK of a (W, J) joint array through the identity index."""
    return _run_fk(device, geom, q_flat, np.tile(np.arange(q_flat.shape[1]), (q_flat.shape[0], 1)))


def _run_ik(device: str, geom: dict, target_h: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    w, j = lower.shape
    out = wp.zeros((w, j), dtype=wp.float32, device=device)
    inputs = [_legs(device, geom, lower, upper), _vec3(target_h, device)]
    wp.launch(lk.leg_ik, dim=(w, 4), inputs=inputs, outputs=[out], device=device)
    return out.numpy().astype(np.float64)


def _target_h(geom: dict, foot_b: np.ndarray) -> np.ndarray:
    """Foot position relative to the HFE joint at zero abduction (the IK's input frame)."""
    return foot_b - geom["hip_pos"] - geom["abd_offset"]


def _flat(q: np.ndarray) -> np.ndarray:
    return q.reshape(q.shape[0], -1)


# ---------------------------------------------------------------- tests


@pytest.mark.parametrize("segments,jpl", [(2, 3), (3, 4)])
def test_fk_matches_numpy_chain_through_newton_layout(device, rng, segments, jpl):
    """Random angles (any ankle), random geometry; q read through q_index from a Newton-like joint_q row."""
    g = rng.gen
    geom = _random_geometry(g, W, segments)
    q = g.uniform(-np.pi, np.pi, (W, 4, jpl)).astype(np.float32).astype(np.float64)
    stride = 7 + 4 * jpl + 3
    joint_q = g.uniform(-10.0, 10.0, (W, stride))  # 7 free-joint coords, then revolute coords, then spare
    q_index = np.stack([7 + g.permutation(stride - 7)[: 4 * jpl] for _ in range(W)])
    joint_q[np.arange(W)[:, None], q_index] = _flat(q)
    got = _run_fk(device, geom, joint_q, q_index)
    np.testing.assert_allclose(got, _fk_ref(geom, q), atol=2e-6, rtol=0.0, err_msg=rng.msg)


@pytest.mark.parametrize("segments,jpl", [(2, 3), (3, 4), (2, 4)])
def test_ik_fk_round_trip_on_random_geometries(device, rng, segments, jpl):
    """Reachable targets from FK of branch-consistent angles inside the limits; IK must find the same angles.

    (2, 4) is a 2-segment leg in a 16-joint world (a padded, locked ankle): the ankle target is 0.
    """
    g = rng.gen
    geom = _random_geometry(g, W, segments)
    assert (geom["knee_sign"] < 0).any() and (geom["knee_sign"] > 0).any()
    q = _sample_branch_q(g, geom, jpl)
    lower, upper = q - g.uniform(0.05, 0.5, q.shape), q + g.uniform(0.05, 0.5, q.shape)
    foot_b = _fk_ref(geom, q)
    q_ik = _run_ik(device, geom, _target_h(geom, foot_b), _flat(lower), _flat(upper))
    assert np.isfinite(q_ik).all(), rng.msg
    err = np.linalg.norm(_fk_of(device, geom, q_ik) - foot_b, axis=-1)
    assert err.max() < POS_TOL, f"|FK(IK(p)) - p| = {err.max():.3g} m at {np.unravel_index(err.argmax(), err.shape)}"
    np.testing.assert_allclose(q_ik, _flat(q), atol=ANGLE_TOL, err_msg=f"IK chose another solution; {rng.msg}")


@pytest.mark.parametrize("segments,jpl", [(2, 3), (3, 4)])
def test_unreachable_targets_land_on_the_nearest_boundary_point(device, rng, segments, jpl):
    """Beyond reach, too close to the hip, inside the lateral cylinder, on the HAA axis, 1 km away: no NaN, and
    FK(IK(p)) is the radially clamped target (numpy reference of the documented clamping)."""
    g = rng.gen
    geom = _random_geometry(g, W, segments)
    q = _sample_branch_q(g, geom, jpl)
    target = _target_h(geom, _fk_ref(geom, q))
    a = geom["abd_offset"]
    d = a[..., 1] + geom["thigh"][..., 1] + geom["calf"][..., 1] + geom["foot"][..., 1]
    kind = np.arange(W) % 4
    # 0: scale the sagittal part about the HFE (beyond reach or too close); the HFE -> foot x-z vector in the
    #    abduction frame is scaled, so scale the target along x and along the abduction-frame z.
    local = _mv(_rx(-q[..., 0]), a + target)  # HAA -> foot in the abduction frame: (ax + sx, d, az + sz)
    factor = np.where(g.random((W, 4)) < 0.7, g.uniform(1.1, 3.0, (W, 4)), g.uniform(0.05, 0.2, (W, 4)))
    local[..., 0] = a[..., 0] + factor * (local[..., 0] - a[..., 0])
    local[..., 2] = a[..., 2] + factor * (local[..., 2] - a[..., 2])
    scaled = _mv(_rx(q[..., 0]), local) - a
    # 1: inside the lateral cylinder (HAA-relative y-z radius below |d|), some exactly on the axis.
    angle, radius = g.uniform(0, 2 * np.pi, (W, 4)), np.abs(d) * g.uniform(0.05, 0.95, (W, 4))
    radius[:, 0] = 0.0
    cylinder = np.stack([target[..., 0], radius * np.cos(angle) - a[..., 1], radius * np.sin(angle) - a[..., 2]], -1)
    # 2: anywhere in a box of 3 leg lengths; 3: far away, or at the HFE joint, or at the HAA joint.
    reach = np.linalg.norm(geom["thigh"], axis=-1) + np.linalg.norm(geom["calf"], axis=-1)
    box = g.uniform(-3.0, 3.0, (W, 4, 3)) * reach[..., None]
    far = np.where(g.random((W, 4, 1)) < 0.5, 1.0e3 * g.normal(size=(W, 4, 3)), 0.0 * target)
    far[::8, 1] = -a[::8, 1]
    target = np.select([kind[:, None, None] == k for k in range(3)], [scaled, cylinder, box], far)
    target = target.astype(np.float32).astype(np.float64)
    rho_target = np.hypot((a + target)[..., 1], (a + target)[..., 2])
    assert (rho_target[kind == 1] <= np.abs(d[kind == 1])).all(), "cylinder cases must start inside it"

    wide = np.full((W, 4 * jpl), 4.0)
    q_ik = _run_ik(device, geom, target, -wide, wide)
    assert np.isfinite(q_ik).all(), f"IK returned NaN/inf; {rng.msg}"
    foot_b = _fk_of(device, geom, q_ik)
    expected, sagittal_dist, r_min = _clamped_target_ref(geom, target)
    # A target (almost) on the HFE's lateral line has no reliable direction in float32: the kernel may pick
    # another point of the inner boundary. Everywhere else the clamped point must match.
    sharp = sagittal_dist > 0.02 * reach
    err = np.where(sharp, np.linalg.norm(foot_b - expected, axis=-1), 0.0)
    assert err.max() < POS_TOL, f"clamped-target error {err.max():.3g} m (kind {kind[err.max(1).argmax()]}); {rng.msg}"
    assert sharp[kind == 0].mean() > 0.9 and sharp[kind == 2].mean() > 0.9, rng.msg
    # Blunt cases: the foot lies in its own leg plane (lateral offset d) at the clamped distance from the HFE.
    local = _mv(_rx(-q_ik.reshape(W, 4, jpl)[..., 0]), foot_b - geom["hip_pos"]) - a
    blunt = ~sharp
    np.testing.assert_allclose(local[..., 1][blunt], (d - a[..., 1])[blunt], atol=POS_TOL, err_msg=rng.msg)
    blunt_dist = np.hypot(local[..., 0], local[..., 2])[blunt]
    np.testing.assert_allclose(blunt_dist, np.maximum(sagittal_dist, r_min)[blunt], atol=POS_TOL, err_msg=rng.msg)


@pytest.mark.parametrize("segments,jpl", [(2, 3), (3, 4)])
def test_joint_limits_clamp_the_solution(device, rng, segments, jpl):
    """Limits above, below or around the exact solution, and shifted by -2 pi, 0 or 2 pi: the IK returns the
    solution's representative in the range, or the nearer limit (ankle: from ankle = -clipped knee)."""
    g = rng.gen
    geom = _random_geometry(g, W, segments)
    q = _sample_branch_q(g, geom, jpl)
    case = g.integers(0, 3, q.shape)  # 0: around q, 1: q below the range, 2: q above the range
    width = g.uniform(0.1, 0.5, q.shape)
    gap = g.uniform(0.05, 0.3, q.shape)
    turns = 2.0 * np.pi * g.integers(-1, 2, q.shape)
    lower = turns + np.select([case == 1, case == 2], [q + gap, q - gap - width], q - width)
    upper = turns + np.select([case == 1, case == 2], [q + gap + width, q - gap], q + width)
    lower, upper = (x.astype(np.float32).astype(np.float64) for x in (lower, upper))
    q_ik = _run_ik(device, geom, _target_h(geom, _fk_ref(geom, q)), _flat(lower), _flat(upper)).reshape(q.shape)

    expected = np.clip(q + turns, lower, upper)
    if jpl == 4:
        ankle = -expected[..., 2] + turns[..., 2] + turns[..., 3]  # the representative nearest the ankle range
        expected[..., 3] = np.clip(ankle, lower[..., 3], upper[..., 3])
    np.testing.assert_allclose(q_ik, expected, atol=ANGLE_TOL, err_msg=rng.msg)
    assert (q_ik >= lower).all() and (q_ik <= upper).all(), rng.msg
    assert (case[..., :3] != 0).sum() > 10 and (turns != 0).sum() > 10


def test_folding_past_the_knee_limit_stops_at_the_fold_side_limit(device, rng):
    """A target at the hip asks for a knee folded to about pi; the knee range of the leg's branch ends at
    |phi| = 2.5: the knee must stop at that (fold-side) limit, also where the x offsets of thigh and calf
    push the required angle past pi (Spot's thigh offset does: a plain wrap into [-pi, pi) would clamp the
    knee to its other, straight-leg limit)."""
    g = rng.gen
    geom = _random_geometry(g, W, 2)
    t, c = _effective_links(geom)
    shift = np.arctan2(-t[..., 0], -t[..., 2]) - np.arctan2(-c[..., 0], -c[..., 2])  # qk = phi + shift
    ks = geom["knee_sign"]
    lower, upper = np.full((W, 4, 3), -4.0), np.full((W, 4, 3), 4.0)
    lower[..., 2] = np.where(ks < 0, -2.5, 0.3) + shift
    upper[..., 2] = np.where(ks < 0, -0.3, 2.5) + shift
    a = geom["abd_offset"]
    d = a[..., 1] + geom["thigh"][..., 1] + geom["calf"][..., 1]
    near_hip = np.stack([np.zeros((W, 4)), d - a[..., 1], np.zeros((W, 4))], -1)
    near_hip += g.normal(size=(W, 4, 3)) * 0.002 * np.linalg.norm(t, axis=-1)[..., None]
    q_ik = _run_ik(device, geom, near_hip, _flat(lower), _flat(upper)).reshape(W, 4, 3)
    fold_limit = np.where(ks < 0, lower[..., 2], upper[..., 2]).astype(np.float32)
    np.testing.assert_allclose(q_ik[..., 2], fold_limit, atol=1e-6, err_msg=rng.msg)
    assert (np.abs(np.pi + ks * shift) > np.pi).sum() > 20, "cases past pi must occur"


# ---------------------------------------------------------------- the robots of the spec table

try:
    from manyquad.robots.spec import load_all_specs

    SPECS = load_all_specs()
    SPEC_SKIP = None
except ImportError as err:  # the robots package is written in parallel with the kernels
    SPECS, SPEC_SKIP = {}, f"manyquad.robots.spec.load_all_specs is not importable: {err}"

ROBOT_WORLDS = 4


def _spec_geometry(spec, world_count: int) -> dict:
    lg = spec.leg_geometry()
    get = (lambda k: lg[k]) if isinstance(lg, dict) else (lambda k: getattr(lg, k))
    geom = {k: np.repeat(np.asarray(get(k), dtype=np.float64)[None], world_count, 0) for k in VEC_KEYS}
    geom["segments"] = np.repeat(np.asarray(get("segments"), dtype=np.int32)[None], world_count, 0)
    geom["knee_sign"] = np.repeat(np.asarray(get("knee_sign"), dtype=np.float64)[None], world_count, 0)
    lower = np.repeat(np.asarray(get("joint_lower"), dtype=np.float64)[None], world_count, 0)
    upper = np.repeat(np.asarray(get("joint_upper"), dtype=np.float64)[None], world_count, 0)
    return _as_float32(geom), lower, upper


@pytest.mark.skipif(SPEC_SKIP is not None, reason=SPEC_SKIP or "")
@pytest.mark.parametrize("name", sorted(SPECS) or ["<none>"])
def test_every_robot_leg_round_trips(device, rng, name):
    """For every leg of the robot: FK equals the spec's own float64 FK; FK(IK(p)) = p within 1e-5 m on random
    branch-consistent poses inside the robot's joint limits (IK returns those angles); and the IK of the nominal
    stance returns the nominal joint angles (the spec's knee branch is the kernel's)."""
    spec = SPECS[name]
    geom, lower, upper = _spec_geometry(spec, ROBOT_WORLDS)
    jpl = lower.shape[-1]
    q = _sample_branch_q(rng.gen, geom, jpl, ranges=(lower, upper))
    q = q.astype(np.float32).astype(np.float64)

    foot_b = _fk_of(device, geom, _flat(q))
    spec_fk = np.array([[spec.foot_position_base(leg, q[w, leg]) for leg in range(4)] for w in range(ROBOT_WORLDS)])
    np.testing.assert_allclose(foot_b, spec_fk, atol=2e-6, err_msg=f"{name}: FK differs from the spec's; {rng.msg}")

    q_ik = _run_ik(device, geom, _target_h(geom, spec_fk), _flat(lower), _flat(upper))
    err = np.linalg.norm(_fk_of(device, geom, q_ik) - spec_fk, axis=-1)
    assert err.max() < POS_TOL, f"{name}: |FK(IK(p)) - p| = {err.max():.3g} m, legs {err.max(0)}; {rng.msg}"
    np.testing.assert_allclose(q_ik, _flat(q), atol=ANGLE_TOL, err_msg=f"{name}: another IK solution; {rng.msg}")

    q_nom = np.stack([spec.nominal_q(leg) for leg in range(4)])[None]
    nominal_b = np.array([[spec.foot_position_base(leg, q_nom[0, leg]) for leg in range(4)]])
    geom1 = {k: v[:1] for k, v in geom.items()}
    q_nom_ik = _run_ik(device, geom1, _target_h(geom1, nominal_b), _flat(lower[:1]), _flat(upper[:1]))
    np.testing.assert_allclose(q_nom_ik, _flat(q_nom), atol=ANGLE_TOL, err_msg=f"{name}: nominal pose")
