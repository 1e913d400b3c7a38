"""Mass properties of the robots' links, from their collision geometry as uniform solids.

The sources give link masses but no inertias we could use for simplified shapes, so each link's
inertia is that of a solid cylinder along the link (radius of its capsule) plus, for the last
link, the solid foot sphere; the base is a solid box. Everything is float64 numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MassProperties:
    mass: float
    """[kg]"""
    com: np.ndarray
    """(3,) centre of mass in the body frame [m]."""
    inertia: np.ndarray
    """(3, 3) inertia tensor about the centre of mass, in the body frame [kg m^2]."""

    def principal(self) -> tuple[np.ndarray, np.ndarray]:
        """Diagonal inertia and the rotation (3x3, columns = principal axes in the body frame)."""
        values, vectors = np.linalg.eigh(0.5 * (self.inertia + self.inertia.T))
        if np.linalg.det(vectors) < 0.0:
            vectors[:, 0] = -vectors[:, 0]
        return values, vectors


def box(mass: float, extents: np.ndarray, center: np.ndarray) -> MassProperties:
    x, y, z = np.asarray(extents, dtype=np.float64)
    diag = mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    return MassProperties(mass, np.asarray(center, dtype=np.float64), np.diag(diag))


def rod(mass: float, start: np.ndarray, end: np.ndarray, radius: float) -> MassProperties:
    """Solid cylinder of ``radius`` between two points of the body frame."""
    start, end = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    axis = end - start
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 0.0 else np.array([0.0, 0.0, 1.0])
    i_axial = 0.5 * mass * radius * radius
    i_perp = mass * (3.0 * radius * radius + length * length) / 12.0
    inertia = i_perp * np.eye(3) + (i_axial - i_perp) * np.outer(u, u)
    return MassProperties(mass, 0.5 * (start + end), inertia)


def sphere(mass: float, center: np.ndarray, radius: float) -> MassProperties:
    return MassProperties(mass, np.asarray(center, dtype=np.float64), 0.4 * mass * radius * radius * np.eye(3))


def combine(*parts: MassProperties) -> MassProperties:
    """Sum of rigidly attached parts (parallel-axis theorem); parts of zero mass are skipped."""
    parts = tuple(p for p in parts if p.mass > 0.0)
    if not parts:
        raise ValueError("combine: no part has a positive mass")
    mass = sum(p.mass for p in parts)
    com = sum((p.mass * p.com for p in parts), np.zeros(3)) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = p.com - com
        inertia += p.inertia + p.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return MassProperties(mass, com, inertia)
