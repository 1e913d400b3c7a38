"""Explicit joint PD at the physics rate, written into Newton's ``control.joint_f``.

``tau = clip(Kp (q* - q) + Kd (q*' - q'), -tau_max, tau_max)``. With ``feedforward = 0`` the target rate
``q*'`` is zero and this is the paper's law ``Kp (q* - q) - Kd q'`` (its joint control); with
``feedforward = 1`` it is the rate of the IK targets over the last physics step, ``(q*_k - q*_{k-1}) / dt``.
Why: the paper's law lags a moving target by ``Kd / Kp`` (0.1 s for Dog3, 0.05 s for Spot), far from
tracking a 1 Hz CPG; the feed-forward removes that lag. SolverMuJoCo copies ``joint_f`` verbatim into
MuJoCo's ``qfrc_applied`` and does not clamp it, so the torque limit is applied here.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def pd_torque(q_des: float, qd_des: float, q: float, qd: float, kp: float, kd: float, tau_max: float) -> float:
    """``clip(kp (q_des - q) + kd (qd_des - qd), -tau_max, tau_max)`` [N m]; angles [rad], rates [rad/s]."""
    return wp.clamp(kp * (q_des - q) + kd * (qd_des - qd), -tau_max, tau_max)


@wp.struct
class JointPdModel:
    """Where each world's actuated joints sit, and their gains and torque limits (``CpgController.pd``)."""

    q_index: wp.array2d[int]
    """Column of each of our joints in ``joint_q``, shape (world_count, J), leg-major."""
    qd_index: wp.array2d[int]
    """Column of each of our joints in ``joint_qd`` and ``joint_f``, shape (world_count, J)."""
    kp: wp.array[float]
    """Proportional gain per world, shape (world_count,) [N m / rad]."""
    kd: wp.array[float]
    """Damping gain per world, shape (world_count,) [N m s / rad]."""
    tau_max: wp.array2d[float]
    """Torque limit per joint, shape (world_count, J) [N m], >= 0."""
    kp_scale: wp.array[float]
    """Factor on ``kp`` per world, shape (world_count,) [-] (1; ``EnvConfig.perturbations.kp_scale``)."""
    kd_scale: wp.array[float]
    """Factor on ``kd`` per world, shape (world_count,) [-] (1; ``EnvConfig.perturbations.kd_scale``)."""
    torque_scale: wp.array[float]
    """Factor on the clipped torque per world, shape (world_count,) [-]: a motor's strength, its limit included (1;
    ``EnvConfig.perturbations.motor_strength``)."""


@wp.kernel
def joint_pd(
    # Model:
    pd: JointPdModel,
    feedforward: float,
    dt: float,
    # Data in:
    q_des_in: wp.array2d[float],
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    # Data in/out:
    q_des_prev: wp.array2d[float],
    # Data out:
    joint_f_out: wp.array2d[float],
):
    """PD torque of every actuated joint, ``torque_scale pd_torque(..., kp kp_scale, kd kd_scale, tau_max)``
    (factors of 1 leave the paper's law bit for bit). Launch with ``dim = (world_count, J)``.

    Writes only the DOFs named by ``pd.qd_index``; every other entry of ``joint_f_out`` (the free joint's
    6 DOFs, say) is left untouched.

    Args:
        pd: each world's joint columns, gains and torque limits (:class:`JointPdModel`).
        feedforward: 1 to feed the targets' rate forward, 0 for the paper's law (target rate 0).
        dt: physics step [s], for the targets' rate.
        q_des_in: joint targets q*, shape (world_count, J) [rad], leg-major (output of ``leg_ik``).
        joint_q_in: joint coordinates, shape (world_count, coord_stride) [rad] (Newton ``state.joint_q``).
        joint_qd_in: joint velocities, shape (world_count, dof_stride) [rad/s] (Newton ``state.joint_qd``).
        q_des_prev: the targets of the previous step (W, J) [rad]; read, then replaced by ``q_des_in``.
        joint_f_out: generalized forces, shape (world_count, dof_stride) [N m] (Newton ``control.joint_f``).
    """
    worldid, jointid = wp.tid()
    q = joint_q_in[worldid, pd.q_index[worldid, jointid]]
    dof = pd.qd_index[worldid, jointid]
    q_des = q_des_in[worldid, jointid]
    qd_des = feedforward * (q_des - q_des_prev[worldid, jointid]) / dt
    q_des_prev[worldid, jointid] = q_des
    joint_f_out[worldid, dof] = pd.torque_scale[worldid] * pd_torque(
        q_des,
        qd_des,
        q,
        joint_qd_in[worldid, dof],
        pd.kp[worldid] * pd.kp_scale[worldid],
        pd.kd[worldid] * pd.kd_scale[worldid],
        pd.tau_max[worldid, jointid],
    )
