"""Perturbations of the env for domain randomization (``[env.perturbations]``): named terms, each off by default.

Every term is drawn per env (world) from ``EnvConfig.seed`` and the world's key (``world_seed_keys``: a robot's draws
do not depend on which robots share the batch). The model's terms (``friction``, ``base_mass_fraction``,
``base_com_offset``, ``joint_damping``, ``joint_friction``, ``joint_armature``) are drawn once, when the env is built,
into Newton's model arrays (``manyquad.envs.perturbations``): a redraw per reset would need the solver's conversion on
the host between steps. The actuator terms (``motor_strength``, ``kp_scale``, ``kd_scale``) and the action latency are
drawn in a kernel at every reset; the observation noise at every step and the pushes on their own timer, in kernels
(``kernels/perturbations.py``), so a step stays capturable in a graph. A range ``[lo, hi]`` is drawn uniformly.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from manyquad.kernels.observation_layout import OBS_LAYOUT, OPTIONAL_BLOCKS, layout_slice

NOISE_KINDS = ("uniform", "gaussian")
"""``uniform``: U(-s, s) on an entry of noise scale s; ``gaussian``: N(0, s^2)."""
LATENCY_MAX_STEPS = 4
"""The longest action latency the ring buffer holds [control steps]."""


def _range(owner: str, name: str, pair: object, low: float, high: float) -> list[float]:
    """``pair`` as a range [lo, hi] with low <= lo <= hi <= high, else a ValueError naming the field."""
    if (
        not isinstance(pair, (list, tuple))
        or len(pair) != 2
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in pair)
        or not low <= pair[0] <= pair[1] <= high
    ):
        raise ValueError(f"{owner}.{name} must be a range [lo, hi] with {low} <= lo <= hi <= {high}, got {pair!r}")
    return [float(pair[0]), float(pair[1])]


@dataclass(kw_only=True)
class PerturbationConfig:
    """Domain randomization as named terms; the defaults perturb nothing (today's world, bit for bit)."""

    friction: list[float] = field(default_factory=list)
    """Range [lo, hi] of the sliding friction coefficient of each env's robot shapes [-], drawn once per world when
    the env is built (e.g. [0.4, 1.2]); empty: the robot files' values. MuJoCo takes a contact's friction as the larger
    of its two geoms', so with this term the ground's shapes get ``lo``, and every contact has its world's draw."""
    base_mass_fraction: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Range [lo, hi] of the mass added to the base, as a fraction of the base's mass [-] (e.g. [-0.1, 0.2]; a
    fraction, since the robots weigh 1 to 50 kg), drawn once per world when the env is built. The base's inertia
    scales with its mass (the added mass is spread like the base's own)."""
    base_com_offset: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Range [lo, hi] of the shift of the base's centre of mass along each of its axes x, y, z [m], drawn once per
    world when the env is built (three draws)."""
    motor_strength: list[float] = field(default_factory=lambda: [1.0, 1.0])
    """Range [lo, hi] of the factor on every joint torque of an env, its limit included [-], drawn at each reset."""
    kp_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])
    """Range [lo, hi] of the factor on the PD's Kp [-], drawn per env at each reset."""
    kd_scale: list[float] = field(default_factory=lambda: [1.0, 1.0])
    """Range [lo, hi] of the factor on the PD's Kd [-], drawn per env at each reset."""
    joint_damping: list[float] = field(default_factory=list)
    """Range [lo, hi] of the passive viscous damping of each leg joint [N m s/rad] (MuJoCo's ``dof_damping``), drawn
    per joint once per world when the env is built; empty: the robot files' values."""
    joint_friction: list[float] = field(default_factory=list)
    """Range [lo, hi] of the dry friction of each leg joint [N m] (MuJoCo's ``dof_frictionloss``), drawn per joint
    once per world when the env is built; empty: the robot files' values."""
    joint_armature: list[float] = field(default_factory=list)
    """Range [lo, hi] of the armature (rotor inertia) of each leg joint [kg m^2] (MuJoCo's ``dof_armature``), drawn
    per joint once per world when the env is built; empty: the robot files' values."""
    action_latency_steps: list[int] = field(default_factory=lambda: [0, 0])
    """Range [lo, hi] of the action's latency [control steps], an integer drawn per env at each reset: the CPG applies
    at step t the action of step t - k (the rest action before the episode's first). At most
    :data:`LATENCY_MAX_STEPS`. The observation's previous action is still the policy's own."""
    observation_noise: dict[str, float] = field(default_factory=dict)
    """Observation block (``kernels/observation_layout.py``) -> noise scale, in the block's units as observed (e.g.
    ``root_lin_vel_b = 0.1`` [m/s]); added to the actor's observation at every step, the critic's stays clean."""
    observation_noise_kind: str = "uniform"
    """One of :data:`NOISE_KINDS`."""
    push_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Range [lo, hi] of a push: a change of the base's horizontal velocity [m/s], in a direction drawn uniformly;
    [0, 0]: no pushes."""
    push_direction_deg: list[float] = field(default_factory=lambda: [0.0, 360.0])
    """Range [lo, hi] of a push's direction [deg] from the base's heading (its x axis turned by its yaw only),
    counter-clockwise seen from above: 0 pushes forward, 90 to the left, [90, 90] only to the left."""
    push_interval_s: list[float] = field(default_factory=lambda: [10.0, 15.0])
    """Range [lo, hi] of the time from a reset or a push to the next push [s], drawn per env."""

    def __post_init__(self):
        owner = "PerturbationConfig"
        for name, low, high in (
            ("friction", 0.0, 10.0),
            ("joint_damping", 0.0, 1e3),
            ("joint_friction", 0.0, 1e3),
            ("joint_armature", 0.0, 10.0),
        ):
            if getattr(self, name):
                setattr(self, name, _range(owner, name, getattr(self, name), low, high))
        self.base_mass_fraction = _range(owner, "base_mass_fraction", self.base_mass_fraction, -0.9, 10.0)
        self.base_com_offset = _range(owner, "base_com_offset", self.base_com_offset, -1.0, 1.0)
        for name in ("motor_strength", "kp_scale", "kd_scale"):
            setattr(self, name, _range(owner, name, getattr(self, name), 0.0, 10.0))
            if getattr(self, name)[0] <= 0.0:
                raise ValueError(f"{owner}.{name} must be a range of positive factors, got {getattr(self, name)!r}")
        latency = self.action_latency_steps
        if not (
            isinstance(latency, (list, tuple)) and all(isinstance(x, int) and not isinstance(x, bool) for x in latency)
        ):
            raise ValueError(f"{owner}.action_latency_steps must be a range [lo, hi] of integers, got {latency!r}")
        self.action_latency_steps = [
            int(x) for x in _range(owner, "action_latency_steps", latency, 0, LATENCY_MAX_STEPS)
        ]
        blocks = [name for name, _ in OBS_LAYOUT] + list(OPTIONAL_BLOCKS)
        for block, scale in self.observation_noise.items():
            if block not in blocks:
                raise ValueError(
                    f"{owner}.observation_noise: no observation block {block!r} (blocks: {', '.join(blocks)})"
                )
            if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 <= scale < math.inf:
                raise ValueError(f"{owner}.observation_noise[{block!r}] must be finite and >= 0, got {scale!r}")
        if self.observation_noise_kind not in NOISE_KINDS:
            raise ValueError(
                f"{owner}.observation_noise_kind must be one of {NOISE_KINDS}, got {self.observation_noise_kind!r}"
            )
        self.push_velocity = _range(owner, "push_velocity", self.push_velocity, 0.0, 10.0)
        self.push_direction_deg = _range(owner, "push_direction_deg", self.push_direction_deg, -360.0, 720.0)
        self.push_interval_s = _range(owner, "push_interval_s", self.push_interval_s, 0.0, 1e4)
        if self.push_interval_s[0] <= 0.0:
            raise ValueError(f"{owner}.push_interval_s must be a range of positive times, got {self.push_interval_s!r}")

    @property
    def latency_on(self) -> bool:
        return self.action_latency_steps[1] > 0

    @property
    def noise_on(self) -> bool:
        return any(scale > 0.0 for scale in self.observation_noise.values())

    @property
    def pushes_on(self) -> bool:
        return self.push_velocity[1] > 0.0

    @property
    def actuator_on(self) -> bool:
        """Whether any actuator factor is drawn (else each stays 1)."""
        return any(getattr(self, name) != [1.0, 1.0] for name in ("motor_strength", "kp_scale", "kd_scale"))

    def push_interval_steps(self, control_dt: float) -> list[int]:
        """``push_interval_s`` in control steps of ``control_dt`` [s], at least 1."""
        return [max(1, round(t / control_dt)) for t in self.push_interval_s]

    @property
    def push_direction_rad(self) -> list[float]:
        """``push_direction_deg`` in radians."""
        return [math.radians(a) for a in self.push_direction_deg]

    def noise_scale(self, layout: tuple[tuple[str, int], ...]) -> np.ndarray:
        """(entries,) float32 the noise scale of each entry of an observation of ``layout`` (its blocks' sizes)."""
        scale = np.zeros(sum(size for _, size in layout), dtype=np.float32)
        for block, value in self.observation_noise.items():
            scale[layout_slice(layout, block)] = value
        return scale


def perturbation_term(text: str) -> dict[str, Any]:
    """One ``NAME=VALUE`` of the command line as :class:`PerturbationConfig` fields, checked: VALUE is a TOML value,
    and a number for a range term is the fixed range [v, v] (``friction=0.6``, ``friction=[0.4, 1.2]``,
    ``action_latency_steps=1``); ``observation_noise.BLOCK=S`` is one block's noise scale. ValueError naming the
    term."""
    name, sep, value = text.partition("=")
    term, _, block = name.strip().partition(".")
    terms = [f.name for f in dataclasses.fields(PerturbationConfig)]
    if not sep or not term:
        raise ValueError(f"{text!r}: expected NAME=VALUE, e.g. friction=0.6 or push_velocity=[0.5,1.0]")
    if term not in terms:
        raise ValueError(f"no perturbation {term!r} (terms: {', '.join(terms)})")
    if (term == "observation_noise") != bool(block):
        raise ValueError(f"{text!r}: a noise scale is observation_noise.BLOCK=S; only it names a block")
    try:
        parsed: Any = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()  # a bare name (observation_noise_kind=gaussian); a range term refuses it below
    default = getattr(PerturbationConfig(), term)
    if isinstance(default, list) and isinstance(parsed, (int, float)) and not isinstance(parsed, bool):
        parsed = [parsed, parsed]
    fields: dict[str, Any] = {term: {block: parsed} if block else parsed}
    try:
        PerturbationConfig(**fields)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{text!r}: {exc}") from None
    return fields


def with_terms(base: PerturbationConfig, terms: Iterable[Mapping[str, Any]]) -> PerturbationConfig:
    """``base`` with the fields of :func:`perturbation_term`'s results replaced (the later of two alike; noise
    scales block by block); ValueError if they do not fit together."""
    fields: dict[str, Any] = {}
    for term in terms:
        for name, value in term.items():
            if name == "observation_noise":
                value = {**fields.get(name, base.observation_noise), **value}
            fields[name] = value
    return dataclasses.replace(base, **fields)
