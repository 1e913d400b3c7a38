"""``manyquad export``: a checkpoint's actor as ONNX, observation normalizer included, deterministic (mean) output;
or (``-o NAME.pt``) the checkpoint stripped to what a policy needs, for ``policies/``.

The graph is rsl-rl's own export module (``MLPModel.as_onnx``: normalizer, MLP, the Gaussian head's mean), traced
with a dynamic batch dimension: input ``obs`` (batch, N) float32, output ``actions`` (batch, A), the raw action the
env clips to [-1, 1] (``kernels/cpg.py``). N and A follow the policy's layouts (``kernels/observation_layout.py``,
``kernels/action_layout.py``): the paper's N = 53, A = 8; ``observe_heading`` adds 2 observations; a commanded policy
(``[env.commands]``) takes the velocity command (v_x [m/s], v_y [m/s], yaw rate [rad/s], heading frame) as its last 3
observations; steering gives A = 16 (the stride directions after the paper's 8) and previous_action 16 entries
(the omni policy: N = 64, A = 16). ``manyquad.policy.deploy`` assembles any of these. A policy trained with the
CPG filters, a frequency floor or the phase coupling (``[env.cpg] frequency_tau_s``, ``amplitude_tau_s``,
``frequency_min_hz`` > 0, ``stand_on_zero_command``, ``phase_coupling``, ``coupling_gait``) records them in the
file's metadata (``CpgConfig.to_metadata``: ``deploy.FREQUENCY_TAU_METADATA`` and the like), which the
deployment controller applies; one trained with ``[env] pd_gain_scale`` records it too
(``deploy.PD_GAIN_SCALE_METADATA``), which sim2sim's native loop applies to its joint PD, and one trained with
``[env] frequency_max_hz`` its ceilings (``deploy.FREQUENCY_MAX_METADATA``), which the deployment controller applies,
and one trained with ``[env.reset] start_in_gait`` that start (``deploy.START_IN_GAIT_METADATA``), which the
deployment controller takes for its initial phases. Every file records ``[env] actor_observes_lin_vel``
(``deploy.ACTOR_OBSERVES_LIN_VEL_METADATA``): an estimator-free actor takes N - 3 observations, without
``root_lin_vel_b``, and the deployment controller assembles them so.
"""

from __future__ import annotations

import inspect
import tempfile
from pathlib import Path
from typing import Any

import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from manyquad.envs.config import EnvConfig
from manyquad.errors import CheckpointError
from manyquad.files import atomic_write
from manyquad.policy.deploy import (
    FREQUENCY_MAX_METADATA,
    actor_observes_lin_vel_metadata,
    pd_gain_scale_metadata,
    per_robot_metadata,
    start_in_gait_metadata,
)
from manyquad.policy.policy_file import build_actor, load_policy_checkpoint

OPSET = 18
"""ONNX opset (rsl-rl's runner exports with 18 too)."""


def load_actor(checkpoint: str | Path, device: str = "cpu") -> tuple[MLPModel, int, int]:
    """The checkpoint's actor in eval mode, without building an env: (actor, observation size, action count)."""
    state, _ = load_policy_checkpoint(checkpoint, device)
    infos = state["infos"]
    dims = infos["obs_dims"]
    obs = TensorDict({key: torch.zeros(1, int(n), device=device) for key, n in dims.items()}, batch_size=[1])
    actor = build_actor(state, obs, int(infos["num_actions"]), device)
    actor_groups = infos["rsl_rl_cfg"]["obs_groups"]["actor"]
    return actor, sum(int(dims[g]) for g in actor_groups), int(infos["num_actions"])


def _onnx_module(actor: MLPModel) -> Any:
    """rsl-rl's ONNX wrapper of the actor (``as_onnx`` takes ``verbose`` in some 5.5 releases, not in 5.5.2): a
    module with ``get_dummy_inputs()``, ``input_names`` and ``output_names`` (untyped: rsl-rl ships no types)."""
    if "verbose" in inspect.signature(actor.as_onnx).parameters:
        return actor.as_onnx(verbose=False)
    return actor.as_onnx()


def export_onnx(checkpoint: str | Path, out_path: str | Path) -> tuple[Path, int, int]:
    """Write the checkpoint's deterministic actor to ``out_path`` (ONNX); returns the path, the observation size
    and the action count."""
    actor, obs_size, num_actions = load_actor(checkpoint, "cpu")
    env = load_policy_checkpoint(checkpoint, "cpu")[1].env
    if obs_size != env.actor_observation_size:  # the metadata would tell the deployment controller another layout
        raise CheckpointError(
            f"{checkpoint}: the actor takes {obs_size} observations, its train_config's env"
            f" (actor_observes_lin_vel = {env.actor_observes_lin_vel}) gives {env.actor_observation_size}"
        )
    model = _onnx_module(actor).to("cpu").eval()
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out_path.parent, prefix=f".{out_path.name}.") as folder:
        written = Path(folder) / out_path.name
        _write_onnx(env, model, written)
        atomic_write(out_path, lambda f: f.write(written.read_bytes()))  # a complete file, or the old one
    return out_path, obs_size, num_actions


def _write_onnx(env: EnvConfig, model: Any, out_path: Path) -> None:
    """The ONNX file of ``model`` (:func:`_onnx_module`) with its checkpoint's env settings as metadata."""
    torch.onnx.export(
        model,
        model.get_dummy_inputs(),
        str(out_path),
        input_names=model.input_names,
        output_names=model.output_names,
        opset_version=OPSET,
        dynamic_shapes=({0: torch.export.Dim("batch")},),  # forward(x): a dynamic batch dimension
        external_data=False,
        verbose=False,
    )
    # the deployment controller must map and filter the CPG commands as the env did (filters, floor, coupling), and
    # the joint PD use the gains the policy was trained with, and its oscillators start where training started them;
    # it assembles the observation without the base's linear velocity for an estimator-free actor
    recorded = (
        actor_observes_lin_vel_metadata(env.actor_observes_lin_vel)
        | env.cpg.to_metadata()
        | pd_gain_scale_metadata(env.pd_gain_scale)
        | per_robot_metadata(FREQUENCY_MAX_METADATA, env.frequency_max_hz)
        | start_in_gait_metadata(env.reset.start_in_gait)
    )
    import onnx

    proto = onnx.load(str(out_path))
    onnx.helper.set_model_props(proto, recorded)
    onnx.save(proto, str(out_path))


POLICY_KEYS = ("actor_state_dict", "iter", "infos")
"""What a shipped policy keeps of a training checkpoint (the critic and the optimizer stay behind)."""


def export_policy(checkpoint: str | Path, out_path: str | Path) -> Path:
    """Write the checkpoint's actor (with its normalizer) and infos to ``out_path``: a small file that
    ``manyquad play`` / ``eval`` load like a checkpoint. Returns the path."""
    state, _ = load_policy_checkpoint(checkpoint, "cpu")
    policy = {key: state[key] for key in POLICY_KEYS}
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(out_path, lambda f: torch.save(policy, f))
