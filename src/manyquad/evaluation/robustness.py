"""How a policy copes with the world's surprises: each robot under one perturbation at a time, at fixed levels.

A *sweep* varies one term of ``EnvConfig.perturbations`` (``manyquad.envs.perturbation_config``) over its levels,
every other term at its default; each level is one rollout of every robot (``envs_per_robot`` envs each, the
policy's mean action). A policy that takes velocity commands holds ``command`` (default 1 m/s forward, the paper's
hardware speed); one that does not walks as it was trained.

Per robot and level: ``survival`` (the share of envs that never fell), ``falls``, ``pushes`` (pushes dealt, in the
push sweep) and ``falls_per_push``, ``forward_velocity`` [m/s] (heading frame), ``tracking_error`` [m/s] (a commanded
policy: the mean of ``|command_xy - v_xy|``) and ``error_ratio``, that error over the robot's error at the sweep's
nominal level (the unperturbed world; for the noise sweep, no noise; the push direction sweep has none: its every
level pushes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from manyquad.envs.perturbation_config import PerturbationConfig
from manyquad.evaluation.policy_env import PolicyEnv, make_policy_env
from manyquad.evaluation.progress import Progress, RolloutProgress

Command = tuple[float, float, float]

NOISE_REFERENCE: dict[str, float] = {
    "projected_gravity_b": 0.05,
    "root_lin_vel_b": 0.1,
    "root_ang_vel_b": 0.2,
    "foot_pos_b": 0.01,
}
"""Observation noise of level 1 in the noise sweep, per block (uniform, in the block's units as observed): the
levels legged-robot training commonly uses for an IMU's gravity [-] and rates [rad/s], a velocity estimate [m/s]
and foot positions from joint encoders and kinematics [m]. The CPG states and the previous action are the
controller's own and exact."""


@dataclass(frozen=True)
class Sweep:
    """One perturbation term over levels; ``nominal`` is the level of the unperturbed world."""

    name: str
    label: str
    """The axis label of its figure, with the unit."""
    levels: tuple[float, ...]
    nominal: float | None
    """The level of the unperturbed world, the error ratio's reference; None: no level is (no ratio)."""
    fields: Callable[[float], dict[str, Any]]
    """A level's ``PerturbationConfig`` fields."""

    def perturbations(self, level: float) -> PerturbationConfig:
        return PerturbationConfig(**self.fields(level))


SWEEPS: dict[str, Sweep] = {
    sweep.name: sweep
    for sweep in (
        Sweep(
            "push",
            "push: change of the base's horizontal velocity [m/s], every 2-3 s in a random direction",
            (0.0, 0.5, 1.0, 1.5),
            0.0,
            lambda x: {"push_velocity": [x, x], "push_interval_s": [2.0, 3.0]} if x > 0.0 else {},
        ),
        Sweep(
            "push_direction",
            "direction of a 1 m/s push from the base's heading [deg] (90: to its left), every 2-3 s",
            (0.0, 90.0, 180.0, 270.0),
            None,
            lambda x: {"push_velocity": [1.0, 1.0], "push_direction_deg": [x, x], "push_interval_s": [2.0, 3.0]},
        ),
        Sweep(
            "friction",
            "ground and foot friction coefficient [-]",
            (0.4, 0.6, 0.8, 1.0, 1.2),
            1.0,
            lambda x: {"friction": [x, x]},
        ),
        Sweep(
            "payload",
            "mass added to the base [fraction of the base's mass]",
            (0.0, 0.1, 0.2, 0.3),
            0.0,
            lambda x: {"base_mass_fraction": [x, x]},
        ),
        Sweep(
            "latency",
            "action latency [control steps of 10 ms]",
            (0.0, 1.0, 2.0),
            0.0,
            lambda x: {"action_latency_steps": [round(x), round(x)]},
        ),
        Sweep(
            "motor_strength",
            "motor strength [factor on every joint torque and its limit]",
            (0.8, 0.9, 1.0, 1.1, 1.2),
            1.0,
            lambda x: {"motor_strength": [x, x]},
        ),
        Sweep(
            "observation_noise",
            "observation noise [multiple of the reference levels]",
            (0.0, 1.0, 2.0),
            0.0,
            lambda x: {"observation_noise": {block: x * s for block, s in NOISE_REFERENCE.items()}} if x > 0.0 else {},
        ),
    )
}
"""The sweeps by name, in the report's order."""

DEFAULT_COMMAND: Command = (1.0, 0.0, 0.0)


def check_sweeps(names: Sequence[str]) -> list[Sweep]:
    """The named sweeps; ``ValueError`` naming an unknown one."""
    unknown = [name for name in names if name not in SWEEPS]
    if unknown:
        raise ValueError(f"no sweep {unknown[0]!r} (sweeps: {', '.join(SWEEPS)})")
    return [SWEEPS[name] for name in names]


def robustness(
    checkpoint: str | Path,
    sweeps: Sequence[str] = tuple(SWEEPS),
    robots: Sequence[str] | None = None,
    *,
    seconds: float = 10.0,
    envs_per_robot: int = 4,
    command: Command = DEFAULT_COMMAND,
    device: str = "cpu",
    seed: int = 0,
    progress: Progress | None = None,
) -> list[dict[str, Any]]:
    """Rows of every sweep's every level, per robot (module docstring), for ``checkpoint``'s policy."""
    rows = []
    for sweep in check_sweeps(sweeps):
        rows_of_sweep = []
        for level in sweep.levels:
            policy_env = make_policy_env(
                checkpoint,
                robots,
                device=device,
                envs_per_robot=envs_per_robot,
                seed=seed,
                perturbations=sweep.perturbations(level),
            )
            label = f"{sweep.name} {level:g}"
            for row in _rollout_rows(policy_env, seconds, command, progress, label):
                rows_of_sweep.append({"sweep": sweep.name, "level": float(level), **row})
        _add_error_ratio(rows_of_sweep, sweep.nominal)
        rows.extend(rows_of_sweep)
    return rows


def _rollout_rows(
    policy_env: PolicyEnv, seconds: float, command: Command, progress: Progress | None, label: str
) -> list[dict[str, Any]]:
    """Run the policy for ``seconds``; one row per robot."""
    env, actor = policy_env.env, policy_env.actor
    commanded = bool(policy_env.env_config.commands.enabled)
    steps = max(1, round(seconds / policy_env.env_config.control_dt))
    n = env.num_envs
    target = torch.as_tensor(command, dtype=torch.float32, device=env.device)
    if commanded:
        env.set_command(target)
    velocity = torch.zeros(n, 2, device=env.device)
    error = torch.zeros(n, device=env.device)
    falls = torch.zeros(n, device=env.device)
    pushes = torch.zeros(n, device=env.device)
    report = RolloutProgress(progress, label, steps, n, float(policy_env.env_config.control_dt), every_s=5.0)
    obs = env.get_observations()
    with torch.inference_mode():
        for i in range(steps):
            report.step(i)
            obs, _, _, _ = env.step(actor(obs))
            m = env.metrics()
            velocity += m["lin_vel_h"]
            error += torch.linalg.norm(target[:2] - m["lin_vel_h"], dim=1)
            falls += m["fell"].float()
            pushes += (env.push_velocity.norm(dim=1) > 0.0).float()
    robot_of_env = env.env_robot.cpu().numpy()
    velocity, error = velocity.cpu().numpy() / steps, error.cpu().numpy() / steps
    falls_np, pushes_np = falls.cpu().numpy(), pushes.cpu().numpy()
    rows = []
    for index, name in enumerate(env.robot_names):
        mask = robot_of_env == index
        dealt = int(pushes_np[mask].sum())
        rows.append(
            {
                "robot": name,
                "envs": int(mask.sum()),
                "seconds": steps * float(policy_env.env_config.control_dt),
                "survival": float(np.mean(falls_np[mask] == 0)),
                "falls": int(falls_np[mask].sum()),
                "pushes": dealt,
                "falls_per_push": float(falls_np[mask].sum()) / dealt if dealt else None,
                "forward_velocity": float(velocity[mask, 0].mean()),
                "tracking_error": float(error[mask].mean()) if commanded else None,
            }
        )
    return rows


def _add_error_ratio(rows: list[dict[str, Any]], nominal: float | None) -> None:
    """Each row's tracking error over its robot's at the nominal level (None without commands or a nominal row)."""
    base = {row["robot"]: row["tracking_error"] for row in rows if row["level"] == nominal}
    for row in rows:
        reference = base.get(row["robot"])
        row["error_ratio"] = (
            row["tracking_error"] / reference if row["tracking_error"] is not None and reference else None
        )


def sweep_summary(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per sweep and level, over the robots: the worst survival (and its robot), the mean survival, the falls and
    pushes summed, and the largest error ratio."""
    summary = []
    for key in dict.fromkeys((row["sweep"], row["level"]) for row in rows):
        mine = [row for row in rows if (row["sweep"], row["level"]) == key]
        worst = min(mine, key=lambda row: row["survival"])
        ratios = [row["error_ratio"] for row in mine if row["error_ratio"] is not None]
        pushes = sum(row["pushes"] for row in mine)
        falls = sum(row["falls"] for row in mine)
        summary.append(
            {
                "sweep": key[0],
                "level": key[1],
                "robots": len(mine),
                "min_survival": worst["survival"],
                "worst_robot": worst["robot"] if worst["survival"] < 1.0 else "-",
                "mean_survival": float(np.mean([row["survival"] for row in mine])),
                "falls": falls,
                "pushes": pushes,
                "falls_per_push": falls / pushes if pushes else None,
                "mean_velocity": float(np.mean([row["forward_velocity"] for row in mine])),
                "max_error_ratio": max(ratios) if ratios else None,
            }
        )
    return summary


def robustness_report(
    checkpoint: str | Path,
    baseline: str | Path | None = None,
    *,
    sweeps: Sequence[str] = tuple(SWEEPS),
    jobs: int = 1,
    **kwargs: Any,
) -> list[dict[str, Any]]:
    """:func:`robustness`'s rows of ``checkpoint`` (``policy = "policy"``) and, with ``baseline``, the same sweeps
    of that policy on the same robots and seeds (``policy = "baseline"``). ``jobs`` > 1 runs the (policy, sweep)
    pairs in that many processes: the same rows in the same order (every rollout is seeded on its own), in about
    1 / ``jobs`` of the time on as many cores."""
    policies = [("policy", checkpoint)] + ([("baseline", baseline)] if baseline is not None else [])
    work = [(label, path, sweep) for label, path in policies for sweep in sweeps]
    if jobs <= 1:
        parts = [_labelled_rows(*item, kwargs) for item in work]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # Each worker builds its own envs; spawn, not fork: Warp and torch hold threads and device state.
        kwargs = {**kwargs, "progress": _print_progress}
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            parts = list(pool.map(_labelled_rows, *zip(*work, strict=True), [kwargs] * len(work)))
    return [row for part in parts for row in part]


def _labelled_rows(label: str, checkpoint: str | Path, sweep: str, kwargs: dict[str, Any]) -> list[dict[str, Any]]:
    """One policy's rows of one sweep, each marked with the policy's label."""
    import warp as wp

    torch.set_num_threads(1)  # a worker per core
    wp.config.log_level = wp.LOG_WARNING  # as the command's own process: no banner, no module loads on stdout
    return [{"policy": label, **row} for row in robustness(checkpoint, [sweep], **kwargs)]


def _print_progress(line: str) -> None:
    """A worker's progress line, on standard error (picklable, unlike a closure)."""
    import sys

    print(line, file=sys.stderr, flush=True)


def robustness_figure(rows: Sequence[dict[str, Any]], sweep: str, path: str | Path, title: str = "") -> Path:
    """One sweep: each robot's survival against the level (thin lines, the policy's), the mean over the robots per
    policy (bold; the baseline's dashed), and the tracking error (or, without commands, the forward velocity) as the
    mean over the robots with its range; a PNG (or the suffix's format) at ``path``."""
    from manyquad.plotting import pyplot, save_figure

    mine = [row for row in rows if row["sweep"] == sweep]
    if not mine:
        raise ValueError(f"no rows of sweep {sweep!r}")
    plt = pyplot()
    fig, (ax_s, ax_e) = plt.subplots(1, 2, figsize=(12, 4.5))
    commanded = any(row["tracking_error"] is not None for row in mine)
    key, ylabel = ("tracking_error", "tracking error [m/s]") if commanded else ("forward_velocity", "v_x [m/s]")
    for policy, style in (("policy", "-"), ("baseline", "--")):
        ours = [row for row in mine if row["policy"] == policy]
        if not ours:
            continue
        levels = sorted({row["level"] for row in ours})
        robots = list(dict.fromkeys(row["robot"] for row in ours))
        table = {(row["robot"], row["level"]): row for row in ours}
        survival = np.array([[table[r, x]["survival"] for x in levels] for r in robots])
        value = np.array([[table[r, x][key] or 0.0 for x in levels] for r in robots])
        if policy == "policy":
            for i, robot in enumerate(robots):
                ax_s.plot(levels, survival[i], lw=0.8, alpha=0.5, label=robot)
        ax_s.plot(levels, survival.mean(axis=0), style, color="k", lw=2.5, label=f"{policy}: mean")
        line = ax_e.plot(levels, value.mean(axis=0), style, marker="o", lw=2, label=f"{policy}: mean over robots")
        ax_e.fill_between(levels, value.min(axis=0), value.max(axis=0), color=line[0].get_color(), alpha=0.15)
    label = SWEEPS[sweep].label if sweep in SWEEPS else sweep
    ax_s.set(xlabel=label, ylabel="survival (share of envs without a fall)", ylim=(-0.02, 1.02))
    ax_e.set(xlabel=label, ylabel=f"{ylabel} (band: range over robots)")
    for ax in (ax_s, ax_e):
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize=6, ncol=3, loc="lower left")
    ax_e.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
