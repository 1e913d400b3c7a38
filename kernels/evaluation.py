"""Evaluation kernels: quantities measured at the physics rate during a rollout (not used in training).

Mechanical energy of the leg joints, for the cost of transport:

    E += dt sum_j |tau_j qd_j|    [J]

accumulated once per physics step from the torques the PD kernel just wrote into ``control.joint_f`` and the
joint rates of the state they act on. The sum is kept in float64 so that a 20 s rollout (20000 steps) loses no
precision; each product is float32, like the simulation.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def accumulate_joint_energy(
    # Model:
    qd_index: wp.array2d[int],
    dt: float,
    # Data in:
    joint_f_in: wp.array2d[float],
    joint_qd_in: wp.array2d[float],
    # Data in/out:
    energy: wp.array[wp.float64],
):
    """Add one physics step's absolute joint work to each world's total. Launch with ``dim = world_count``.

    ``energy[w] += dt sum_j |joint_f[w, dof_j] joint_qd[w, dof_j]|`` over the leg joints named by ``qd_index``.

    Args:
        qd_index: column of each leg joint in ``joint_f_in`` and ``joint_qd_in``, shape (world_count, J).
        dt: physics step [s].
        joint_f_in: generalized forces, shape (world_count, dof_stride) [N m] (Newton ``control.joint_f``).
        joint_qd_in: joint velocities, shape (world_count, dof_stride) [rad/s] (Newton ``state.joint_qd``).
        energy: running total per world, shape (world_count,) [J].
    """
    w = wp.tid()
    power = float(0.0)  # float(): a dynamic variable, mutated in the loop below
    for j in range(qd_index.shape[1]):
        dof = qd_index[w, j]
        power += wp.abs(joint_f_in[w, dof] * joint_qd_in[w, dof])
    energy[w] = energy[w] + wp.float64(power * dt)
