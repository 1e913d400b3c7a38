"""Configuration of the multi-robot environment (typed, validated in ``__post_init__``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path

from manyquad.assets import robot_names as library_robot_names
from manyquad.control.config import CpgConfig, check_frequency_ceilings  # (the CPG filters, floor and ceilings)
from manyquad.envs.perturbation_config import PerturbationConfig
from manyquad.envs.rewards import COMMAND_TERMS, REWARD_TERMS, TERM_NAMES
from manyquad.kernels.action_layout import action_dim, action_layout
from manyquad.kernels.observation_layout import OBS_LAYOUT, layout_dim, observation_layout
from manyquad.sim.terrain_config import GROUND_CONTACTS, TERRAIN_KINDS, TerrainConfig  # noqa: F401 (the env config's terrain)


def _all_robots() -> dict[str, int]:
    return dict.fromkeys(library_robot_names(), 1)


def _term_weights(cls: type) -> type:
    """Give ``cls`` one field ``<name>_weight: float`` per declared reward term (``manyquad.envs.rewards``), with
    the term's default weight, ahead of its own fields; then make it a dataclass."""
    cls.__annotations__ = {f"{t.name}_weight": "float" for t in REWARD_TERMS} | cls.__annotations__
    for t in REWARD_TERMS:
        setattr(cls, f"{t.name}_weight", t.weight)
    return cls


@dataclass(kw_only=True)
@_term_weights
class RewardConfig:
    """The env's reward as named terms: one weight per term, 0 = off (not launched).

    Every reward term declared in ``manyquad.envs.rewards.REWARD_TERMS`` has a field ``<name>_weight: float`` here
    (``[env.reward] <name>_weight`` in a TOML config), made from its declaration: its default there, its meaning and
    unit in the declaration's ``doc``. All weights are >= 0; the terms carry their own sign (rewards positive,
    penalties negative), and each is per control step. The defaults are the paper's reward: ``forward``,
    ``orientation`` and ``energy`` with its weights, everything else off.
    """

    only_positive_total: bool = True
    """Clip each step's total reward at 0 from below (the terms are logged unclipped). Our choice, the paper being
    silent: its code base (Isaac Gym, rsl-rl) is legged_gym's, whose default does this (``only_positive_rewards``).
    Without it the orientation penalty makes every step's reward negative while the policy is still random, and
    falling early becomes the best policy: on the 2-core VM, 45 iterations of ``train/configs/cpu.toml`` shortened
    the mean episode from 9.9 s to 4.0 s while the action noise grew from 1.00 to 1.14."""
    lin_vel_sigma: float = 0.25
    """Width of the linear tracking term [m^2/s^2]: it pays 1/e at a squared error of this (legged_gym's 0.25)."""
    yaw_rate_sigma: float = 0.25
    """Width of the yaw-rate tracking term [rad^2/s^2]."""

    def weight(self, term: str) -> float:
        """The weight of reward term ``term`` (a name of ``TERM_NAMES``)."""
        return float(getattr(self, f"{term}_weight"))

    @property
    def active_terms(self) -> tuple[str, ...]:
        """The terms with a positive weight, in column order (the ones the env launches)."""
        return tuple(term for term in TERM_NAMES if self.weight(term) > 0.0)

    @property
    def active_weights(self) -> dict[str, float]:
        """Term -> weight of the terms with a positive weight, in column order."""
        return {term: self.weight(term) for term in self.active_terms}

    def __post_init__(self):
        for f in fields(self):
            if f.name.endswith("_weight") or f.name.endswith("_sigma"):
                value = getattr(self, f.name)
                if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0.0:
                    raise ValueError(f"RewardConfig.{f.name} must be finite and >= 0, got {value}")
        for name in ("lin_vel_sigma", "yaw_rate_sigma"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"RewardConfig.{name} must be > 0, got {getattr(self, name)}")


