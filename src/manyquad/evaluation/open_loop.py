"""The CPG without a policy: each robot under constant CPG commands, a grid of amplitude x frequency.

Every env of a robot holds one cell of the grid: the same raw amplitude action and frequency action on all four legs
for the whole rollout (with steering, every stride points forward), from the config's reset. A row per robot and
cell gives the mean forward velocity after a warm-up, its spread over the cell's envs, falls and tilt.

Why: a smooth policy (the smooth-CPG goal) holds its CPG commands nearly constant over a stride. The grid shows which
constant commands walk a robot forward from rest, and which robot no constant command walks: there a policy can only
get forward by changing its commands within the stride, the bang-bang the smooth goal rules out, and a policy that has
not found that yet earns nothing on the robot (the total reward is clipped at 0,
``RewardConfig.only_positive_total``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

from manyquad.control.constants import F_MAX_HZ, LEG_COUNT, MU_MAX, MU_MIN
from manyquad.control.numpy_control import map_unit_interval
from manyquad.envs.config import EnvConfig
from manyquad.evaluation.progress import RolloutProgress
from manyquad.kernels.action_layout import action_layout, block_offset
from manyquad.policy.env_factory import resolve_env_factory
from manyquad.policy.policy_file import evaluation_env_config


def command_levels(count: int) -> np.ndarray:
    """``count`` raw action values evenly over [-1, 1] (both ends included), ``count >= 2``."""
    if not isinstance(count, int) or count < 2:
        raise ValueError(f"levels must be an integer >= 2 (the grid spans [-1, 1]), got {count!r}")
    return np.linspace(-1.0, 1.0, count)


def amplitude_of_action(action: float) -> float:
    """The amplitude command mu a raw action maps to (``cpg.action_to_cpg_command``), in float64."""
    return float(map_unit_interval(np.asarray(action, dtype=np.float64), MU_MIN, MU_MAX))


def frequency_of_action(action: float, f_min_hz: float, f_max_hz: float = F_MAX_HZ) -> float:
    """The frequency command [Hz] a raw action maps to, with the config's lowest frequency ``f_min_hz`` and the
    robot's highest ``f_max_hz`` (``EnvConfig.frequency_max_hz``)."""
    return float(map_unit_interval(np.asarray(action, dtype=np.float64), f_min_hz, f_max_hz))


