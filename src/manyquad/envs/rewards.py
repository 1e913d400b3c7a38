"""The env's reward as named terms: each term is one declaration (:class:`RewardTerm`) in :data:`REWARD_TERMS`.

A term's declaration names its kernel (``manyquad.kernels.reward_terms`` or ``action_terms``), the arrays and numbers
it reads (:class:`TermInputs` fields, in the kernel's order after ``(weight, column)``), its default weight and what
the weight means, and whether its column is logged in every env or only where it is on. Everything else is derived
from the declarations:

- the column each term writes in the per-env ``reward_terms`` rows: its index in :data:`REWARD_TERMS` (the paper's
  terms first, so the paper's total is summed in the same order);
- ``RewardConfig.<name>_weight``, one field per term (``manyquad.envs.config``), with the declared default;
- :data:`COMMAND_TERMS`, the terms that read the velocity command (and need ``EnvConfig.commands``);
- :data:`ALWAYS_LOGGED`, the terms whose ``reward_<name>`` statistic every env logs (``ManyQuadrupedEnv.stat_names``).

Adding a term is one kernel (``weight * value`` into its column, ``kernels/reward_terms.py``) and one entry here;
:func:`check_terms` (run by the env) checks that each entry's kernel exists and takes its declared inputs.

No warp import here: the env config (and so every config file's loading) reads the declarations; the kernels are
resolved by name when an env builds its launches (:func:`reward_launches`).
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal


@dataclass(frozen=True)
class RewardTerm:
    """One reward term: the column ``weight * value`` per control step, launched as
    ``kernel(weight, column, *inputs, reward_terms)`` with ``dim = world_count`` where its weight is positive."""

    name: str
    """The term's name: its weight is ``RewardConfig.<name>_weight`` (``[env.reward] <name>_weight``), its
    statistic ``reward_<name>``."""
    kernel: str
    """Its Warp kernel: ``module.kernel`` of ``manyquad.kernels`` (``reward_terms.forward_term``), or
    ``package.module:kernel`` anywhere importable (a term of one's own)."""
    inputs: tuple[str, ...]
    """The :class:`TermInputs` it reads, in the kernel's order between ``(weight, column)`` and ``reward_terms``."""
    weight: float
    """The default weight (>= 0; 0: off, not launched)."""
    doc: str
    """What the weight weighs, with its unit."""
    logged: Literal["always", "active"] = "active"
    """``always``: every env logs ``reward_<name>`` (0 where the term is off); ``active``: only an env whose weight for
    it is positive."""

    @property
    def reads_command(self) -> bool:
        """Whether the term reads the velocity command (then it needs ``EnvConfig.commands``)."""
        return "command" in self.inputs


@dataclass(frozen=True)
class TermInputs:
    """What a group's reward terms may read: numbers of the env's config and rows of the env's buffers."""

    control_dt: float
    """The control step [s]."""
    forward_max: float
    """``v_max * control_dt`` [m]: the forward progress per step above which ``forward`` pays nothing more."""
    lin_vel_sigma: float
    """``RewardConfig.lin_vel_sigma`` [m^2/s^2]."""
    yaw_rate_sigma: float
    """``RewardConfig.yaw_rate_sigma`` [rad^2/s^2]."""
    motion: Any
    """(worlds, MOTION_DIM) wp.array: ``base_motion.measure_base_motion``'s rows."""
    command: Any
    """(worlds, 3) wp.array: the velocity command observed at the start of the step."""
    rpy_at_reset: Any
    """(worlds,) wp.array of vec3: the base's roll, pitch, yaw at the episode's reset."""
    action_raw: Any
    """(worlds, actions) wp.array: the policy's output."""
    action: Any
    """(worlds, actions) wp.array: the applied action (clipped)."""
    action_prev: Any
    """(worlds, actions) wp.array: the action the policy observed (the previous step's applied action)."""


INPUT_NAMES = tuple(f.name for f in dataclasses.fields(TermInputs))
"""The names a term's ``inputs`` may use."""

REWARD_TERMS: tuple[RewardTerm, ...] = (
    RewardTerm(
        name="forward",
        kernel="reward_terms.forward_term",
        inputs=("forward_max", "motion"),
        weight=8.0,
        doc="Weight of ``min(dx, v_max * dt)``, the base's forward progress in world x per control step [1/m].",
        logged="always",
    ),
    RewardTerm(
        name="orientation",
        kernel="reward_terms.orientation_term",
        inputs=("motion", "rpy_at_reset"),
        weight=0.25,
        doc="Weight of the penalty ``|rpy - rpy_at_reset|`` (Euclidean norm, yaw difference wrapped) [1/rad]. It"
        " penalizes any turn: configs with yaw commands use ``roll_pitch`` instead.",
        logged="always",
    ),
    RewardTerm(
        name="energy",
        kernel="reward_terms.energy_term",
        inputs=("motion",),
        weight=1e-5,
        doc="Weight of the penalty ``|tau . (q'_t - q'_{t-1})|`` over the leg joints.",
        logged="always",
    ),
    RewardTerm(
        name="action_bound",
        kernel="action_terms.action_bound_term",
        inputs=("action_raw",),
        weight=0.0,
        doc="Weight of the penalty ``sum_i max(|a_raw_i| - 1, 0)^2`` on the policy's outputs beyond the applied range"
        " [-1, 1] (not in the paper; 0 = the paper's reward). Without it the clip hides how far the policy's mean"
        " goes past the range, and the trained policies drive every CPG command to one limit or the other.",
        logged="always",
    ),
    RewardTerm(
        name="action_rate",
        kernel="action_terms.action_rate_term",
        inputs=("action", "action_prev"),
        weight=0.0,
        doc="Weight of the penalty ``sum_i (a_i - a_prev_i)^2`` on the change of the applied action per control step"
        " (not in the paper; 0 = the paper's reward): a CPG command that jumps between its limits costs up to 4 per"
        " action and step, a steady one nothing.",
        logged="always",
    ),
    RewardTerm(
        name="lin_vel_tracking",
        kernel="reward_terms.lin_vel_tracking_term",
        inputs=("lin_vel_sigma", "motion", "command"),
        weight=0.0,
        doc="Weight of ``exp(-|v_xy - c_xy|^2 / lin_vel_sigma)``, the step's mean horizontal base velocity in the"
        " heading frame against the command.",
    ),
    RewardTerm(
        name="yaw_rate_tracking",
        kernel="reward_terms.yaw_rate_tracking_term",
        inputs=("yaw_rate_sigma", "motion", "command"),
        weight=0.0,
        doc="Weight of ``exp(-(yaw_rate - c_yaw)^2 / yaw_rate_sigma)``.",
    ),
    RewardTerm(
        name="roll_pitch",
        kernel="reward_terms.roll_pitch_term",
        inputs=("motion",),
        weight=0.0,
        doc="Weight of the penalty ``|(roll, pitch)|`` [1/rad]: the orientation term without its yaw.",
    ),
    RewardTerm(
        name="lin_vel_z",
        kernel="reward_terms.lin_vel_z_term",
        inputs=("motion",),
        weight=0.0,
        doc="Weight of the penalty ``v_z^2`` on the base's vertical velocity [s^2/m^2].",
    ),
    RewardTerm(
        name="ang_vel_xy",
        kernel="reward_terms.ang_vel_xy_term",
        inputs=("motion",),
        weight=0.0,
        doc="Weight of the penalty ``omega_x^2 + omega_y^2`` on the base's roll and pitch rates [s^2/rad^2].",
    ),
    RewardTerm(
        name="lin_vel_progress",
        kernel="reward_terms.lin_vel_progress_term",
        inputs=("control_dt", "motion", "command"),
        weight=0.0,
        doc="Weight of ``min(v_xy . c_xy / |c_xy|, |c_xy|) dt``, the progress along the commanded direction per control"
        " step [1/m]: the paper's forward term with the command in place of world x at v_max (0 for a zero command)."
        " Unlike the tracking kernel, whose pay vanishes far from the command, it pays each bit of progress the same,"
        " as the paper's term does.",
    ),
    RewardTerm(
        name="yaw_rate_progress",
        kernel="reward_terms.yaw_rate_progress_term",
        inputs=("control_dt", "motion", "command"),
        weight=0.0,
        doc="Weight of ``min(yaw_rate sign(c_yaw), |c_yaw|) dt``, the turn in the commanded sense per control step"
        " [1/rad].",
    ),
    RewardTerm(
        name="frequency_spread",
        kernel="action_terms.frequency_spread_term",
        inputs=("action",),
        weight=0.0,
        doc="Weight of the penalty ``sum_legs (a_f,leg - mean_legs a_f)^2`` on how much the legs' applied frequency"
        " actions differ (not in the paper): with the phases coupled the legs step at one rate whatever their"
        " commands, and without a cost a policy holds them apart (Dog3: front legs 3.2 Hz, hind legs 5 Hz).",
    ),
    RewardTerm(
        name="overspeed",
        kernel="reward_terms.overspeed_term",
        inputs=("forward_max", "motion"),
        weight=0.0,
        doc="Weight of the penalty ``max(dx - v_max dt, 0)`` on the forward progress beyond v_max per control step"
        " [1/m] (0 = our reading of the paper, whose forward term only stops paying at v_max). The paper's text says"
        " its reward penalizes velocities above 1.5 m/s; with ``min(dx, v_max dt)`` alone nothing does, and the"
        " trained policies walk at about 2 m/s with every frequency at the top of its range.",
    ),
    RewardTerm(
        name="lin_vel_abs_error",
        kernel="reward_terms.lin_vel_abs_error_term",
        inputs=("control_dt", "motion", "command"),
        weight=0.0,
        doc="Weight of the penalty ``|v_xy - c_xy| dt`` per control step [1/m]: the linear tracking error itself (not"
        " squared, not inside an exp), so that a small error costs in proportion where ``exp(-e^2 / sigma)`` is flat:"
        " the committed commanded policies drift at 0.02-0.09 m/s under the zero command.",
    ),
    RewardTerm(
        name="yaw_rate_abs_error",
        kernel="reward_terms.yaw_rate_abs_error_term",
        inputs=("control_dt", "motion", "command"),
        weight=0.0,
        doc="Weight of the penalty ``|yaw_rate - c_yaw| dt`` per control step [1/rad].",
    ),
    RewardTerm(
        name="zero_command_frequency",
        kernel="action_terms.zero_command_frequency_term",
        inputs=("control_dt", "action", "command"),
        weight=0.0,
        doc="Weight of the penalty ``mean_legs (a_f,leg + 1) / 2 dt`` under an exactly zero command [1/s]: the legs'"
        " frequency as a fraction of their range (which ``cpg.stand_on_zero_command`` starts at 0 Hz there), so that"
        " only a stand costs nothing. At 2.5, legs stepping in place at 2 of 5 Hz cost 0.01 a step, as 0.1 m/s of"
        " drift does under ``lin_vel_abs_error`` at 10 (needs ``cpg.stand_on_zero_command`` above a frequency floor).",
    ),
)
"""Every reward term, in the order of the ``reward_terms`` columns (the paper's first)."""

TERM_NAMES = tuple(term.name for term in REWARD_TERMS)
"""The terms' names in column order: ``TERM_NAMES.index(name)`` is a term's column."""
COMMAND_TERMS = tuple(term.name for term in REWARD_TERMS if term.reads_command)
"""Reward terms that read the velocity command: on only with ``EnvConfig.commands``."""
ALWAYS_LOGGED = tuple(term.name for term in REWARD_TERMS if term.logged == "always")
"""Terms whose ``reward_<name>`` statistic every env logs."""


def term(name: str) -> RewardTerm:
    """The declaration of term ``name`` (KeyError naming the known terms)."""
    for declared in REWARD_TERMS:
        if declared.name == name:
            return declared
    raise KeyError(f"no reward term {name!r} (known: {', '.join(TERM_NAMES)})")


def term_kernel(declared: RewardTerm) -> Any:
    """The Warp kernel a declaration names (imports its module)."""
    if ":" in declared.kernel:
        module, _, kernel = declared.kernel.partition(":")
    else:
        module, _, kernel = declared.kernel.rpartition(".")
        module = f"manyquad.kernels.{module}"
    return getattr(importlib.import_module(module), kernel)


def check_terms(terms: tuple[RewardTerm, ...] = REWARD_TERMS) -> None:
    """Each name once, each input a :class:`TermInputs` field, each kernel present and taking
    ``(weight, column, *inputs, reward_terms)``; RuntimeError naming the term otherwise."""
    if len(set(t.name for t in terms)) != len(terms):
        raise RuntimeError(f"reward terms: a name declared twice in {[t.name for t in terms]}")
    for declared in terms:
        unknown = [name for name in declared.inputs if name not in INPUT_NAMES]
        if unknown or declared.weight < 0.0:
            raise RuntimeError(f"reward term {declared.name!r}: unknown inputs {unknown} or a negative weight")
        try:
            kernel = term_kernel(declared)
        except (ImportError, AttributeError) as exc:
            raise RuntimeError(f"reward term {declared.name!r}: no kernel {declared.kernel!r} ({exc})") from None
        arguments = len(kernel.adj.args)
        if arguments != len(declared.inputs) + 3:
            raise RuntimeError(
                f"reward term {declared.name!r}: {declared.kernel} takes {arguments} arguments, the declaration gives"
                f" (weight, column, {', '.join(declared.inputs)}, reward_terms)"
            )


def reward_launches(inputs: TermInputs, weights: Mapping[str, float], reward_terms: Any) -> list[tuple[Any, list]]:
    """The (kernel, inputs) of each term of ``weights`` (name -> positive weight) for one group, in column order;
    every launch writes into ``reward_terms`` (the group's rows)."""
    launches = []
    for column, declared in enumerate(REWARD_TERMS):
        if declared.name in weights:
            arguments = [getattr(inputs, name) for name in declared.inputs]
            launches.append((term_kernel(declared), [weights[declared.name], column, *arguments, reward_terms]))
    return launches