@dataclass(kw_only=True)
class CommandConfig:
    """Velocity commands (v_x, v_y, yaw rate) per env in the base's heading frame (not in the paper).

    With ``enabled``, each env draws a command at the start of its episode and every ``resampling_time_s``
    (``kernels/commands.py``), the command is in the observation (its last 3 entries) and the tracking terms can
    read it. Off (the default): no command, the paper's observation.
    """

    enabled: bool = False
    """Draw commands, observe them."""
    resampling_time_s: float = 5.0
    """A new command this often [s] (and at every reset): four per 20 s episode."""
    lin_vel_x: list[float] = field(default_factory=lambda: [-1.0, 1.5])
    """Range [lo, hi] of the forward command v_x [m/s] (the tracking goal's)."""
    lin_vel_y: list[float] = field(default_factory=lambda: [-0.5, 0.5])
    """Range [lo, hi] of the lateral command v_y [m/s] (+ left)."""
    yaw_rate: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    """Range [lo, hi] of the yaw-rate command [rad/s] (+ counter-clockwise seen from above)."""
    zero_fraction: float = 0.1
    """Probability that a draw is the zero command (stand or step in place): uniform ranges alone almost never give
    it, and a user needs it to work."""

    def __post_init__(self):
        if not math.isfinite(self.resampling_time_s) or self.resampling_time_s <= 0.0:
            raise ValueError(f"CommandConfig.resampling_time_s must be > 0 s, got {self.resampling_time_s}")
        for name in ("lin_vel_x", "lin_vel_y", "yaw_rate"):
            pair = getattr(self, name)
            if (
                not isinstance(pair, (list, tuple))
                or len(pair) != 2
                or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in pair)
                or pair[0] > pair[1]
            ):
                raise ValueError(f"CommandConfig.{name} must be a range [lo, hi] with lo <= hi, got {pair!r}")
            setattr(self, name, [float(pair[0]), float(pair[1])])
        if not 0.0 <= self.zero_fraction <= 1.0:
            raise ValueError(f"CommandConfig.zero_fraction must be in [0, 1], got {self.zero_fraction}")


@dataclass(kw_only=True)
class TerminationConfig:
    """When an episode ends in a fall, relative to each robot's size."""

    min_height_fraction: float = 0.5
    """A fall: base height below this fraction of the robot's nominal standing height."""
    max_tilt: float = 1.0
    """A fall: angle between the base's z axis and the world's z axis above this [rad]."""
    base_contact_height: float = 0.005
    """A fall: the base box's lowest corner below this height [m] (the base touches the ground)."""

    def __post_init__(self):
        if not 0.0 < self.min_height_fraction < 1.0:
            raise ValueError(f"TerminationConfig.min_height_fraction must be in (0, 1), got {self.min_height_fraction}")
        if not 0.0 < self.max_tilt <= math.pi:
            raise ValueError(f"TerminationConfig.max_tilt must be in (0, pi] rad, got {self.max_tilt}")
        if not 0.0 <= self.base_contact_height < 0.1:
            raise ValueError(
                f"TerminationConfig.base_contact_height must be in [0, 0.1) m, got {self.base_contact_height}"
            )


@dataclass(kw_only=True)
class ResetConfig:
    """Randomization of a reset (seeded): uniform in +/- the given half-ranges."""

    yaw_range: float = 0.1
    """Half-range of the base yaw at reset [rad]."""
    joint_noise: float = 0.05
    """Half-range of the noise added to each nominal joint angle [rad]."""
    drop_height: float = 0.01
    """The base starts this far above its nominal standing height [m]."""
    random_phase: bool = True
    """Start each leg's oscillator at a random phase in [0, 2 pi) (else 0)."""
    start_in_gait: bool = False
    """Start the legs' phases in the pattern of ``cpg.coupling_gait`` (a trot: FR and HL half a cycle from FL),
    shifted together by one phase, random with ``random_phase`` (else 0), instead of one phase per leg. Beyond the
    paper, which is silent on the start: from independent random phases a coupled, smoothed policy spends its first
    second bringing the legs into step, and LittleDog, A1 and Aliengo fall doing so (docs/results.md, "Starting in
    the gait"). A controller on hardware starts its oscillators where it likes, so this costs a user nothing."""
    spread_time_outs: bool = False
    """After a fall (and at the start), draw the new episode's time-out uniformly in [1, episode_length] control
    steps instead of the full length (``reset_done_worlds`` in ``kernels/env_step.py``). Training configs set it:
    the mass falls of the first iterations otherwise line all envs' time-outs up for the rest of the run (every
    ``episode_length_s`` most envs reset at once). Our choice, the paper being silent; episodes after a time-out
    keep the full length."""

    def __post_init__(self):
        for name in ("yaw_range", "joint_noise", "drop_height"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"ResetConfig.{name} must be finite and >= 0, got {value}")


