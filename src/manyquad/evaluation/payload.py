"""A payload on a robot's base, by editing the built model (the env needs no option for it).

The load is a uniform box of the base box's size centred on the base box, of mass ``load`` [kg]:
``I_load = load / 12 diag(b^2 + c^2, a^2 + c^2, a^2 + b^2)`` with ``(a, b, c)`` the box's full extents [m].
The base body's mass, centre of mass and inertia about the new centre of mass (parallel-axis theorem for both
parts) and their inverses are written into ``model.body_*``, then ``solver.notify_model_changed`` with
``newton.ModelFlags.BODY_INERTIAL_PROPERTIES`` hands them to MuJoCo (it reads mass, COM and inertia).
"""

from __future__ import annotations

import newton
import numpy as np
import warp as wp


def box_inertia(mass: float, full_extents: np.ndarray) -> np.ndarray:
    """Inertia (3, 3) [kg m^2] of a uniform box about its centre; ``full_extents`` (3,) [m]."""
    a2, b2, c2 = np.asarray(full_extents, dtype=np.float64) ** 2
    return mass / 12.0 * np.diag([b2 + c2, a2 + c2, a2 + b2])


def combine_inertia(
    mass: float, com: np.ndarray, inertia: np.ndarray, load: float, load_pos: np.ndarray, load_inertia: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Two rigid parts as one: (mass [kg], COM (3,) [m], inertia about that COM (3, 3) [kg m^2]), body frame."""
    total = mass + load
    c = (mass * com + load * load_pos) / total

    def shifted(m: float, inertia_c: np.ndarray, d: np.ndarray) -> np.ndarray:
        return inertia_c + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))

    return total, c, shifted(mass, inertia, com - c) + shifted(load, load_inertia, load_pos - c)


def add_payload(env, robot: str, load: float, worlds: list[int] | None = None) -> int:
    """Put ``load`` [kg] on the base of ``robot`` in a ``ManyQuadrupedEnv``; returns how many worlds changed.

    ``worlds``: indices among that robot's worlds (``group.worlds_of(robot)`` order), default all of them.

    Call before the env's first step or between steps (not during a captured step). The change stays for the
    env's lifetime (resets keep it).
    """
    if load < 0.0:
        raise ValueError(f"payload must be >= 0 kg, got {load}")
    changed = 0
    for g in env.groups:
        if robot not in g.robots:
            continue
        model = g.model
        mass = model.body_mass.numpy()
        com = model.body_com.numpy()
        inertia = model.body_inertia.numpy()
        inv_mass = model.body_inv_mass.numpy()
        inv_inertia = model.body_inv_inertia.numpy()
        base_body = g.base_body.numpy()
        base_shape = g.base_shape.numpy()
        half = model.shape_scale.numpy()
        shape_pos = model.shape_transform.numpy()[:, :3]
        robot_worlds = g.worlds_of(robot)
        for w in robot_worlds if worlds is None else robot_worlds[list(worlds)]:
            b, s = base_body[w], base_shape[w]
            m, c, i = combine_inertia(
                float(mass[b]), com[b].astype(np.float64), inertia[b].astype(np.float64),
                float(load), shape_pos[s].astype(np.float64), box_inertia(float(load), 2.0 * half[s]),
            )  # fmt: skip
            mass[b], com[b], inertia[b] = m, c, i
            inv_mass[b] = 1.0 / m
            inv_inertia[b] = np.linalg.inv(i)
            changed += 1
        for name, values in (
            ("body_mass", mass),
            ("body_com", com),
            ("body_inertia", inertia),
            ("body_inv_mass", inv_mass),
            ("body_inv_inertia", inv_inertia),
        ):
            getattr(model, name).assign(wp.array(values, dtype=getattr(model, name).dtype, device=model.device))
        g.solver.notify_model_changed(newton.ModelFlags.BODY_INERTIAL_PROPERTIES)
    if changed == 0:
        raise ValueError(f"robot {robot!r} is not in this env (robots: {', '.join(env.robot_names)})")
    return changed
