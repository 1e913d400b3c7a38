"""A training run: its folder, its resolved config, the env and the runner, a fresh start or a resume."""

from __future__ import annotations

import copy
import datetime
import json
import time
from pathlib import Path
from typing import Any

import torch

from manyquad.errors import CheckpointError
from manyquad.files import atomic_write
from manyquad.kernels.env_step import OBS_VERSION
from manyquad.policy.config import ConfigError, TrainConfig, config_from_dict
from manyquad.policy.env_factory import resolve_env_factory
from manyquad.policy.phases import phase_start_iterations, phase_values
from manyquad.policy.policy_file import check_networks_fit, check_policy_fits, load_policy_checkpoint, read_checkpoint
from manyquad.training import distributed
from manyquad.training.checkpoint import (
    latest_checkpoint,
    list_checkpoints,
    remove_partial_files,
)
from manyquad.training.critic_warmup import warm_up_critic_first
from manyquad.training.interrupt import stop_requests
from manyquad.training.rsl_rl_cfg import rsl_rl_train_cfg
from manyquad.training.runner import ManyQuadRunner

RESOLVED_CONFIG = "config.json"
"""The run's resolved config: the typed config, the rsl-rl dict and derived sizes (read back by ``--resume``)."""


def default_run_dir(cfg: TrainConfig, root: str | Path = "runs") -> Path:
    """``runs/<config name>-<YYYYmmdd-HHMMSS>``."""
    return Path(root) / f"{cfg.name}-{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}"


def load_run_config(run_dir: str | Path) -> TrainConfig:
    """The typed config a run was started with (its ``config.json``)."""
    path = Path(run_dir) / RESOLVED_CONFIG
    if not path.exists():
        raise FileNotFoundError(f"{run_dir}: no {RESOLVED_CONFIG}: not a run folder")
    try:
        saved = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("train_config"), dict):
        raise ConfigError(f"{path}: no train_config table (not a manyquad run's config.json)")
    return config_from_dict(saved["train_config"], source=str(path))


def resumable_checkpoint(run_dir: Path) -> tuple[Path, dict[str, Any]]:
    """The newest checkpoint of a run that can be read, and what it holds; newer unreadable ones are skipped, with
    a line each (a file damaged after it was written, say). :class:`CheckpointError` if there is none."""
    if not run_dir.is_dir():
        raise CheckpointError(f"{run_dir}: no such run folder")
    candidates = list_checkpoints(run_dir)[::-1]  # newest first; the latest pointer names one of them
    if not candidates:
        raise CheckpointError(f"{run_dir}: no checkpoint to resume from (model_<n>.pt)")
    for path in candidates:
        try:
            return path, read_checkpoint(path)
        except CheckpointError as exc:
            print(f"skipped {path.name}: {exc}", flush=True)
    raise CheckpointError(f"{run_dir}: none of its {len(candidates)} checkpoints can be read")


