"""Policy files: read a checkpoint (or an exported policy) with a clear error, rebuild its actor and its env config.

Used by ``train --resume`` and ``--init-from`` (training), by ``play`` and the other evaluations, and by the export.
"""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path
from typing import Any

import torch
from rsl_rl.models import MLPModel
from rsl_rl.utils import resolve_class

from manyquad.envs.config import EnvConfig
from manyquad.envs.perturbation_config import PerturbationConfig
from manyquad.errors import CheckpointError
from manyquad.kernels.env_step import OBS_VERSION
from manyquad.policy.config import TrainConfig, config_from_dict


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
    check_actor_weights(state, path)
    return state, config_from_dict(infos["train_config"], source=f"{Path(path).name}: infos.train_config")


def check_actor_weights(state: dict[str, Any], path: str | Path) -> None:
    """:class:`CheckpointError` naming the file and the key unless the actor's weights are those of the actor its
    ``infos`` describe (the keys and shapes of ``rsl_rl_cfg``'s actor on ``obs_dims`` and ``num_actions``), each
    tensor finite. Checked when the file is read, before any env is built."""
    from tensordict import TensorDict

    infos, weights = state["infos"], state["actor_state_dict"]
    if not isinstance(weights, dict):
        raise CheckpointError(f"{path}: actor_state_dict is a {type(weights).__name__}, not a dict of tensors")
    obs_dims, num_actions = infos.get("obs_dims"), infos.get("num_actions")
    if isinstance(obs_dims, dict) and isinstance(num_actions, int):
        rsl_cfg = infos["rsl_rl_cfg"]
        obs = TensorDict({group: torch.zeros(1, int(size)) for group, size in obs_dims.items()}, batch_size=[1])
        try:
            actor_class, actor_cfg = resolve_class(rsl_cfg["actor"])
            expected = actor_class(obs, rsl_cfg["obs_groups"], "actor", num_actions, **actor_cfg).state_dict()
        except (KeyError, TypeError, ValueError, AttributeError, ImportError) as exc:
            raise CheckpointError(f"{path}: infos.rsl_rl_cfg does not describe an actor ({exc})") from exc
        for key, tensor in expected.items():
            if key not in weights:
                raise CheckpointError(f"{path}: actor_state_dict has no {key} (its infos' actor needs it)")
            saved = weights[key]
            if not isinstance(saved, torch.Tensor) or saved.shape != tensor.shape:
                shape = tuple(saved.shape) if isinstance(saved, torch.Tensor) else type(saved).__name__
                raise CheckpointError(
                    f"{path}: actor_state_dict {key} is {shape}, its infos' sizes ({obs_dims.get('policy')}"
                    f" observations, {num_actions} actions) give {tuple(tensor.shape)}"
                )
        extra = sorted(set(weights) - set(expected))
        if extra:
            raise CheckpointError(f"{path}: actor_state_dict has {extra[0]}, which its infos' actor does not")
    for key, tensor in weights.items():
        if isinstance(tensor, torch.Tensor) and tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise CheckpointError(f"{path}: actor_state_dict {key} holds non-finite values (NaN or inf)")


def evaluation_env_config(
    cfg: EnvConfig, robots: list[str], envs_per_robot: int, device: str, **overrides: Any
) -> EnvConfig:
    """A trained policy's env config for evaluation: ``envs_per_robot`` envs of each robot on ``device``, every
    episode the full length (training may spread its time-outs: ``ResetConfig.spread_time_outs``), also under a
    ``reset`` override (e.g. one that starts the legs in the gait), in the nominal world: the perturbations a policy
    trained under (``[env.perturbations]``) are a means of training, so an evaluation applies only those it is
    given (a ``perturbations`` override: the robustness sweeps, ``sim2sim --perturb``)."""
    reset = dataclasses.replace(overrides.pop("reset", cfg.reset), spread_time_outs=False)
    perturbations = overrides.pop("perturbations", PerturbationConfig())
    return dataclasses.replace(
        cfg,
        robots=dict.fromkeys(robots, envs_per_robot),
        device=device,
        reset=reset,
        perturbations=perturbations,
        **overrides,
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


def check_networks_fit(infos: dict[str, Any], rsl_cfg: dict[str, Any], source: str = "the checkpoint") -> None:
    """:class:`CheckpointError` unless a checkpoint's actor (and critic, where it has one) have the layers and
    activation of the networks ``rsl_cfg`` (rsl-rl's config of the run that would load them) builds."""
    saved = infos.get("rsl_rl_cfg") or {}
    for model in ("actor", "critic"):
        if model not in saved:
            continue
        for key in ("hidden_dims", "activation"):
            theirs, ours = saved[model].get(key), rsl_cfg[model].get(key)
            if theirs is not None and theirs != ours:
                raise CheckpointError(
                    f"{source}: its {model} has {key} {theirs}, this run's config [policy] {model}_{key} gives {ours}"
                )
