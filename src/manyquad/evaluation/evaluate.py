"""``manyquad eval``: run a policy on one env per robot, record every step, write reports and figures."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manyquad.evaluation.metrics import robot_masses, summarize
from manyquad.evaluation.policy_env import PolicyEnv, make_policy_env, run_policy
from manyquad.evaluation.recorder import Recording, RolloutRecorder
from manyquad.evaluation.smooth_goal import with_smooth_goal


@dataclass
class Evaluation:
    """A recorded rollout and its per-robot summaries."""

    recording: Recording
    rows: list[dict[str, Any]]
    masses: dict[str, float]


def record_rollout(policy_env: PolicyEnv, seconds: float) -> Recording:
    """Run the policy for ``seconds`` of simulated time on a fresh env and record every control step."""
    recorder = RolloutRecorder(policy_env.env)
    steps = max(1, round(seconds / policy_env.env_config.control_dt))
    run_policy(policy_env, steps, after_step=lambda _, action: recorder.record(action))
    return recorder.finish()


def evaluate(policy_env: PolicyEnv, seconds: float, warmup_s: float = 0.0) -> Evaluation:
    """Record a rollout and summarize it per robot (:mod:`manyquad.evaluation.metrics`)."""
    rec = record_rollout(policy_env, seconds)
    masses = robot_masses(policy_env.env)
    return Evaluation(recording=rec, rows=summarize(rec, masses, warmup_s=warmup_s), masses=masses)


def evaluate_checkpoint(
    checkpoint: str | Path,
    robots: Sequence[str] | None = None,
    *,
    seconds: float = 20.0,
    warmup_s: float = 0.0,
    out_dir: str | Path | None = None,
    device: str = "cpu",
    envs_per_robot: int = 8,
) -> tuple[Evaluation, list[Path]]:
    """The ``eval`` command: evaluate ``envs_per_robot`` envs of each robot (each from its own initial condition;
    the figures show the first), mark each row with the smooth-CPG goal (``smooth_goal``) and, with ``out_dir``,
    write the reports and figures there (their paths)."""
    policy_env = make_policy_env(checkpoint, robots, device=device, envs_per_robot=envs_per_robot)
    result = evaluate(policy_env, seconds, warmup_s)
    result.rows = with_smooth_goal(result.rows)
    paths: list[Path] = []
    if out_dir is not None:
        from manyquad.evaluation.figures import write_figures
        from manyquad.evaluation.report import EVAL_COLUMNS, write_reports

        figures = write_figures(result.recording, out_dir)
        meta = {"checkpoint": str(checkpoint), "seconds": seconds, "warmup_s": warmup_s, "device": device}
        paths = [*write_reports(out_dir, result.rows, meta, [str(p) for p in figures], EVAL_COLUMNS), *figures]
    return result, paths
