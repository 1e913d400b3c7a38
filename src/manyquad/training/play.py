"""Run a trained policy deterministically (the actor's mean, through its observation normalizer) and measure it."""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path
from typing import Any

import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_class

from manyquad.envs.config import EnvConfig
from manyquad.errors import CheckpointError
from manyquad.kernels.env_step import OBS_VERSION
from manyquad.training.config import TrainConfig, config_from_dict
from manyquad.training.env_factory import resolve_env_factory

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


def read_checkpoint(path: str | Path, device: str = "cpu") -> dict[str, Any]:
    """The dict a torch checkpoint file holds; :class:`CheckpointError` naming the file if it is missing, empty,
    truncated or not a torch file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: empty file, not a checkpoint")
    try:
        state = torch.load(path, map_location=device, weights_only=False)
    except (EOFError, OSError, RuntimeError, pickle.UnpicklingError, ValueError, AttributeError, ImportError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path}: unreadable checkpoint (truncated or not a torch file: {first})") from exc
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: not a checkpoint (holds a {type(state).__name__}, not a dict)")
    return state


def load_policy_checkpoint(path: str | Path, device: str) -> tuple[dict[str, Any], TrainConfig]:
    """A checkpoint written by ``manyquad train`` and the typed config stored in it."""
    state = read_checkpoint(path, device)
    infos = state.get("infos") or {}
    if "train_config" not in infos or "rsl_rl_cfg" not in infos or "actor_state_dict" not in state:
        raise CheckpointError(f"{path}: not a manyquad checkpoint (no actor, train_config or rsl_rl_cfg in it)")
    if infos.get("obs_version") != OBS_VERSION:
        raise CheckpointError(
            f"{path}: trained on observation version {infos.get('obs_version')}, this env writes version "
            f"{OBS_VERSION} (manyquad.kernels.env_step.OBS_VERSION): retrain, or use the matching manyquad"
        )
    return state, config_from_dict(infos["train_config"], source=f"{Path(path).name}: infos.train_config")


def evaluation_env_config(
    cfg: EnvConfig, robots: list[str], envs_per_robot: int, device: str, **overrides: Any
) -> EnvConfig:
    """A trained policy's env config for evaluation: ``envs_per_robot`` envs of each robot on ``device``, every
    episode the full length (training may spread its time-outs: ``ResetConfig.spread_time_outs``)."""
    reset = dataclasses.replace(cfg.reset, spread_time_outs=False)
    return dataclasses.replace(
        cfg, robots=dict.fromkeys(robots, envs_per_robot), device=device, **{"reset": reset, **overrides}
    )


def build_actor(
    state: dict[str, Any], obs: Any, num_actions: int, device: str, source: str = "the checkpoint"
) -> MLPModel:
    """The checkpoint's actor (MLP, Gaussian head, observation normalizer), in eval mode; :class:`CheckpointError`
    if the checkpoint was trained on another observation or action size than the env gives."""
    check_policy_fits(state["infos"], int(obs["policy"].shape[-1]), num_actions, source)
    rsl_cfg = state["infos"]["rsl_rl_cfg"]
    actor_class, actor_cfg = resolve_class(rsl_cfg["actor"])
    actor = actor_class(obs, rsl_cfg["obs_groups"], "actor", num_actions, **actor_cfg).to(device)
    actor.load_state_dict(state["actor_state_dict"])
    return actor.eval()


def play(
    checkpoint: str | Path,
    *,
    robots: list[str] | None = None,
    seconds: float = 20.0,
    device: str = "cpu",
    env_factory: str | None = None,
    envs_per_robot: int = 8,
) -> list[dict[str, Any]]:
    """Run the policy for ``seconds`` of simulated time on ``envs_per_robot`` envs per robot (each from its own
    random initial condition); one row of statistics per robot, means over its envs.

    Rows: ``robot``, mean ``forward_velocity`` [m/s], ``forward_velocity_sd`` (the spread of the envs' mean
    forward velocities [m/s]; 0 for one env), mean ``tilt_deg`` [deg], mean ``heading_change_deg`` (the
    absolute yaw turned since the episode's reset [deg]: how far the robot strays from walking along x), ``falls``
    (count), mean ``cpg_frequency`` [Hz] and mean ``cpg_amplitude`` (r) over the four legs. ``robots=None``: the
    robots the policy was trained on (any library robot may be named, e.g. the held-out ones).
    """
    if not isinstance(envs_per_robot, int) or envs_per_robot < 1:
        raise ValueError(f"envs per robot must be a positive integer, got {envs_per_robot!r}")
    state, cfg = load_policy_checkpoint(checkpoint, device)
    names = robots or list(cfg.env.robots)
    env_cfg = evaluation_env_config(cfg.env, names, envs_per_robot, device)
    env = resolve_env_factory(env_factory)(env_cfg)
    obs = env.get_observations()
    actor = build_actor(state, obs, env.num_actions, device, source=str(checkpoint))
    steps = max(1, round(seconds / env_cfg.control_dt))
    sums = {key: torch.zeros(env.num_envs, dtype=torch.float64, device=device) for key, _, _ in COLUMNS}
    del sums["forward_velocity_sd"]  # a spread over envs, computed below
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


def check_policy_fits(infos: dict[str, Any], obs_size: int, num_actions: int, source: str = "the checkpoint") -> None:
    """:class:`CheckpointError` unless a checkpoint's ``infos`` record the env's observation and action sizes."""
    trained = int((infos.get("obs_dims") or {}).get("policy", obs_size))
    actions = int(infos.get("num_actions", num_actions))
    if trained != obs_size or actions != num_actions:
        heading = " (observe_heading adds 2)" if abs(trained - obs_size) == 2 else ""
        raise CheckpointError(
            f"{source}: trained on {trained} observations and {actions} actions, this env gives {obs_size} and "
            f"{num_actions}{heading}"
        )


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a text table, one line per robot."""
    lines = [f"{'robot':14s}" + "".join(f" {header:>{len(fmt.format(0))}s}" for _, header, fmt in COLUMNS)]
    for row in rows:
        lines.append(f"{row['robot']:14s}" + "".join(f" {fmt.format(row[key])}" for key, _, fmt in COLUMNS))
    return "\n".join(lines)
