"""The paper's experiments as tables: held-out robots, a payload on A1, flat vs uneven ground.

Each function runs the checkpoint's policy deterministically and returns its table's rows (dicts); the
``manyquad experiment`` command prints them with :func:`manyquad.evaluation.report.text_table`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from manyquad.evaluation.evaluate import record_rollout
from manyquad.evaluation.metrics import robot_masses, robot_summary
from manyquad.evaluation.policy_env import make_policy_env
from manyquad.training.play import load_policy_checkpoint

HELD_OUT = ("hyq", "dog3", "b1")
"""The robots the paper holds out of training (the ``heldout`` config)."""
DEFAULT_LOADS = (0.0, 5.0, 10.0, 15.0)
"""Payloads of the paper's A1 experiment [kg] (15 kg: 125 % of A1's mass)."""


def heldout(
    checkpoint: str | Path, *, seconds: float = 20.0, device: str = "cpu", held_out: Sequence[str] = HELD_OUT
) -> list[dict[str, Any]]:
    """Every robot the policy was trained on and the held-out ones, one env each; ``trained`` marks which is which."""
    _, cfg = load_policy_checkpoint(checkpoint, device)
    trained = list(cfg.env.robots)
    names = trained + [name for name in held_out if name not in trained]
    policy_env = make_policy_env(checkpoint, names, device=device)
    rec = record_rollout(policy_env, seconds)
    masses = robot_masses(policy_env.env)
    rows = [robot_summary(rec, name, masses[name]) for name in rec.robot_names]
    for row in rows:
        row["trained"] = "yes" if row["robot"] in trained else "held out"
    return sorted(rows, key=lambda row: (row["trained"] == "held out", row["robot"]))


def payload(
    checkpoint: str | Path,
    *,
    robot: str = "a1",
    loads: Sequence[float] = DEFAULT_LOADS,
    seconds: float = 20.0,
    device: str = "cpu",
) -> list[dict[str, Any]]:
    """One env of ``robot`` per load [kg] on its base (:mod:`manyquad.evaluation.payload`), all in one rollout.

    CoT counts the load in the mass: ``m = robot + load``.
    """
    from manyquad.evaluation.payload import add_payload

    policy_env = make_policy_env(checkpoint, [robot], device=device, envs_per_robot=len(loads))
    for i, load in enumerate(loads):
        if load > 0.0:
            add_payload(policy_env.env, robot, float(load), worlds=[i])
    rec = record_rollout(policy_env, seconds)
    mass = robot_masses(policy_env.env)[robot]  # the asset's mass, without the load
    rows = []
    for load, env_row in zip(loads, rec.rows_of(robot), strict=True):
        row = robot_summary(rec, robot, mass + float(load), rows=np.array([env_row]))
        row.update(load_kg=float(load), load_fraction=float(load) / mass)
        rows.append(row)
    return rows


def terrain(
    checkpoint: str | Path,
    robots: Sequence[str] | None = None,
    *,
    roughness: float = 0.02,
    seconds: float = 20.0,
    device: str = "cpu",
    seed: int = 0,
) -> list[dict[str, Any]]:
    """The same robots on flat ground and on a random heightfield (:mod:`manyquad.evaluation.terrain`).

    On the heightfield the duty factor uses contacts against the field's height; the policy's own observation
    still flags contact by height above z = 0 (the env's limitation, see the terrain module).
    """
    from manyquad.envs.env import FOOT_CONTACT_HEIGHT
    from manyquad.evaluation.terrain import Terrain, ground_replaced_by, terrain_contact

    flat = make_policy_env(checkpoint, robots, device=device)
    rows = []
    rec = record_rollout(flat, seconds)
    masses = robot_masses(flat.env)
    for name in rec.robot_names:
        rows.append({**robot_summary(rec, name, masses[name]), "ground": "flat"})
    field = Terrain(roughness=roughness, length=2.0 * seconds + 5.0, seed=seed)
    with ground_replaced_by(field):
        rough = make_policy_env(checkpoint, list(rec.robot_names), device=device)
    rec = record_rollout(rough, seconds)
    radius = np.array([_foot_radius(rough.env, int(robot)) for robot in rec.env_robot])
    contact = terrain_contact(field, rec.data["foot_pos_w"], radius[None, :, None], FOOT_CONTACT_HEIGHT)
    for name in rec.robot_names:
        row = robot_summary(rec, name, masses[name], foot_contact=contact)
        rows.append({**row, "ground": f"rough {roughness * 100:g} cm"})
    return sorted(rows, key=lambda row: (row["robot"], row["ground"] != "flat"))


def _foot_radius(env, robot_index: int) -> float:
    name = env.robot_names[robot_index]
    for g in env.groups:
        if name in g.robots:
            return float(g.assets[g.robots.index(name)].params.foot_radius)
    raise KeyError(name)