def open_loop_grid(
    env_config: EnvConfig,
    robots: Sequence[str],
    *,
    levels: int = 5,
    envs_per_cell: int = 2,
    seconds: float = 5.0,
    warmup_s: float = 1.0,
    device: str = "cpu",
    env_factory: str | Callable[[EnvConfig], Any] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Every robot of ``robots`` under each of ``levels x levels`` constant commands, ``envs_per_cell`` envs each.

    Rows (robot-major, then amplitude, then frequency): ``robot``, ``amplitude_action`` and ``frequency_action``
    (raw, in [-1, 1]), ``amplitude_mu`` and ``frequency_hz`` (what the CPG is commanded), ``forward_velocity``
    [m/s] (mean over the cell's envs and the steps after ``warmup_s``), ``forward_velocity_sd`` (the spread of the
    envs' means), ``falls`` (count over the whole rollout; a fall resets the env, which then rises again under the
    same command) and ``tilt_deg`` (mean after the warm-up). ``env_config``: the env's settings (a training config's
    ``env``: its CPG filters, coupling and PD apply; a commanded config still draws its commands, and one that stands
    on a zero command, ``CpgConfig.stand_on_zero_command``, runs f from 0 there, not the row's). ``env_factory``: a
    ``module:callable`` name or a callable taking the EnvConfig (default: the project's env). ``progress``: called
    with a line (simulated time, env steps/s, ETA) about every simulated second.
    """
    if not robots:
        raise ValueError("name at least one robot")
    if not isinstance(envs_per_cell, int) or envs_per_cell < 1:
        raise ValueError(f"envs per cell must be a positive integer, got {envs_per_cell!r}")
    if not 0.0 <= warmup_s < seconds:
        raise ValueError(f"the warm-up ({warmup_s:g} s) must be in [0, seconds = {seconds:g} s)")
    values = command_levels(levels)
    grid = [(a, f) for a in values for f in values]
    cfg = evaluation_env_config(env_config, list(robots), len(grid) * envs_per_cell, device)
    env = resolve_env_factory(env_factory)(cfg)
    env.get_observations()
    env_robot = env.env_robot.to(device)
    cell = _cell_of_env(env_robot, envs_per_cell)
    action = _grid_actions(grid, cell, env.num_actions, cfg.steering, device)
    steps = max(1, round(seconds / cfg.control_dt))
    warm = min(steps - 1, round(warmup_s / cfg.control_dt))
    velocity = torch.zeros(env.num_envs, dtype=torch.float64, device=device)
    tilt = torch.zeros_like(velocity)
    falls = torch.zeros_like(velocity)
    report = RolloutProgress(progress, "open-loop", steps, env.num_envs, cfg.control_dt, every_s=1.0)
    with torch.inference_mode():
        for step in range(steps):
            report.step(step)
            env.step(action)
            m = env.metrics()
            falls += m["fell"].double()
            if step >= warm:
                velocity += m["forward_velocity"]
                tilt += torch.rad2deg(m["tilt"])
    velocity /= steps - warm
    tilt /= steps - warm
    rows = []
    for index, name in enumerate(env.robot_names):
        f_max_hz = cfg.frequency_max_hz.get(name, F_MAX_HZ)
        for c, (a_amp, a_freq) in enumerate(grid):
            mask = (env_robot == index) & (cell == c)
            rows.append(
                {
                    "robot": name,
                    "amplitude_action": float(a_amp),
                    "frequency_action": float(a_freq),
                    "amplitude_mu": amplitude_of_action(a_amp),
                    "frequency_hz": frequency_of_action(a_freq, cfg.cpg.frequency_min_hz, f_max_hz),
                    "forward_velocity": velocity[mask].mean().item(),
                    "forward_velocity_sd": velocity[mask].std(correction=0).item(),
                    "falls": round(falls[mask].sum().item()),
                    "tilt_deg": tilt[mask].mean().item(),
                }
            )
    return rows


def _cell_of_env(env_robot: torch.Tensor, envs_per_cell: int) -> torch.Tensor:
    """The grid cell of each env: its index among its robot's envs (which the env may interleave with other
    robots'), divided by ``envs_per_cell``."""
    local = torch.zeros_like(env_robot)
    for index in env_robot.unique():
        mask = env_robot == index
        local[mask] = torch.arange(int(mask.sum()), device=env_robot.device)
    return local // envs_per_cell


def _grid_actions(
    grid: list[tuple[float, float]], cell: torch.Tensor, num_actions: int, steering: bool, device: str
) -> torch.Tensor:
    """The raw action of every env: its cell's amplitude and frequency on all legs, strides forward."""
    layout = action_layout(steering)
    action = torch.zeros(cell.numel(), num_actions, device=device)
    values = torch.tensor(grid, dtype=torch.float32, device=device)[cell]
    a, f = block_offset(layout, "amplitude"), block_offset(layout, "frequency")
    action[:, a : a + LEG_COUNT] = values[:, :1]
    action[:, f : f + LEG_COUNT] = values[:, 1:]
    if steering:
        x = block_offset(layout, "stride_x")
        action[:, x : x + LEG_COUNT] = 1.0  # the paper's forward stride
    return action


def forward_cells(rows: Sequence[dict[str, Any]], robot: str, *, min_velocity: float = 0.1) -> list[dict[str, Any]]:
    """The cells of ``robot`` that walk forward: mean velocity at least ``min_velocity`` [m/s] and no fall."""
    return [r for r in rows if r["robot"] == robot and r["forward_velocity"] >= min_velocity and r["falls"] == 0]


def summary_rows(rows: Sequence[dict[str, Any]], *, min_velocity: float = 0.1) -> list[dict[str, Any]]:
    """Per robot: the best cell (fastest without a fall, or fastest at all if every cell falls) and how many cells
    walk forward (:func:`forward_cells`)."""
    out = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        mine = [r for r in rows if r["robot"] == robot]
        standing = [r for r in mine if r["falls"] == 0] or mine
        best = max(standing, key=lambda r: r["forward_velocity"])
        out.append(
            {
                "robot": robot,
                "cells": len(mine),
                "forward_cells": len(forward_cells(mine, robot, min_velocity=min_velocity)),
                "best_forward_velocity": best["forward_velocity"],
                "best_amplitude_mu": best["amplitude_mu"],
                "best_frequency_hz": best["frequency_hz"],
                "best_falls": best["falls"],
                "falls": sum(r["falls"] for r in mine),
            }
        )
    return out