@dataclass(kw_only=True)
class EnvConfig:
    """The vectorized env over a mix of robots."""

    robots: dict[str, int] = field(default_factory=_all_robots)
    """Robot name -> number of envs of that robot (default: all 16, one each)."""
    device: str = "cpu"
    """Warp/torch device: ``cpu`` or ``cuda:N``."""
    seed: int = 0
    """Seed of the reset randomization."""
    v_max: float = 1.5
    """Forward velocity above which progress is not rewarded [m/s]."""
    episode_length_s: float = 20.0
    """Time-out [s]."""
    control_dt: float = 0.01
    """Policy period [s] (100 Hz)."""
    physics_dt: float = 0.001
    """Physics, CPG and PD period [s] (1 kHz)."""
    pd_velocity_feedforward: bool = True
    """Joint PD tracks the IK targets' rate as well as their angle (our choice; False: the paper's
    ``Kp (q* - q) - Kd q'``, which lags a moving target by Kd / Kp, up to 0.1 s on Dog3)."""
    observe_heading: bool = False
    """Append the yaw turned since reset, as (cos, sin), to the observation (``kernels/observation_layout.py``,
    ``HEADING_OBS_DIM``; our addition: the paper's observation has no heading)."""
    actor_observes_lin_vel: bool = True
    """The actor's observation holds the base's linear velocity (``root_lin_vel_b``). False ("estimator-free"; not
    the paper's): the actor's observation (``get_observations()["policy"]``) leaves that block out, since a robot
    measures it only through a state estimator, while the critic's keeps the full observation (rsl-rl's observation
    groups). ``manyquad export`` records the setting in the ONNX metadata, from which ``manyquad.policy.deploy``
    assembles the observation without that block."""
    steering: bool = False
    """Pattern formation that steers (for velocity commands; not the paper's): each leg strides along its own
    horizontal direction, set by 8 more action entries (``kernels/action_layout.py``, ``kernels/pattern.py``). Off: the
    paper's 8 actions, every foot striding along x."""
    ground_contact: str = "all"
    """Which shapes collide (``sim.terrain_config.GROUND_CONTACTS``): ``all`` (the paper's robots as authored), or
    ``feet_and_base``: the solver sees 5 shapes per robot instead of 13 or 17 (faster on a GPU); a leg's links then
    pass through the ground, so a policy trained so is checked with ``all`` (``manyquad play``)."""
    pd_gain_scale: dict[str, float] = field(default_factory=dict)
    """Robot name -> factor on its Table I Kp, Kd times the factor's square root (beyond the paper; empty: the
    paper's gains). For a robot whose joints are too soft for its weight to walk on a constant CPG command
    (Laikago, docs/results.md "No policy: which constant CPG commands walk each robot"). Each name must be a robot
    (a misspelt one is refused) but need not be in ``robots``, so that a config of all 16 can be played on a few."""
    frequency_max_hz: dict[str, float] = field(default_factory=dict)
    """Robot name -> the top of its frequency command's range [Hz] (beyond the paper, whose range is [0, 5] Hz for
    every robot; a robot not named keeps 5). Trained policies sit at the top of the range, so for a robot whose best
    constant CPG command lies elsewhere (Spot-Micro 6 Hz, B1 3 Hz; docs/results.md, "A frequency ceiling per robot").
    The names are checked as ``pd_gain_scale``'s; the observation keeps the paper's scale (omega / 2 pi 5 Hz)."""
    use_graph: bool = True
    """Capture the whole control step as one graph (CUDA graph on GPU, Warp's replay on CPU)."""
    robot_dirs: list[str] = field(default_factory=list)
    """Folders of robot ``.usda`` files: a name in ``robots`` that is not a library robot is ``<dir>/<name>.usda``
    in the first folder that holds it (a robot can also be named by its file's path directly)."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    reset: ResetConfig = field(default_factory=ResetConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    cpg: CpgConfig = field(default_factory=CpgConfig)
    perturbations: PerturbationConfig = field(default_factory=PerturbationConfig)

    def __post_init__(self):
        if not self.robots:
            raise ValueError("EnvConfig.robots must name at least one robot")
        if self.ground_contact not in GROUND_CONTACTS:
            raise ValueError(f"EnvConfig.ground_contact must be one of {GROUND_CONTACTS}, got {self.ground_contact!r}")
        from manyquad.robots.usd_reader import check_robot_ref  # (imports pxr and newton: only when checked)

        for folder in self.robot_dirs:
            if not Path(folder).expanduser().is_dir():
                raise ValueError(f"EnvConfig.robot_dirs: {folder!r} is not a folder")

        def check_name(key: str, name: str) -> None:
            try:  # a misspelt name in pd_gain_scale or frequency_max_hz would otherwise do nothing
                check_robot_ref(name, self.robot_dirs)
            except ValueError as err:
                raise ValueError(f"EnvConfig.{key}: {err}") from None

        for name, count in self.robots.items():
            check_name("robots", name)
            if not isinstance(count, int) or isinstance(count, bool) or count < 1:
                raise ValueError(f"EnvConfig.robots[{name!r}] must be a positive integer, got {count!r}")
        for name, scale in self.pd_gain_scale.items():
            check_name("pd_gain_scale", name)
            if isinstance(scale, bool) or not isinstance(scale, int | float) or not (0.0 < scale < math.inf):
                raise ValueError(f"EnvConfig.pd_gain_scale[{name!r}] must be a finite positive number, got {scale!r}")
        for name in self.frequency_max_hz:
            check_name("frequency_max_hz", name)
        check_frequency_ceilings(self.frequency_max_hz, self.cpg.frequency_min_hz, "EnvConfig.frequency_max_hz")
        if not (self.device == "cpu" or self.device.startswith("cuda")):
            raise ValueError(f"EnvConfig.device must be 'cpu' or 'cuda[:N]', got {self.device!r}")
        if not 0.0 < self.v_max <= 10.0:
            raise ValueError(f"EnvConfig.v_max must be in (0, 10] m/s, got {self.v_max}")
        if not 0.0 < self.physics_dt <= self.control_dt:
            raise ValueError("EnvConfig.physics_dt must be positive and at most control_dt")
        ratio = self.control_dt / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"EnvConfig.control_dt ({self.control_dt}) must be a multiple of physics_dt")
        if self.cpg.swing_lift_full_hz > 0.0 and not self.steering:
            raise ValueError("EnvConfig.cpg.swing_lift_full_hz scales steering's pattern formation: set steering")
        if not self.commands.enabled:
            needing = [term for term in COMMAND_TERMS if self.reward.weight(term) > 0.0]
            if needing:
                raise ValueError(f"EnvConfig.reward: {', '.join(needing)} track a command: set commands.enabled")
            if self.cpg.stand_on_zero_command:
                raise ValueError(
                    "EnvConfig.cpg.stand_on_zero_command acts under a zero velocity command: set commands.enabled"
                )
        floor = self.cpg.frequency_min_hz > 0.0 and not self.cpg.stand_on_zero_command
        if self.reward.weight("zero_command_frequency") > 0.0 and floor:
            raise ValueError(
                "EnvConfig.reward.zero_command_frequency_weight asks the legs to stop under a zero command, which "
                f"cpg.frequency_min_hz = {self.cpg.frequency_min_hz} forbids: set cpg.stand_on_zero_command"
            )
        observed = {"heading": self.observe_heading, "command": self.commands.enabled}
        observed["root_lin_vel_b"] = self.actor_observes_lin_vel  # the noise is the actor's
        for block in self.perturbations.observation_noise:
            if not observed.get(block, True):
                raise ValueError(f"EnvConfig.perturbations.observation_noise: block {block!r} is not observed")
        if self.episode_length_s < self.control_dt:
            raise ValueError(
                f"EnvConfig.episode_length_s must be at least one control step, got {self.episode_length_s}"
            )

    @property
    def substeps(self) -> int:
        return round(self.control_dt / self.physics_dt)

    @property
    def max_episode_length(self) -> int:
        """Time-out in control steps."""
        return round(self.episode_length_s / self.control_dt)

    @property
    def command_resample_steps(self) -> int:
        """Control steps between two command draws (at least 1)."""
        return max(1, round(self.commands.resampling_time_s / self.control_dt))

    @property
    def num_envs(self) -> int:
        return sum(self.robots.values())

    @property
    def action_size(self) -> int:
        """Entries of the policy's action (``kernels/action_layout.py``)."""
        return action_dim(action_layout(self.steering))

    @property
    def observation_size(self) -> int:
        """Entries of the policy's observation (``kernels/observation_layout.py``)."""
        return layout_dim(observation_layout(self.action_size, self.observe_heading, self.commands.enabled))

    @property
    def actor_observation_size(self) -> int:
        """Entries of the actor's observation: :attr:`observation_size`, less the base's linear velocity without
        ``actor_observes_lin_vel``."""
        dropped = 0 if self.actor_observes_lin_vel else dict(OBS_LAYOUT)["root_lin_vel_b"]
        return self.observation_size - dropped
