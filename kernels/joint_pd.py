"""Explicit joint PD at the physics rate, written into Newton's ``control.joint_f``.

``tau = clip(Kp (q* - q) - Kd q', -tau_max, tau_max)`` (DESIGN.md, "Joint control"). SolverMuJoCo copies
``joint_f`` verbatim into MuJoCo's ``qfrc_applied`` and does not clamp it, so the torque limit is applied here.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def pd_torque(q_des: float, q: float, qd: float, kp: float, kd: float, tau_max: float) -> float:
    """``clip(kp (q_des - q) - kd qd, -tau_max, tau_max)`` [N m]; angles [rad], rates [rad/s]."""
    return wp.clamp(kp * (q_des - q) - kd * qd, -tau_max, tau_max)


@wp.kernel
def joint_pd(
    # Model:
    q_index: wp.array2d[int],
    qd_index: wp.array2d[int],
    kp: wp.array[float],
    kd: wp.array[float],
    tau_max: wp.array2d[float],
    # Data in:
    q_des_in: wp.array2d[float],
    joint_q_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    # Data out:
    joint_f_out: wp.array2d[float],
):
    """PD torque of every actuated joint (``pd_torque``). Launch with ``dim = (world_count, J)``.

    Writes only the DOFs named by ``qd_index``; every other entry of ``joint_f_out`` (the free joint's
    6 DOFs, say) is left untouched.

    Args:
        q_index: column of each of our joints in ``joint_q_in``, shape (world_count, J), leg-major.
        qd_index: column of each of our joints in ``joint_qd_in`` and ``joint_f_out``, shape (world_count, J).
        kp: proportional gain per world, shape (world_count,) [N m / rad].
        kd: damping gain per world, shape (world_count,) [N m s / rad].
        tau_max: torque limit per joint, shape (world_count, J) [N m], >= 0.
        q_des_in: joint targets q*, shape (world_count, J) [rad], leg-major (output of ``leg_ik``).
        joint_q_in: joint coordinates, shape (world_count, coord_stride) [rad] (Newton ``state.joint_q``).
        joint_qd_in: joint velocities, shape (world_count, dof_stride) [rad/s] (Newton ``state.joint_qd``).
        joint_f_out: generalized forces, shape (world_count, dof_stride) [N m] (Newton ``control.joint_f``).
    """
    worldid, jointid = wp.tid()
    q = joint_q_in[worldid, q_index[worldid, jointid]]
    dof = qd_index[worldid, jointid]
    joint_f_out[worldid, dof] = pd_torque(
        q_des_in[worldid, jointid],
        q,
        joint_qd_in[worldid, dof],
        kp[worldid],
        kd[worldid],
        tau_max[worldid, jointid],
    )
