"""The model's perturbations (``EnvConfig.perturbations``), drawn once per world when the env is built.

Friction, the base's mass and centre of mass and the leg joints' damping, friction and armature are arrays of
Newton's model that SolverMuJoCo converts into its own (``geom_friction``, ``body_mass``, ``body_ipos``,
``body_inertia``, ``dof_damping``, ``dof_frictionloss``, ``dof_armature``) when notified; the conversion and the
constants MuJoCo derives from the masses run between steps, so these terms are drawn at construction, not at each
reset. The draws are numpy's, seeded by ``(seed, world key, term)``: a robot's draws do not depend on the batch.
"""

from __future__ import annotations

import newton
import numpy as np
import warp as wp

from manyquad.envs.perturbation_config import PerturbationConfig
from manyquad.envs.perturbation_draws import draw_model_term
from manyquad.sim.groups import RobotGroup


def _array(model: newton.Model, name: str) -> wp.array:
    array = getattr(model, name)
    assert array is not None, f"the model has no {name}"  # a finalized model has every body and shape array
    return array


def perturb_model(group: RobotGroup, cfg: PerturbationConfig, seed: int, world_keys: np.ndarray) -> None:
    """Draw the model's terms of ``cfg`` for each world of ``group`` into its Newton model and notify its solver;
    a term left at its default writes nothing (the model stays the files')."""
    model, flags = group.model, 0
    if cfg.friction:
        _perturb_friction(group, cfg.friction, seed, world_keys)
        flags |= newton.ModelFlags.SHAPE_PROPERTIES
    if cfg.base_mass_fraction != [0.0, 0.0] or cfg.base_com_offset != [0.0, 0.0]:
        _perturb_base_mass(group, cfg, seed, world_keys)
        flags |= newton.ModelFlags.BODY_INERTIAL_PROPERTIES
    for term, flag in (
        ("joint_damping", newton.ModelFlags.JOINT_DOF_FORCE_PROPERTIES),
        ("joint_friction", newton.ModelFlags.JOINT_DOF_FORCE_PROPERTIES),
        ("joint_armature", newton.ModelFlags.JOINT_DOF_INERTIAL_PROPERTIES),
    ):
        lo_hi = getattr(cfg, term)
        if lo_hi:
            array = _array(model, term)
            values = array.numpy()
            dofs = group.qd_index.numpy() + np.arange(group.world_count)[:, None] * group.dof_stride
            for w, key in enumerate(world_keys):
                values[dofs[w]] = draw_model_term(seed, key, term, lo_hi, dofs.shape[1])
            array.assign(values.astype(np.float32))
            flags |= flag
    if flags:
        group.solver.notify_model_changed(flags)


def _perturb_friction(group: RobotGroup, lo_hi: list[float], seed: int, world_keys: np.ndarray) -> None:
    """One friction coefficient per world on all its shapes; the ground's (global) shapes get ``lo``, so that
    MuJoCo's mix of a contact's two geoms (the larger) is the world's draw."""
    model = group.model
    mu, shape_world = _array(model, "shape_material_mu").numpy(), _array(model, "shape_world").numpy()
    for w, key in enumerate(world_keys):
        mu[shape_world == w] = draw_model_term(seed, key, "friction", lo_hi)
    mu[shape_world < 0] = lo_hi[0]
    _array(model, "shape_material_mu").assign(mu.astype(np.float32))


def _perturb_base_mass(group: RobotGroup, cfg: PerturbationConfig, seed: int, world_keys: np.ndarray) -> None:
    """Each base's mass times ``1 + f`` (its inertia too: the added mass spread like the base's own) and its centre
    of mass shifted by ``d`` [m], with the inverses Newton keeps."""
    model = group.model
    names = ("body_mass", "body_inv_mass", "body_com", "body_inertia", "body_inv_inertia")
    mass, inv_mass, com, inertia, inv_inertia = (_array(model, name).numpy() for name in names)
    for key, body in zip(world_keys, group.base_body.numpy(), strict=True):
        factor = 1.0 + draw_model_term(seed, key, "base_mass_fraction", cfg.base_mass_fraction)
        mass[body] *= factor
        inertia[body] *= factor
        com[body] += draw_model_term(seed, key, "base_com_offset", cfg.base_com_offset, 3)
        inv_mass[body] = 1.0 / mass[body]
        inv_inertia[body] = np.linalg.inv(inertia[body].astype(np.float64))
    for name, values in zip(names, (mass, inv_mass, com, inertia, inv_inertia), strict=True):
        _array(model, name).assign(values.astype(np.float32))