def train(
    cfg: TrainConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    max_iterations: int | None = None,
    env_factory: str | None = None,
    verbose: bool = False,
    time_limit_s: float | None = None,
    check_sync: bool = False,
    init_from: str | Path | None = None,
    critic_warmup_iterations: int = 0,
) -> ManyQuadRunner:
    """Train ``cfg`` in ``run_dir``; return the runner (its ``iterations_done`` is where the run stopped).

    A new run makes ``max_iterations`` iterations (default: the config's). ``resume=True`` restores the run's last
    complete checkpoint and makes ``max_iterations`` more, or continues to the config's total.
    ``time_limit_s``: stop (checkpointed) at the first iteration boundary this many seconds after the start.
    Under ``torchrun`` each rank runs its share of ``cfg``'s envs (``distributed.rank_config``); ``check_sync``
    verifies after every update that all ranks hold the same parameters. ``init_from``: a new run starts from this
    checkpoint's (a run's ``model_<n>.pt`` or a committed policy) weights: fine-tuning, e.g. under a changed reward;
    its first ``critic_warmup_iterations`` updates train the critic only (``critic_warmup``: for a file without one).
    """
    ctx = distributed.context_from_env()
    full_cfg, cfg = cfg, distributed.rank_config(cfg, ctx)
    started = time.monotonic()
    run_dir = Path(run_dir)
    if resume and init_from is not None:
        raise ValueError("init_from starts a new run from another policy's weights; a resumed run continues its own")
    if critic_warmup_iterations and init_from is None:
        raise ValueError("critic_warmup_iterations is for a run started from init_from")
    train_cfg = rsl_rl_train_cfg(cfg)
    start_state = None
    if init_from is not None:  # checked against the run before anything is built or written
        start_state = load_policy_checkpoint(init_from, cfg.env.device)[0]
        check_networks_fit(start_state["infos"], train_cfg, str(init_from))
        if env_factory is None:  # the project's env: its sizes follow from the config
            check_policy_fits(start_state["infos"], cfg.env.actor_observation_size, cfg.env.action_size, str(init_from))
    checkpoint, saved = _prepare_run_dir(run_dir, resume)
    torch.manual_seed(cfg.env.seed)
    if cfg.env.device.startswith("cuda"):
        torch.set_float32_matmul_precision("high" if cfg.runner.tf32 else "highest")
    env = resolve_env_factory(env_factory)(cfg.env)
    env_built = time.monotonic()
    obs = env.get_observations()
    if checkpoint is not None:
        check_policy_fits(saved["infos"], int(obs["policy"].shape[-1]), int(env.num_actions), str(checkpoint))
    infos = _run_infos(full_cfg, train_cfg, env, obs, init_from, critic_warmup_iterations)
    if not resume and ctx.is_main:
        _write_resolved_config(run_dir, full_cfg, infos)
    runner = ManyQuadRunner(
        env,
        train_cfg,
        run_dir,
        device=cfg.env.device,
        save_interval=cfg.runner.save_interval,
        infos=infos,
        robot_names=list(env.robot_names),
        verbose=verbose,
        check_sync=check_sync,
        phases=phase_values(tuple(cfg.phases), cfg.ppo.entropy_coef, cfg.env.reward),
        phase_starts=phase_start_iterations(tuple(cfg.phases), full_cfg.max_iterations),
    )
    if start_state is not None:
        if env_factory is not None:  # the project's env was checked from its config before it was built
            check_policy_fits(start_state["infos"], int(obs["policy"].shape[-1]), int(env.num_actions), str(init_from))
        _start_from_policy(runner, start_state, str(init_from))
        if critic_warmup_iterations:
            _warm_up_critic(runner, start_state, critic_warmup_iterations)
    if checkpoint is not None:
        runner.load(checkpoint)
        print(
            f"resumed {run_dir} from {checkpoint.name}: {runner.iterations_done} iterations done, "
            f"learning rate {runner.alg.learning_rate:.3e}"
        )
    start = runner.iterations_done
    # The whole run's length and batch (all ranks together), not this rank's share.
    end = start + max_iterations if resume and max_iterations else max_iterations or full_cfg.max_iterations
    share = f" ({env.num_envs} on this rank of {ctx.world_size})" if ctx.enabled else ""
    print(
        f"train {cfg.name}: {len(cfg.env.robots)} robots, {full_cfg.env.num_envs} envs{share}"
        f" x {cfg.runner.num_steps_per_env} steps = {full_cfg.samples_per_update} samples per update,"
        f" iterations {start + 1}..{end} on {cfg.env.device}, run {run_dir}",
        flush=True,
    )
    if end <= start:
        print(f"nothing to do: {start} iterations done, the run stops at {end}")
        distributed.finish(ctx)
        return runner
    deadline = started + time_limit_s if time_limit_s is not None else None
    set_up = time.monotonic()
    with stop_requests() as runner.stop_request:  # Ctrl-C, SIGTERM: stop after the iteration, checkpointed
        runner.learn(end - start, init_at_random_ep_len=cfg.runner.random_initial_episode_length, deadline=deadline)
    if ctx.is_main:
        print(f"done: {runner.iterations_done} iterations, last checkpoint {latest_checkpoint(run_dir)}")
        print(wall_clock_line(env_built - started, set_up - started, runner.logger.iteration_seconds,
                              full_cfg.samples_per_update, time.monotonic() - started), flush=True)  # fmt: skip
    distributed.finish(ctx)
    return runner


