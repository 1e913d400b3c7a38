"""The reward terms' registry: each name of ``REWARD_TERMS`` with its kernel and the arrays it reads.

A term is a name (``kernels/reward_terms.py``'s ``REWARD_TERMS``, the column it writes), a weight
(``RewardConfig.<name>_weight``) and a kernel launched as ``kernel(weight, column, *inputs, reward_terms)``.
A term without a weight field, or a weight field without a term, fails at import (STYLE.md: rewards as named
terms). The env builds each group's launches once (:func:`reward_launches`); terms of weight 0 are not launched.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import warp as wp

from manyquad.envs.config import EnvConfig, RewardConfig
from manyquad.kernels import action_terms as at
from manyquad.kernels import reward_terms as rt


@dataclass(frozen=True)
class TermInputs:
    """The arrays a group's reward terms read (rows of the env's buffers)."""

    cfg: EnvConfig
    motion: wp.array
    """(worlds, MOTION_DIM): ``base_motion.measure_base_motion``'s rows."""
    command: wp.array
    """(worlds, 3): the velocity command observed at the start of the step."""
    rpy_at_reset: wp.array
    """(worlds,) vec3: the base's roll, pitch, yaw at the episode's reset."""
    action_raw: wp.array
    """(worlds, actions): the policy's output."""
    action: wp.array
    """(worlds, actions): the applied action (clipped)."""
    action_prev: wp.array
    """(worlds, actions): the action the policy observed (the previous step's applied action)."""


@dataclass(frozen=True)
class RewardTerm:
    """One term: its kernel and its inputs between ``(weight, column)`` and ``reward_terms``."""

    kernel: Any
    inputs: Callable[[TermInputs], list[Any]]


TERMS: dict[str, RewardTerm] = {
    "forward": RewardTerm(rt.forward_term, lambda x: [x.cfg.v_max * x.cfg.control_dt, x.motion]),
    "orientation": RewardTerm(rt.orientation_term, lambda x: [x.motion, x.rpy_at_reset]),
    "energy": RewardTerm(rt.energy_term, lambda x: [x.motion]),
    "action_bound": RewardTerm(at.action_bound_term, lambda x: [x.action_raw]),
    "action_rate": RewardTerm(at.action_rate_term, lambda x: [x.action, x.action_prev]),
    "lin_vel_tracking": RewardTerm(
        rt.lin_vel_tracking_term, lambda x: [x.cfg.reward.lin_vel_sigma, x.motion, x.command]
    ),
    "yaw_rate_tracking": RewardTerm(
        rt.yaw_rate_tracking_term, lambda x: [x.cfg.reward.yaw_rate_sigma, x.motion, x.command]
    ),
    "roll_pitch": RewardTerm(rt.roll_pitch_term, lambda x: [x.motion]),
    "lin_vel_z": RewardTerm(rt.lin_vel_z_term, lambda x: [x.motion]),
    "ang_vel_xy": RewardTerm(rt.ang_vel_xy_term, lambda x: [x.motion]),
    "lin_vel_progress": RewardTerm(rt.lin_vel_progress_term, lambda x: [x.cfg.control_dt, x.motion, x.command]),
    "yaw_rate_progress": RewardTerm(rt.yaw_rate_progress_term, lambda x: [x.cfg.control_dt, x.motion, x.command]),
    "frequency_spread": RewardTerm(at.frequency_spread_term, lambda x: [x.action]),
    "overspeed": RewardTerm(rt.overspeed_term, lambda x: [x.cfg.v_max * x.cfg.control_dt, x.motion]),
    "lin_vel_abs_error": RewardTerm(rt.lin_vel_abs_error_term, lambda x: [x.cfg.control_dt, x.motion, x.command]),
    "yaw_rate_abs_error": RewardTerm(rt.yaw_rate_abs_error_term, lambda x: [x.cfg.control_dt, x.motion, x.command]),
    "zero_command_frequency": RewardTerm(
        at.zero_command_frequency_term, lambda x: [x.cfg.control_dt, x.action, x.command]
    ),
}
"""Every reward term by name (keys: exactly ``REWARD_TERMS``)."""


def _check_registry() -> None:
    weights = {f.name[: -len("_weight")] for f in dataclasses.fields(RewardConfig) if f.name.endswith("_weight")}
    if set(TERMS) != set(rt.REWARD_TERMS) or weights != set(rt.REWARD_TERMS):
        raise RuntimeError(
            f"reward terms out of step: kernels {sorted(rt.REWARD_TERMS)}, registry {sorted(TERMS)}, "
            f"RewardConfig weights {sorted(weights)}"
        )


_check_registry()


def reward_launches(inputs: TermInputs, reward_terms: wp.array) -> list[tuple[Any, list[Any]]]:
    """The (kernel, inputs) of each active term of ``inputs.cfg.reward`` for one group, in column order; every
    launch writes into ``reward_terms`` (the group's rows)."""
    reward = inputs.cfg.reward
    launches = []
    for name in reward.active_terms:
        term = TERMS[name]
        column = rt.REWARD_TERMS.index(name)
        launches.append((term.kernel, [reward.weight(name), column, *term.inputs(inputs), reward_terms]))
    return launches
