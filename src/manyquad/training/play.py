"""Run a trained policy deterministically (the actor's mean, through its observation normalizer) and measure it."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch

from manyquad.policy.env_factory import resolve_env_factory
from manyquad.policy.policy_file import build_actor, evaluation_env_config, load_policy_checkpoint

COLUMNS = (
    ("forward_velocity", "v_x[m/s]", "{:9.3f}"),
    ("tilt_deg", "tilt[deg]", "{:9.2f}"),
    ("heading_change_deg", "turned[deg]", "{:11.1f}"),
    ("falls", "falls", "{:6d}"),
    ("cpg_frequency", "f[Hz]", "{:7.3f}"),
    ("cpg_amplitude", "r", "{:7.3f}"),
    ("forward_velocity_sd", "sd(v_x)", "{:7.3f}"),
)
"""Table columns: row key, header, format."""
HEADING_FRAME_KEYS = ("lateral_velocity", "yaw_rate")
"""Metrics in the JSON rows but not the table: v_y [m/s] and yaw rate [rad/s] in the heading frame."""


def play(
    checkpoint: str | Path,
    *,
    robots: list[str] | None = None,
    seconds: float = 20.0,
    device: str = "cpu",
    env_factory: str | None = None,
    envs_per_robot: int = 8,
    seed: int | None = None,
    phase_coupling: float | None = None,
    coupling_gait: str | None = None,
    start_in_gait: bool = False,
) -> list[dict[str, Any]]:
    """Run the policy for ``seconds`` of simulated time on ``envs_per_robot`` envs per robot (each from its own
    random initial condition); one row of statistics per robot, means over its envs.

    Rows: ``robot``, mean ``forward_velocity`` [m/s], ``forward_velocity_sd`` (the spread of the envs' mean
    forward velocities [m/s]; 0 for one env), mean ``tilt_deg`` [deg], mean ``heading_change_deg`` (the
    absolute yaw turned since the episode's reset [deg]: how far the robot strays from walking along x), ``falls``
    (count), mean ``cpg_frequency`` [Hz] and mean ``cpg_amplitude`` (r) over the four legs. ``robots=None``: the
    robots the policy was trained on (any library robot may be named, e.g. the held-out ones). Where the env
    measures them (``ManyQuadrupedEnv``), rows also hold the mean ``lateral_velocity`` [m/s] and ``yaw_rate``
    [rad/s] in the heading frame. ``seed``: the env's seed instead of the checkpoint's (other initial conditions).
    A commanded policy (``[env.commands]``) is played by :mod:`manyquad.evaluation.command_play` instead.
    ``phase_coupling`` [rad/s] and ``coupling_gait``: the CPG's phase coupling (``CpgConfig``) instead of the one the
    policy was trained with, e.g. to try it on a policy trained without (docs/results.md, "paper_heading").
    ``start_in_gait``: start every episode's legs in the coupling gait's phases (``[env.reset] start_in_gait``) also
    where the policy was trained without, as a hardware controller may.
    """
    if not isinstance(envs_per_robot, int) or envs_per_robot < 1:
        raise ValueError(f"envs per robot must be a positive integer, got {envs_per_robot!r}")
    state, cfg = load_policy_checkpoint(checkpoint, device)
    names = robots or list(cfg.env.robots)
    overrides: dict[str, Any] = {} if seed is None else {"seed": seed}
    if phase_coupling is not None or coupling_gait is not None:
        cpg = cfg.env.cpg  # CpgConfig checks the values
        overrides["cpg"] = dataclasses.replace(
            cpg,
            phase_coupling=cpg.phase_coupling if phase_coupling is None else phase_coupling,
            coupling_gait=cpg.coupling_gait if coupling_gait is None else coupling_gait,
        )
    if start_in_gait:
        overrides["reset"] = dataclasses.replace(cfg.env.reset, start_in_gait=True)
    env_cfg = evaluation_env_config(cfg.env, names, envs_per_robot, device, **overrides)
    env = resolve_env_factory(env_factory)(env_cfg)
    obs = env.get_observations()
    actor = build_actor(state, obs, env.num_actions, device, source=str(checkpoint))
    steps = max(1, round(seconds / env_cfg.control_dt))
    measured = [key for key, _, _ in COLUMNS if key != "forward_velocity_sd"]  # the sd is over envs, below
    sums = {key: torch.zeros(env.num_envs, dtype=torch.float64, device=device) for key in measured}
    with torch.inference_mode():
        for _ in range(steps):
            obs, _, _, _ = env.step(actor(obs))
            m = env.metrics()
            sums["forward_velocity"] += m["forward_velocity"]
            sums["tilt_deg"] += torch.rad2deg(m["tilt"])
            sums["heading_change_deg"] += torch.rad2deg(m["yaw_since_reset"].abs())
            sums["falls"] += m["fell"].double()
            sums["cpg_frequency"] += m["cpg_frequency"].mean(dim=-1)
            sums["cpg_amplitude"] += m["cpg_amplitude"].mean(dim=-1)
            for key in HEADING_FRAME_KEYS:
                if key in m:  # the project's env measures them; a test env may not
                    sums.setdefault(key, torch.zeros_like(sums["falls"]))
                    sums[key] += m[key]
    env_robot = env.env_robot.to(device)
    rows = []
    for index, name in enumerate(env.robot_names):
        mask = env_robot == index
        row: dict[str, Any] = {"robot": name}
        for key in sums:
            total = sums[key][mask].sum().item()
            row[key] = round(total) if key == "falls" else total / (steps * int(mask.sum()))
        per_env = sums["forward_velocity"][mask] / steps
        row["forward_velocity_sd"] = per_env.std(correction=0).item()
        rows.append(row)
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a text table, one line per robot."""
    width = max([14, *(len(str(row["robot"])) for row in rows)])  # a robot given by its file's path is long
    lines = [f"{'robot':{width}s}" + "".join(f" {header:>{len(fmt.format(0))}s}" for _, header, fmt in COLUMNS)]
    for row in rows:
        lines.append(f"{row['robot']:{width}s}" + "".join(f" {fmt.format(row[key])}" for key, _, fmt in COLUMNS))
    return "\n".join(lines)