def wall_clock_line(
    env_s: float, set_up_s: float, iteration_s: list[float], samples_per_update: int, total_s: float
) -> str:
    """Where a run's wall-clock went: set-up (the env's build within it), the first iteration (which builds the
    kernels and captures the graphs), the rest and their rate, and everything else (checkpoints, logging) [s]."""
    first, rest = (iteration_s[0], iteration_s[1:]) if iteration_s else (0.0, [])
    rate = f" ({samples_per_update * len(rest) / sum(rest):,.0f} samples/s)" if rest and sum(rest) > 0 else ""
    other = total_s - set_up_s - sum(iteration_s)
    return (
        f"wall-clock {total_s:.1f} s: set-up {set_up_s:.1f} s (env {env_s:.1f} s), first iteration {first:.1f} s,"
        f" {len(rest)} more in {sum(rest):.1f} s{rate}, checkpoints and logging {other:.1f} s"
    )


def _prepare_run_dir(run_dir: Path, resume: bool) -> tuple[Path | None, dict[str, Any]]:
    """A resumed run's folder without a killed run's partial files, and its last readable checkpoint (its path and
    contents); a new run's folder, created, which must hold no checkpoint (``None, {}``)."""
    if resume:
        for stale in remove_partial_files(run_dir):
            print(f"removed {stale.name} (a partial write of a killed run)")
        return resumable_checkpoint(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if list_checkpoints(run_dir):
        raise FileExistsError(f"{run_dir}: already holds checkpoints (use --resume {run_dir})")
    return None, {}


def _run_infos(
    full_cfg: TrainConfig,
    train_cfg: dict[str, Any],
    env: Any,
    obs: Any,
    init_from: str | Path | None,
    critic_warmup_iterations: int,
) -> dict[str, Any]:
    """What every checkpoint of the run records: the whole run's config (not this rank's share), rsl-rl's config,
    the sizes, the robots, the observation version and, for a run started from a policy, where it started."""
    infos = {
        "train_config": full_cfg.to_dict(),
        "rsl_rl_cfg": copy.deepcopy(train_cfg),
        "obs_dims": {key: int(value.shape[-1]) for key, value in obs.items()},
        "num_actions": int(env.num_actions),
        "robot_names": list(env.robot_names),
        "obs_version": OBS_VERSION,
    }
    if init_from is not None:
        infos["init_from"] = str(init_from)  # provenance, in every checkpoint and the run's config.json
        infos["critic_warmup_iterations"] = critic_warmup_iterations
    return infos


def _start_from_policy(runner: ManyQuadRunner, state: dict[str, Any], source: str) -> None:
    """Load a checkpoint's actor (with its observation normalizer and action noise) and, where it has one, its
    critic into a new run; the optimizer, the learning rate and the iteration count start fresh."""
    has_critic = "critic_state_dict" in state
    runner.alg.load(state, {"actor": True, "critic": has_critic}, strict=True)
    critic = "and critic" if has_critic else "(no critic in the file: the critic starts fresh)"
    print(f"started from {source}: its actor {critic}", flush=True)


def _warm_up_critic(runner: ManyQuadRunner, state: dict[str, Any], iterations: int) -> None:
    """The first ``iterations`` updates of a run started from ``state`` train the critic only (``critic_warmup``);
    then the actor learns from the learning rate the source's run ended with, where it recorded one."""
    actor_lr = state["infos"].get("learning_rate")  # where the source's run ended (None: unrecorded)
    warm_up_critic_first(runner.alg, iterations, actor_lr)
    then = f"{actor_lr:.3e}, the source's last" if actor_lr is not None else "the config's"
    print(
        f"critic warm-up: the first {iterations} updates train the critic only;"
        f" then the actor learns from learning rate {then}",
        flush=True,
    )


def _write_resolved_config(run_dir: Path, cfg: TrainConfig, infos: dict[str, Any]) -> None:
    started_from: dict[str, Any] = {
        key: infos[key] for key in ("init_from", "critic_warmup_iterations") if key in infos
    }
    resolved = {
        "train_config": infos["train_config"],
        "rsl_rl_cfg": infos["rsl_rl_cfg"],
        "derived": {
            "num_envs": cfg.env.num_envs,
            "samples_per_update": cfg.samples_per_update,
            "max_iterations": cfg.max_iterations,
            "obs_dims": infos["obs_dims"],
            "num_actions": infos["num_actions"],
            "robot_names": infos["robot_names"],
            **started_from,
        },
    }
    text = json.dumps(resolved, indent=2).encode()
    atomic_write(run_dir / RESOLVED_CONFIG, lambda f: f.write(text))
