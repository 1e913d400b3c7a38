"""What a researcher reads off a rollout, per robot: speed, falls, tilt, cost of transport, CPG statistics, duty factor.

Definitions (over the recorded steps after ``warmup_s``, and over the robot's env rows):

- ``forward_velocity``: mean of the base's world-x progress per control step / control_dt [m/s];
- ``forward_velocity_env_sd``: the spread (std) over the robot's envs of their mean forward velocities [m/s]
  (0 for one env): how much the figure depends on the initial condition;
- ``paper_forward_velocity``: the paper's figure for the robot where it states one (``evaluation.paper``), else None;
- ``distance``: sum of that progress [m] (the jumps of a reset after a fall are not counted);
- ``falls``: episodes ended by a fall (not a time-out);
- ``tilt_deg``: mean angle between the base's z axis and the world's [deg];
- ``heading_change_deg``: mean absolute yaw turned since the episode's reset [deg] (drift off the x axis);
- ``cost_of_transport``: ``sum_t sum_j |tau_j qd_j| dt / (m g distance)`` [-] with the joint work summed at the
  physics rate, ``m`` the robot's total mass (its asset) and ``g = 9.81 m/s^2``; ``None`` when the distance is not
  positive (the robot did not go forward: no transport to cost);
- ``cpg_frequency`` / ``cpg_amplitude``: mean and std (``std``) over time, the 4 legs and the envs of
  ``omega / 2 pi`` [Hz] and r [-], and the front-right leg's mean, leaving out the steps at which an env was reset
  (a fall, or the time-out that ends a full-length episode at its last step: the oscillators restart there).
  ``time_std``: how much each leg's command varies over time, the RMS over legs and envs of each leg's std over time
  (a gait that holds its hind legs at another steady frequency than its front legs has a large ``std`` and a
  ``time_std`` of 0); ``fr_time_std``: that of the front-right leg alone (the leg of the paper's Figure 3);
- ``stepping_frequency_hz``: the rate each oscillator's phase actually advances, ``mean dtheta/dt / 2 pi`` [Hz]
  over the steps and envs (the steps of a reset left out), per leg (``per_leg``) and its mean over the legs; with
  coupled oscillators it differs from the commanded ``omega / 2 pi`` (the coupling pulls legs with different commands
  to one rhythm). ``leg_std``: the RMS over envs of the std over the 4 legs of each env's per-leg rates (0 when all
  legs step at one frequency, whatever their commands); ``time_std``: the RMS over envs and legs of each leg's rate's
  std over time; ``std``: the std of all per-step rates (legs, envs, time pooled, as the command's ``std``);
- ``duty_factor``: fraction of the time each foot is in contact, per leg and its mean over the legs;
- ``action``: how the policy drives the CPG. ``saturated``: fraction of the policy's outputs beyond the applied
  range [-1, 1] (None where the outputs were not recorded), per action (mu FL..HR, f FL..HR) and overall;
  ``raw_abs_median_per_action``: the median |output| per action (how far past the clip a saturated output sits:
  just past 1 yields to a small cost on the excess, far past it is a pinned command);
  ``at_bound``: fraction of applied actions within 0.01 of -1 or 1 (the command pinned at its limit);
  ``step_change``: mean |a_t - a_{t-1}| of the applied action per control step (0 for a constant command,
  up to 2 for one that jumps between its limits every step).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from manyquad.evaluation.paper import PAPER_FORWARD_VELOCITY
from manyquad.evaluation.recorder import Recording

GRAVITY = 9.81
"""[m/s^2], for the cost of transport."""
FRONT_RIGHT = 1
"""Leg index of the front-right leg (FL, FR, HL, HR), the paper's Figure 3 leg."""


def mean_std(values: np.ndarray) -> dict[str, float]:
    """``{"mean", "std"}`` of all of ``values``."""
    return {"mean": float(np.mean(values)), "std": float(np.std(values))}


def cpg_command_stats(values: np.ndarray, reset: np.ndarray) -> dict[str, float]:
    """``values``: (steps, envs, 4 legs) of one CPG command; ``reset``: (steps, envs), 1 where the env was reset at
    that step (those steps hold the new episode's initial state, not a command: left out). The mean and std of the
    rest, the front-right leg's mean and the spreads over time (module docstring: ``time_std``, ``fr_time_std``);
    a :class:`ValueError` if every step is a reset (nothing to measure)."""
    kept = np.ma.masked_array(values, mask=np.broadcast_to(reset[..., None] != 0, values.shape))
    if kept.mask.all():
        raise ValueError("every recorded step is a reset: no CPG command to measure (record more steps)")
    over_time = kept.std(axis=0).filled(0.0)  # (envs, legs)
    return {
        "mean": float(kept.mean()),
        "std": float(kept.std()),
        "time_std": float(np.sqrt(np.mean(over_time**2))),
        "fr_mean": float(kept[..., FRONT_RIGHT].mean()),
        "fr_time_std": float(np.sqrt(np.mean(over_time[:, FRONT_RIGHT] ** 2))),
    }


def phase_rate_hz(phase: np.ndarray, control_dt: float) -> np.ndarray:
    """The rate [Hz] each phase advanced between two records: ``phase`` (steps, ...) wrapped into [0, 2 pi), each
    advance far less than pi per control step (5 Hz at 0.01 s: 0.31 rad); shape (steps - 1, ...)."""
    return np.angle(np.exp(1j * np.diff(phase, axis=0))) / (2.0 * np.pi * control_dt)


