"""The model perturbations' draws in numpy (no Warp, no Newton): each world's key and each term's stream, shared by
the env (``manyquad.envs.perturbations``) and the native MuJoCo loop (``manyquad.evaluation.native_perturbations``),
so that a robot gets the same friction, mass, centre of mass and joint terms in both."""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

TERM_SALT = {
    "friction": 1,
    "base_mass_fraction": 2,
    "base_com_offset": 3,
    "joint_damping": 4,
    "joint_friction": 5,
    "joint_armature": 6,
}
"""Each model term's own stream (a term switched on changes no other term's draws)."""


def world_seed_key(stem: str, index: int) -> int:
    """The key into the random numbers of the ``index``-th world of the robot whose file stem is ``stem``
    (``robots.usd_reader.robot_stem``): the same whichever robots share the batch."""
    return int((zlib.crc32(stem.encode()) + index * 7919) % (2**31 - 1))


def draw_model_term(seed: int, key: int, term: str, lo_hi: list[float], size: int | None = None) -> Any:
    """Uniform draws in ``lo_hi`` from the stream of one world (its key) and one model term."""
    return np.random.default_rng([seed, int(key), TERM_SALT[term]]).uniform(lo_hi[0], lo_hi[1], size)
