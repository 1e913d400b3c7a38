"""The policy's observation: the kernel that writes it, from the layout table of ``observation_layout.py``.

:func:`observation_layout` gives an env's blocks in order; :func:`obs_offsets` turns them into the
:class:`ObsOffsets` struct the kernel reads (each block's first column, -1 when the env has no such block), so no
offset is written twice. The paper's 53 entries (:data:`OBS_LAYOUT`) come first, in the paper's order, whatever
else the env observes; the optional blocks follow: the heading since reset (``EnvConfig.observe_heading``), then
the velocity command (``EnvConfig.commands``). With steering, ``previous_action`` holds the 16-entry action.
"""

import warp as wp

from .base_state import base_quat, ground_height, yaw_since_reset
from .cpg import CpgState
from .observation_layout import (  # noqa: F401 (the layout table's names, re-exported with its kernel)
    COMMAND_OBS_DIM,
    HEADING_OBS_DIM,
    OBS_DIM,
    OBS_LAYOUT,
    OBS_SCALE_DR,
    OBS_SCALE_OMEGA,
    OBS_VERSION,
    OPTIONAL_BLOCKS,
    ObsLayout,
    layout_dim,
    layout_slice,
    observation_layout,
)

wp.set_module_options({"enable_backward": False})


@wp.struct
class ObsOffsets:
    """First column of each observation block (-1: not observed), and the size of ``previous_action``."""

    projected_gravity_b: int
    root_lin_vel_b: int
    root_ang_vel_b: int
    foot_contact: int
    foot_pos_b: int
    previous_action: int
    cpg_r: int
    cpg_dr: int
    cpg_cos_theta: int
    cpg_sin_theta: int
    cpg_omega: int
    heading: int
    command: int
    action_size: int


def obs_offsets(layout: ObsLayout) -> ObsOffsets:
    """The kernel's :class:`ObsOffsets` for ``layout`` (ValueError on an unknown, missing or repeated block)."""
    names = [name for name, _ in layout]
    fields = [name for name in ObsOffsets.vars if name != "action_size"]
    unknown = sorted(set(names) - set(fields))
    missing = sorted(set(fields) - set(names) - set(OPTIONAL_BLOCKS))
    if unknown or missing or len(set(names)) != len(names):
        raise ValueError(f"observation layout {names}: unknown {unknown}, missing {missing}, or repeated blocks")
    offsets = ObsOffsets()
    for name in fields:
        setattr(offsets, name, -1)
    column = 0
    for name, size in layout:
        setattr(offsets, name, column)
        column += size
    offsets.action_size = dict(layout)["previous_action"]
    return offsets


@wp.struct
class ObservationModel:
    """What the observation reads besides the state: the layout's offsets, the feet's shapes and the ground."""

    offsets: ObsOffsets
    """Each block's first column (:func:`obs_offsets`)."""
    foot_shape: wp.array2d[int]
    """(worlds, 4) each foot's collision sphere (a shape index of the model)."""
    foot_radius: wp.array[float]
    """(worlds,) the robot's foot radius [m]."""
    shape_body: wp.array[int]
    """The model's body of each shape."""
    shape_transform: wp.array[wp.transform]
    """The model's shape poses in their bodies."""
    ground_heights: wp.array2d[float]
    """The ground's height grid (rows, cols) [m]."""
    ground_origin_x: float
    ground_origin_y: float
    """The grid's origin [m]."""
    ground_spacing: float
    """The grid's spacing [m]."""
    contact_height: float
    """A foot touches the ground when its sphere's lowest point is within this height of it [m]."""


@wp.kernel
def write_observation(
    # Model:
    model: ObservationModel,
    # Data in:
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    body_q_in: wp.array[wp.transform],
    foot_pos_b_in: wp.array2d[wp.vec3],
    action_in: wp.array2d[float],
    cpg_in: CpgState,
    rpy_at_reset_in: wp.array[wp.vec3],
    command_in: wp.array2d[float],
    # Data out:
    foot_contact_out: wp.array2d[float],
    obs_out: wp.array2d[float],
):
    """Assemble one observation row per world, each block at its column in ``model.offsets`` (:func:`obs_offsets`).

    A foot is in contact when its sphere's lowest point is within ``model.contact_height`` [m] of the ground under
    the sphere's centre (``ground_height`` of the model's grid ``ground_heights``, origin and spacing [m]). The CPG
    blocks come from ``cpg_in`` (r, r', theta, omega).
    Velocities are rotated into the base frame; gravity is the base-frame unit vector. The optional blocks:
    ``heading`` = (cos, sin) of the yaw since reset (against ``rpy_at_reset_in``), ``command`` = ``command_in``'s
    row (v_x [m/s], v_y [m/s], yaw rate [rad/s]).
    """
    w = wp.tid()
    offsets = model.offsets
    q = base_quat(joint_q_in, w)
    g = wp.quat_rotate_inv(q, wp.vec3(0.0, 0.0, -1.0))
    v = wp.quat_rotate_inv(q, wp.vec3(joint_qd_in[w, 0], joint_qd_in[w, 1], joint_qd_in[w, 2]))
    om = wp.quat_rotate_inv(q, wp.vec3(joint_qd_in[w, 3], joint_qd_in[w, 4], joint_qd_in[w, 5]))
    for k in range(3):
        obs_out[w, offsets.projected_gravity_b + k] = g[k]
        obs_out[w, offsets.root_lin_vel_b + k] = v[k]
        obs_out[w, offsets.root_ang_vel_b + k] = om[k]
    for leg in range(4):
        s = model.foot_shape[w, leg]
        shape_origin = wp.transform_get_translation(model.shape_transform[s])
        p = wp.transform_point(body_q_in[model.shape_body[s]], shape_origin)
        ground = ground_height(
            model.ground_heights, model.ground_origin_x, model.ground_origin_y, model.ground_spacing, p[0], p[1]
        )
        contact = wp.where(p[2] - model.foot_radius[w] - ground < model.contact_height, 1.0, 0.0)
        foot_contact_out[w, leg] = contact
        obs_out[w, offsets.foot_contact + leg] = contact
        f = foot_pos_b_in[w, leg]
        for k in range(3):
            obs_out[w, offsets.foot_pos_b + 3 * leg + k] = f[k]
        obs_out[w, offsets.cpg_r + leg] = cpg_in.r[w, leg]
        obs_out[w, offsets.cpg_dr + leg] = OBS_SCALE_DR * cpg_in.dr[w, leg]
        obs_out[w, offsets.cpg_cos_theta + leg] = wp.cos(cpg_in.theta[w, leg])
        obs_out[w, offsets.cpg_sin_theta + leg] = wp.sin(cpg_in.theta[w, leg])
        obs_out[w, offsets.cpg_omega + leg] = OBS_SCALE_OMEGA * cpg_in.omega[w, leg]
    for k in range(offsets.action_size):
        obs_out[w, offsets.previous_action + k] = action_in[w, k]
    if offsets.heading >= 0:
        turned = yaw_since_reset(joint_q_in, rpy_at_reset_in, w)
        obs_out[w, offsets.heading] = wp.cos(turned)
        obs_out[w, offsets.heading + 1] = wp.sin(turned)
    if offsets.command >= 0:
        for k in range(3):
            obs_out[w, offsets.command + k] = command_in[w, k]
