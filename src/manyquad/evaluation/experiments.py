"""The paper's experiments as tables: held-out robots, a payload on A1, flat vs uneven ground.

Each function runs the checkpoint's policy deterministically and returns its table's rows (dicts); the
``manyquad experiment`` command prints them with :func:`manyquad.evaluation.report.text_table`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from manyquad.evaluation.evaluate import record_rollout
from manyquad.evaluation.metrics import robot_masses, robot_summary
from manyquad.evaluation.policy_env import make_policy_env
from manyquad.policy.policy_file import load_policy_checkpoint

HELD_OUT = ("hyq", "dog3", "b1")
"""The robots the paper holds out of training (the ``heldout`` config)."""
DEFAULT_LOADS = (0.0, 5.0, 10.0, 15.0)
"""Payloads of the paper's A1 experiment [kg] (15 kg: 125 % of A1's mass)."""


def heldout(
    checkpoint: str | Path,
    *,
    seconds: float = 20.0,
    device: str = "cpu",
    held_out: Sequence[str] = HELD_OUT,
    envs_per_robot: int = 8,
    baseline: str | Path | None = None,
) -> list[dict[str, Any]]:
    """Every robot the policy was trained on and the held-out ones, ``envs_per_robot`` envs each (means);
    ``trained`` marks which is which.

    With a ``baseline`` checkpoint (the policy trained on every robot), each row also gets that policy's figures on
    the same robots from the same initial states (``baseline_forward_velocity``, ``baseline_falls``,
    ``baseline_tilt_deg``) and ``velocity_ratio``: this policy's velocity over the baseline's, the cost of
    generalization (the paper's claim: a held-out robot keeps most of it).
    """
    trained = list(load_policy_checkpoint(checkpoint, device)[1].env.robots)
    names = trained + [name for name in held_out if name not in trained]
    rows = _marked_rows(checkpoint, names, trained, seconds, device, envs_per_robot)
    if baseline is not None:
        base_rows = _marked_rows(baseline, names, [], seconds, device, envs_per_robot)
        _add_baseline(rows, {row["robot"]: row for row in base_rows})
    return sorted(rows, key=lambda row: (row["trained"] == "held out", row["robot"]))


def _add_baseline(rows: list[dict[str, Any]], base: dict[str, dict[str, Any]]) -> None:
    """Copy the baseline policy's velocity, falls and tilt into each row, with the velocity ratio."""
    for row in rows:
        other = base[row["robot"]]
        v_base = other["forward_velocity"]
        row["baseline_forward_velocity"] = v_base
        row["baseline_falls"] = other["falls"]
        row["baseline_tilt_deg"] = other["tilt_deg"]
        row["velocity_ratio"] = row["forward_velocity"] / v_base if abs(v_base) > 1e-6 else None


def zero_shot(
    checkpoint: str | Path,
    robots: Sequence[str],
    *,
    seconds: float = 20.0,
    device: str = "cpu",
    envs_per_robot: int = 8,
) -> list[dict[str, Any]]:
    """Robots given by USD file or name (an imported or authored robot, say, beside its nearest training robot),
    evaluated as :func:`heldout` does; ``trained`` says whether the policy was trained on each."""
    if not robots:
        raise ValueError("name at least one robot (a .usda file or a library name)")
    trained = list(load_policy_checkpoint(checkpoint, device)[1].env.robots)
    return _marked_rows(checkpoint, list(robots), trained, seconds, device, envs_per_robot)


def _marked_rows(
    checkpoint: str | Path, names: list[str], trained: list[str], seconds: float, device: str, envs_per_robot: int
) -> list[dict[str, Any]]:
    """One rollout of ``names`` (``envs_per_robot`` envs each), a summary row per robot with ``trained`` set to
    "yes" or "held out" by whether it is among ``trained``."""
    policy_env = make_policy_env(checkpoint, names, device=device, envs_per_robot=envs_per_robot)
    rec = record_rollout(policy_env, seconds)
    masses = robot_masses(policy_env.env)
    rows = [robot_summary(rec, name, masses[name]) for name in rec.robot_names]
    for row in rows:
        row["trained"] = "yes" if row["robot"] in trained else "held out"
    return rows


MAX_LOAD_FRACTION = 10.0
"""The heaviest payload :func:`payload` puts on a robot, in multiples of the robot's mass."""


def check_payload_loads(robot: str, loads: Sequence[float]) -> None:
    """``ValueError`` if a load [kg] is above :data:`MAX_LOAD_FRACTION` times ``robot``'s mass (its asset's), or
    ``robot`` is not known; reads only the robot's USD file (no env)."""
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path

    mass = load_robot_usd(robot_usd_path(robot)).total_mass
    heaviest = max(loads, default=0.0)
    if heaviest > MAX_LOAD_FRACTION * mass:
        raise ValueError(
            f"{heaviest:g} kg is more than {MAX_LOAD_FRACTION:g} times {robot}'s mass ({mass:.2f} kg): at most"
            f" {MAX_LOAD_FRACTION * mass:.1f} kg"
        )


def payload(
    checkpoint: str | Path,
    *,
    robot: str = "a1",
    loads: Sequence[float] = DEFAULT_LOADS,
    seconds: float = 20.0,
    device: str = "cpu",
    envs_per_load: int = 8,
) -> list[dict[str, Any]]:
    """``envs_per_load`` envs of ``robot`` per load [kg] on its base (:mod:`manyquad.evaluation.payload`), all in
    one rollout; a row per load, means over its envs.

    CoT counts the load in the mass: ``m = robot + load``.
    """
    from manyquad.evaluation.payload import add_payload

    check_payload_loads(robot, loads)
    n = envs_per_load
    policy_env = make_policy_env(checkpoint, [robot], device=device, envs_per_robot=len(loads) * n)
    for i, load in enumerate(loads):
        if load > 0.0:
            add_payload(policy_env.env, robot, float(load), worlds=list(range(i * n, (i + 1) * n)))
    rec = record_rollout(policy_env, seconds)
    mass = robot_masses(policy_env.env)[robot]  # the asset's mass, without the load
    rows = []
    rows_of_robot = rec.rows_of(robot)
    for i, load in enumerate(loads):
        row = robot_summary(rec, robot, mass + float(load), rows=rows_of_robot[i * n : (i + 1) * n])
        row.update(load_kg=float(load), load_fraction=float(load) / mass)
        rows.append(row)
    return rows


def terrain(
    checkpoint: str | Path,
    robots: Sequence[str] | None = None,
    *,
    roughness: float | Sequence[float] = 0.02,
    seconds: float = 20.0,
    device: str = "cpu",
    seed: int = 0,
    envs_per_robot: int = 8,
) -> list[dict[str, Any]]:
    """The same robots on flat ground and on random heightfields (:mod:`manyquad.evaluation.terrain`) of each
    ``roughness`` [m, peak to peak] (one rollout per ground; a roughness of 0 is the flat ground, always run).

    The env on a heightfield flags foot contact (the policy's observation and the duty factor) against the
    field's height under each foot.
    """
    from manyquad.evaluation.terrain import terrain_config

    levels = [float(roughness)] if isinstance(roughness, (int, float)) else [float(r) for r in roughness]
    flat = make_policy_env(checkpoint, robots, device=device, envs_per_robot=envs_per_robot)
    rows = []
    rec = record_rollout(flat, seconds)
    masses = robot_masses(flat.env)
    names = list(rec.robot_names)
    for name in names:
        rows.append({**robot_summary(rec, name, masses[name]), "ground": "flat", "roughness_m": 0.0})
    for level in sorted({r for r in levels if r > 0.0}):
        field = terrain_config(level, seconds, seed)
        rough = make_policy_env(checkpoint, names, device=device, terrain=field, envs_per_robot=envs_per_robot)
        rec = record_rollout(rough, seconds)
        for name in names:
            row = robot_summary(rec, name, masses[name])
            rows.append({**row, "ground": f"rough {level * 100:g} cm", "roughness_m": level})
    return sorted(rows, key=lambda row: (row["robot"], row["roughness_m"]))