def stepping_frequency(phase: np.ndarray, reset: np.ndarray, control_dt: float) -> dict[str, Any]:
    """``phase``: (steps, envs, 4) oscillator phases [rad], each wrapped into [0, 2 pi); ``reset``: (steps, envs), 1
    where the env was reset at that step (its phase jumped): :func:`phase_rate_hz` of the other steps. Module
    docstring for the keys."""
    advance = phase_rate_hz(phase, control_dt)  # (steps - 1, envs, 4) [Hz]
    jumped = np.broadcast_to((reset[1:] != 0)[..., None], advance.shape)
    if jumped.all():
        return {"mean": None, "std": None, "per_leg": None, "leg_std": None, "time_std": None}
    rate = np.ma.masked_array(advance, mask=jumped)  # [Hz] per step and leg
    stepped = ~jumped.all(axis=(0, 2))  # the envs with at least one step that was not a reset
    per_env_leg = rate.mean(axis=0)[stepped]  # (envs, 4)
    over_time = rate.std(axis=0)[stepped]
    return {
        "mean": float(rate.mean()),
        "std": float(rate.std()),
        "per_leg": [float(x) for x in rate.reshape(-1, rate.shape[-1]).mean(axis=0)],
        "leg_std": float(np.sqrt(np.mean(per_env_leg.std(axis=1) ** 2))),
        "time_std": float(np.sqrt(np.mean(over_time**2))),
    }


def robot_summary(
    rec: Recording,
    robot: str,
    mass: float,
    *,
    warmup_s: float = 0.0,
    foot_contact: np.ndarray | None = None,
    rows: np.ndarray | None = None,
) -> dict[str, Any]:
    """The statistics of one robot (module docstring); ``mass`` [kg]. ``foot_contact`` (steps, envs, 4) replaces
    the env's contact flags (e.g. contacts against a terrain's height instead of z = 0). ``rows``: only these env
    rows (default: all of the robot's); per-env quantities are averaged over them, ``falls`` summed."""
    rows = rec.rows_of(robot) if rows is None else np.atleast_1d(rows)
    first = min(round(warmup_s / rec.control_dt), rec.steps - 1)
    d = {key: value[first:, rows] for key, value in rec.data.items()}
    contact = (rec.data["foot_contact"] if foot_contact is None else foot_contact)[first:, rows]
    seconds = (rec.steps - first) * rec.control_dt
    distance = float(np.sum(d["forward_velocity"]) * rec.control_dt) / len(rows)
    energy_start = rec.data["energy"][first - 1, rows] if first > 0 else np.zeros(len(rows))
    energy = float(np.mean(d["energy"][-1] - energy_start))
    cot = energy / (mass * GRAVITY * distance) if distance > 0.0 else None
    duty = contact.mean(axis=(0, 1))
    return {
        "robot": robot,
        "envs": len(rows),
        "seconds": seconds,
        "mass_kg": float(mass),
        "forward_velocity": float(np.mean(d["forward_velocity"])),
        "forward_velocity_std": float(np.std(d["forward_velocity"])),
        "forward_velocity_env_sd": float(np.std(np.mean(d["forward_velocity"], axis=0))),
        "paper_forward_velocity": PAPER_FORWARD_VELOCITY.get(robot),
        "distance_m": distance,
        "falls": round(float(np.sum(d["fell"]))),
        "tilt_deg": float(np.degrees(np.mean(d["tilt"]))),
        "heading_change_deg": float(np.degrees(np.mean(np.abs(d["yaw_since_reset"])))),
        "energy_j": energy,
        "cost_of_transport": cot,
        "cpg_frequency_hz": cpg_command_stats(d["cpg_frequency"], d["reset"]),
        "cpg_amplitude": cpg_command_stats(d["cpg_amplitude"], d["reset"]),
        "stepping_frequency_hz": stepping_frequency(d["cpg_phase"], d["reset"], rec.control_dt),
        "duty_factor": {"mean": float(np.mean(duty)), "per_leg": [float(x) for x in duty]},
        "action": _action_stats(d["action"], d["action_raw"]),
    }


def _action_stats(applied: np.ndarray, raw: np.ndarray) -> dict[str, Any]:
    """``applied``/``raw``: (steps, envs, 8). See the module docstring (``action``)."""
    recorded = not np.isnan(raw).all()
    flat_abs = np.abs(raw).reshape(-1, raw.shape[-1])
    saturated = (flat_abs > 1.0).mean(axis=0) if recorded else None
    raw_median = np.median(flat_abs, axis=0) if recorded else None
    change = np.abs(np.diff(applied, axis=0)).mean() if len(applied) > 1 else 0.0
    return {
        "saturated": None if saturated is None else float(saturated.mean()),
        "saturated_per_action": None if saturated is None else [float(x) for x in saturated],
        "raw_abs_median_per_action": None if raw_median is None else [float(x) for x in raw_median],
        "at_bound": float(np.mean(np.abs(applied) > 0.99)),
        "step_change": float(change),
    }


def summarize(
    rec: Recording,
    masses: Mapping[str, float],
    *,
    warmup_s: float = 0.0,
    foot_contact: np.ndarray | None = None,
) -> list[dict[str, Any]]:
    """:func:`robot_summary` for every robot of the recording, in its order."""
    return [
        robot_summary(rec, name, masses[name], warmup_s=warmup_s, foot_contact=foot_contact) for name in rec.robot_names
    ]


def robot_masses(env) -> dict[str, float]:
    """Total mass [kg] of each robot of a ``ManyQuadrupedEnv``, from its asset."""
    return {name: asset.total_mass for g in env.groups for name, asset in zip(g.robots, g.assets, strict=True)}
