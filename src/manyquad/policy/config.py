"""Training configs: TOML read into typed dataclasses; every error names the file, the section and the key.

A config file has four sections (``train/configs/*.toml``):

- ``[env]`` maps onto :class:`manyquad.envs.config.EnvConfig`, key for key, except that the robots may be given
  either as a table ``[env.robots]`` (name -> number of envs) or as a list ``robots = [...]`` together with
  ``envs_per_robot``; the sub-tables (``[env.reward]``, ``[env.termination]``, ``[env.reset]``, ``[env.cpg]``, ...)
  map onto EnvConfig's own sub-configs;
- ``[ppo]``: rsl-rl's PPO arguments, under rsl-rl's own names, ``device_schedule`` (which update runs them) and
  ``cuda_graph`` (whether that update replays its minibatch step as a CUDA graph)
  (:class:`PPOSection`);
- ``[policy]``: the actor and critic MLPs and the action noise (:class:`PolicySection`);
- ``[runner]``: rollout length, length of the run, checkpoints (:class:`RunnerSection`);
- ``[[phases]]`` (optional): from a fraction of the run on, another entropy coefficient and other reward weights
  (:class:`manyquad.policy.phases.PhaseSection`).

A file may start from another (``extends = "paper"``, :func:`load_config`) and give only what it changes.
The same loader reads the resolved config that a run writes as JSON (``config_from_dict``), so a resumed run is
validated exactly like a new one.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from manyquad.envs.config import EnvConfig, RewardConfig
from manyquad.errors import ManyquadError
from manyquad.policy.phases import PhaseSection, phase_values

DEVICE_PATTERN = re.compile(r"cpu|cuda(:\d+)?")
"""Devices a config may name (Warp and torch both accept these spellings)."""
ACTIVATIONS = ("elu", "selu", "relu", "crelu", "lrelu", "tanh", "sigmoid", "softplus", "gelu", "swish", "mish")
"""rsl-rl's activation names (``rsl_rl.utils.resolve_nn_activation``)."""
OPTIMIZERS = ("adam", "adamw", "sgd", "rmsprop")
"""rsl-rl's optimizer names (``rsl_rl.utils.resolve_optimizer``)."""


class ConfigError(ManyquadError, ValueError):
    """A training config has an unknown section or key, a missing key, or a value of the wrong type or range."""


class FieldError(ValueError):
    """One field of a config section is invalid; the loader adds the file and the section to the message."""

    def __init__(self, owner: str, key: str, message: str):
        self.owner = owner
        self.key = key
        self.message = message
        super().__init__(f"{owner}.{key}: {message}")


def _check_int(owner: object, key: str, minimum: int) -> None:
    value = getattr(owner, key)
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise FieldError(type(owner).__name__, key, f"must be {kind}, got {value!r}")


def _check_float(owner: object, key: str, low: float, high: float, *, low_open: bool, high_open: bool) -> None:
    """Check ``getattr(owner, key)`` is a finite number in the interval and store it as a float."""
    value = getattr(owner, key)
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise FieldError(type(owner).__name__, key, f"must be a number in {interval}, got {value!r}")
    above = value > low if low_open else value >= low
    below = value < high if high_open else value <= high
    if not (math.isfinite(value) and above and below):
        raise FieldError(type(owner).__name__, key, f"must be in {interval}, got {value!r}")
    setattr(owner, key, float(value))


def _check_choice(owner: object, key: str, choices: tuple[str, ...]) -> None:
    value = getattr(owner, key)
    if value not in choices:
        raise FieldError(type(owner).__name__, key, f"must be one of {', '.join(choices)}; got {value!r}")


@dataclass(kw_only=True)
class PPOSection:
    """rsl-rl's PPO arguments (``rsl_rl.algorithms.PPO``), defaults from the paper's Table II; ``device_schedule``
    chooses the update that runs them."""

    num_learning_epochs: int = 5
    """Passes over each batch of samples."""
    num_mini_batches: int = 4
    """Minibatches per epoch (the paper: 98304 / 4 = 24576 samples each)."""
    clip_param: float = 0.2
    """PPO's ratio clip (also the value-function clip), in (0, 1)."""
    gamma: float = 0.99
    """Discount factor per control step, in (0, 1]."""
    lam: float = 0.95
    """GAE lambda (the paper's "GAE discount factor"), in [0, 1]."""
    value_loss_coef: float = 1.0
    """Weight of the value loss (rsl-rl's default; the paper is silent)."""
    entropy_coef: float = 0.01
    """Weight of the entropy bonus."""
    learning_rate: float = 1e-3
    """Adam's initial learning rate [1/update]; the adaptive schedule keeps it in [1e-5, 1e-2]."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip (rsl-rl's default; the paper is silent)."""
    use_clipped_value_loss: bool = True
    """Clip the value-function update like the policy ratio (rsl-rl's default)."""
    schedule: str = "adaptive"
    """``adaptive`` (scale the learning rate by 1.5 to keep the KL near ``desired_kl``) or ``fixed``."""
    desired_kl: float = 0.01
    """Target KL divergence of the adaptive schedule."""
    normalize_advantage_per_mini_batch: bool = False
    """Normalize advantages per minibatch instead of per batch (rsl-rl's default: per batch)."""
    optimizer: str = "adam"
    """rsl-rl optimizer name."""
    device_schedule: bool = True
    """Our switch, not an rsl-rl argument: run PPO's update without reading the device back per minibatch
    (``manyquad.training.ppo.DevicePPO``: the adaptive learning rate as a device tensor, fused Adam, the losses
    read once per update; rsl-rl's numbers, needs ``adam`` or ``adamw``). ``false``: rsl-rl's own ``PPO.update``.
    Checkpoints of either load in the other."""
    cuda_graph: bool = True
    """Ours too, for ``device_schedule``: on a CUDA device, replay each minibatch step of the update as one captured
    CUDA graph (the same numbers, a fraction of the kernel launches). Elsewhere (the CPU, ``torchrun``, recurrent
    models) the update runs eagerly whatever this says."""

    def __post_init__(self):
        _check_int(self, "num_learning_epochs", 1)
        _check_int(self, "num_mini_batches", 1)
        _check_float(self, "clip_param", 0.0, 1.0, low_open=True, high_open=True)
        _check_float(self, "gamma", 0.0, 1.0, low_open=True, high_open=False)
        _check_float(self, "lam", 0.0, 1.0, low_open=False, high_open=False)
        _check_float(self, "value_loss_coef", 0.0, math.inf, low_open=False, high_open=True)
        _check_float(self, "entropy_coef", 0.0, math.inf, low_open=False, high_open=True)
        _check_float(self, "learning_rate", 0.0, 1.0, low_open=True, high_open=False)
        _check_float(self, "max_grad_norm", 0.0, math.inf, low_open=True, high_open=True)
        _check_choice(self, "schedule", ("adaptive", "fixed"))
        _check_float(self, "desired_kl", 0.0, math.inf, low_open=True, high_open=True)
        _check_choice(self, "optimizer", OPTIMIZERS)
        if not isinstance(self.device_schedule, bool):
            raise FieldError("PPOSection", "device_schedule", f"must be true or false, got {self.device_schedule!r}")
        if not isinstance(self.cuda_graph, bool):
            raise FieldError("PPOSection", "cuda_graph", f"must be true or false, got {self.cuda_graph!r}")
        if self.device_schedule and self.optimizer not in ("adam", "adamw"):
            raise FieldError(
                "PPOSection", "device_schedule", f"needs optimizer adam or adamw, got {self.optimizer!r}: set it false"
            )


@dataclass(kw_only=True)
class PolicySection:
    """Actor and critic networks (rsl-rl ``MLPModel``) and the Gaussian action noise."""

    actor_hidden_dims: list[int] = field(default_factory=lambda: [512, 256, 128])
    """Hidden layer widths of the actor MLP (the paper: [512, 256, 128])."""
    critic_hidden_dims: list[int] = field(default_factory=lambda: [512, 256, 128])
    """Hidden layer widths of the critic MLP (the paper gives one architecture; we use it for both)."""
    activation: str = "elu"
    """Activation of both MLPs."""
    obs_normalization: bool = True
    """Running mean/std normalization of the observations inside both models (our choice; the paper is silent).
    The normalizer is part of the actor's state dict, so ``play`` uses the trained statistics."""
    init_noise_std: float = 1.0
    """Initial standard deviation of the Gaussian action noise, in the policy's raw action units ([-1, 1] after
    the env's clip)."""
    noise_std_type: str = "scalar"
    """``scalar`` (learn the std itself) or ``log`` (learn its logarithm)."""

    def __post_init__(self):
        for key in ("actor_hidden_dims", "critic_hidden_dims"):
            dims = getattr(self, key)
            if not dims or not all(isinstance(d, int) and not isinstance(d, bool) and d >= 1 for d in dims):
                raise FieldError(
                    type(self).__name__, key, f"must be a non-empty list of positive integers, got {dims!r}"
                )
        _check_choice(self, "activation", ACTIVATIONS)
        _check_float(self, "init_noise_std", 0.0, math.inf, low_open=True, high_open=True)
        _check_choice(self, "noise_std_type", ("scalar", "log"))


@dataclass(kw_only=True)
class RunnerSection:
    """Rollouts, length of the run, checkpoints. Give exactly one of ``max_iterations`` and ``total_samples``."""

    num_steps_per_env: int = 24
    """Control steps per env per PPO update (samples per update = envs x this)."""
    max_iterations: int | None = None
    """PPO updates in the whole run."""
    total_samples: float | None = None
    """Samples in the whole run (the paper: 1.4e8); the run makes ``ceil(total_samples / samples per update)``
    updates."""
    save_interval: int = 50
    """Write a checkpoint every this many iterations (and after the last one)."""
    experiment_name: str = "manyquad"
    """Name recorded in the rsl-rl config (and TensorBoard's run name)."""
    random_initial_episode_length: bool = False
    """At the start of ``learn`` (a new run or a resume), set each env's episode clock to a random step of its
    episode (rsl-rl's ``init_at_random_ep_len``). rsl-rl assigns ``env.episode_length_buf``: the env must write that
    into its own buffer (ManyQuadrupedEnv's setter does). Not enough to keep time-outs apart: the mass falls of the
    first iterations line them up again (a fresh GPU run's mean time since reset swung between 4 and 16 s with a
    20 s period); ``[env.reset].spread_time_outs`` does, and the shipped configs use that instead."""
    check_for_nan: bool = True
    """Let rsl-rl stop the run when the env returns a NaN (one host sync per env step, which stalls the GPU; the
    env resets non-finite worlds itself and counts them in ``/env/nan_resets``, and the progress logger stops a run
    whose iteration's mean reward is non-finite)."""
    tf32: bool = False
    """On CUDA, let the networks' float32 matrix products use TF32 tensor cores (10-bit mantissa; torch's
    ``set_float32_matmul_precision("high")``). Speeds up the PPO update; off for the paper's settings."""

    def __post_init__(self):
        _check_int(self, "num_steps_per_env", 1)
        if (self.max_iterations is None) == (self.total_samples is None):
            raise FieldError(type(self).__name__, "max_iterations", "give exactly one of max_iterations, total_samples")
        if self.max_iterations is not None:
            _check_int(self, "max_iterations", 1)
        if self.total_samples is not None:
            _check_float(self, "total_samples", 0.0, math.inf, low_open=True, high_open=True)
        _check_int(self, "save_interval", 1)
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", str(self.experiment_name)):
            raise FieldError(
                type(self).__name__, "experiment_name", f"must match [A-Za-z0-9_.-]+, got {self.experiment_name!r}"
            )


@dataclass(kw_only=True)
class TrainConfig:
    """One training run: the env, PPO, the networks and the runner."""

    name: str
    """Config name (the file's stem, e.g. ``paper``): the default run folder is ``runs/<name>-<timestamp>``."""
    env: EnvConfig
    """The vectorized env (robots, v_max, device, seed, ...); its device is also the device of PPO."""
    ppo: PPOSection = field(default_factory=PPOSection)
    """PPO's arguments (rsl-rl)."""
    policy: PolicySection = field(default_factory=PolicySection)
    """The networks."""
    runner: RunnerSection
    """Rollouts, length of the run, checkpoints."""
    phases: list[PhaseSection] = field(default_factory=list)
    """A curriculum inside the run: from a fraction of its iterations on, other PPO and reward values."""

    def __post_init__(self):
        if self.samples_per_update < self.ppo.num_mini_batches:
            raise FieldError(
                "PPOSection",
                "num_mini_batches",
                f"{self.ppo.num_mini_batches} minibatches of {self.samples_per_update} samples per update",
            )
        _check_phases(self)

    @property
    def samples_per_update(self) -> int:
        """Samples in one PPO batch: envs x steps per env."""
        return self.env.num_envs * self.runner.num_steps_per_env

    @property
    def max_iterations(self) -> int:
        """PPO updates in the whole run (``runner.max_iterations``, or derived from ``runner.total_samples``)."""
        if self.runner.max_iterations is not None:
            return self.runner.max_iterations
        total = self.runner.total_samples
        assert total is not None  # RunnerSection requires exactly one of the two
        return math.ceil(total / self.samples_per_update)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready) that ``config_from_dict`` reads back to an equal config."""
        return dataclasses.asdict(self)

    def with_seed(self, seed: int) -> TrainConfig:
        """The same config with another seed (the env's resets; training seeds torch with it too)."""
        return dataclasses.replace(self, env=dataclasses.replace(self.env, seed=seed))

    def with_device(self, device: str) -> TrainConfig:
        """The same config on another device (``cpu`` or ``cuda[:N]``)."""
        if not DEVICE_PATTERN.fullmatch(device):
            raise ConfigError(f"device: must be 'cpu' or 'cuda[:N]', got {device!r}")
        return dataclasses.replace(self, env=dataclasses.replace(self.env, device=device))


WEIGHT_KEYS = tuple(f.name for f in dataclasses.fields(RewardConfig) if f.name.endswith("_weight"))
"""The ``[env.reward]`` keys a phase may change."""


def _check_phases(cfg: TrainConfig) -> None:
    """Each phase starts inside the run, after the one before, and changes only known weights to valid values."""
    previous = 0.0
    for i, phase in enumerate(cfg.phases):
        where = f"[[phases]] {i + 1}"
        if not previous < phase.start < 1:
            raise ConfigError(f"{where}: start: must be in ({previous:g}, 1), after the phase before: {phase.start!r}")
        previous = phase.start
        if phase.entropy_coef is not None and not (math.isfinite(phase.entropy_coef) and phase.entropy_coef >= 0):
            raise ConfigError(f"{where}: entropy_coef: must be finite and >= 0, got {phase.entropy_coef!r}")
        for key, value in phase.reward.items():
            if key not in WEIGHT_KEYS:
                raise ConfigError(f"{where}: reward.{key}: not a reward weight (known: {', '.join(WEIGHT_KEYS)})")
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{where}: reward.{key}: must be a number, got {value!r}")
    try:
        for values in phase_values(tuple(cfg.phases), cfg.ppo.entropy_coef, cfg.env.reward):
            dataclasses.replace(cfg.env, reward=values.reward)  # the env's own checks (e.g. command terms)
    except ValueError as exc:
        raise ConfigError(f"[[phases]]: {exc}") from None


SECTIONS = {"env": EnvConfig, "ppo": PPOSection, "policy": PolicySection, "runner": RunnerSection}
"""Top-level TOML tables and the dataclass each one is read into."""


def load_config(path: str | Path) -> TrainConfig:
    """Read a TOML training config; the config's name is the file's stem.

    A top-level ``extends = "other"`` (a config name, or a path relative to this file) reads ``other`` first and
    lays this file over it: tables merge key by key, any other value (a number, a list) replaces the base's.
    """
    path = Path(path)
    return config_from_dict(_read_layered(path, ()), name=path.stem, source=path.name)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path.name}: not valid TOML: {exc}") from None


def _read_layered(path: Path, chain: tuple[Path, ...]) -> dict[str, Any]:
    """``path``'s TOML over the file its ``extends`` names (recursively); ``chain``: the files that extend it."""
    data = _read_toml(path)
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{path.name}: extends: must be a config name or a path, got {base!r}")
    base_path = path.parent / base if Path(base).suffix else path.parent / f"{base}.toml"
    if not base_path.exists() and path.parent.name == EXPERIMENTS and not Path(base).suffix:
        base_path = path.parent.parent / f"{base}.toml"  # an experiment extends a task beside its folder
    if not base_path.exists():
        base_path = resolve_config_path(base)
    chain = (*chain, path.resolve())
    if base_path.resolve() in chain:
        names = " -> ".join(p.name for p in (*chain, base_path))
        raise ConfigError(f"{path.name}: extends: a cycle ({names})")
    return _merged(_read_layered(base_path, chain), data)


def _merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` laid over ``base``: tables merge recursively, other values replace."""
    out = dict(base)
    for key, value in over.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def config_from_dict(data: dict[str, Any], *, name: str | None = None, source: str = "<config>") -> TrainConfig:
    """Build and validate a :class:`TrainConfig` from plain data (a parsed TOML file or a saved ``to_dict()``).

    ``name`` overrides a ``name`` key in the data; ``source`` is how errors name the origin (e.g. ``paper.toml``).
    """
    data = dict(data)
    name = name or data.pop("name", None) or "config"
    data.pop("name", None)
    phases = _phases(data.pop("phases", []), source)
    for key, value in data.items():
        if key not in SECTIONS:
            what = "unknown section" if isinstance(value, dict) else "unknown top-level key"
            raise ConfigError(f"{source}: [{key}]: {what} (known: {', '.join(SECTIONS)})")
    if "env" not in data:
        raise ConfigError(f"{source}: [env]: missing section")
    sections = {"env": _build(EnvConfig, _env_table(data["env"], source), "env", source)}
    for key in ("ppo", "policy", "runner"):
        if key in data:
            sections[key] = _build(SECTIONS[key], data[key], key, source)
    if "runner" not in sections:
        raise ConfigError(f"{source}: [runner]: missing section (it must give max_iterations or total_samples)")
    try:
        return TrainConfig(name=name, **sections, phases=phases)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except FieldError as exc:
        section = next(key for key, cls in SECTIONS.items() if cls.__name__ == exc.owner)
        raise ConfigError(f"{source}: [{section}].{exc.key}: {exc.message}") from None


def _phases(tables: Any, source: str) -> list[PhaseSection]:
    """``[[phases]]``: a list of tables, each a :class:`PhaseSection`."""
    if not isinstance(tables, list):
        raise ConfigError(f"{source}: phases: must be an array of tables ([[phases]]), got {tables!r}")
    return [_build(PhaseSection, table, f"phases.{i + 1}", source) for i, table in enumerate(tables)]


def _env_table(table: Any, source: str) -> dict[str, Any]:
    """``[env]`` with its robots normalized to a table name -> count, and its device checked."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [env]: must be a table, got {table!r}")
    table = dict(table)
    robots = table.get("robots")
    per_robot = table.pop("envs_per_robot", None)
    if isinstance(robots, list):
        if per_robot is None:
            raise ConfigError(f"{source}: [env].envs_per_robot: required when robots is a list")
        if not isinstance(per_robot, int) or isinstance(per_robot, bool) or per_robot < 1:
            raise ConfigError(f"{source}: [env].envs_per_robot: must be a positive integer, got {per_robot!r}")
        if not all(isinstance(r, str) for r in robots) or len(set(robots)) != len(robots):
            raise ConfigError(f"{source}: [env].robots: must be a list of distinct robot names, got {robots!r}")
        table["robots"] = dict.fromkeys(robots, per_robot)
    elif per_robot is not None:
        raise ConfigError(f"{source}: [env].envs_per_robot: only allowed when robots is a list of names")
    elif robots is not None and not isinstance(robots, dict):
        raise ConfigError(f"{source}: [env].robots: must be a table name -> count or a list of names, got {robots!r}")
    if isinstance(table.get("robots"), dict):
        for robot, count in table["robots"].items():
            if not isinstance(count, int) or isinstance(count, bool):
                raise ConfigError(f"{source}: [env].robots.{robot}: must be a positive integer, got {count!r}")
    device = table.get("device", "cpu")
    if not isinstance(device, str) or not DEVICE_PATTERN.fullmatch(device):
        raise ConfigError(f"{source}: [env].device: must be 'cpu' or 'cuda[:N]', got {device!r}")
    return table


def _build(cls: type, table: Any, where: str, source: str) -> Any:
    """One section: check keys and value types against the dataclass, then construct it (its own range checks)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [{where}]: must be a table, got {table!r}")
    hints = typing.get_type_hints(cls)
    known = [f.name for f in dataclasses.fields(cls) if f.init]
    kwargs = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"{source}: [{where}].{key}: unknown key (known: {', '.join(known)})")
        if value is not None:  # JSON null (a resolved config's unset option) means "not given"
            kwargs[key] = _typed(
                hints[key], value, f"{where}.{key}" if _is_dataclass(hints[key]) else where, key, source
            )
    try:
        return cls(**kwargs)
    except FieldError as exc:
        raise ConfigError(f"{source}: [{where}].{exc.key}: {exc.message}") from None
    except ValueError as exc:  # EnvConfig and its sub-configs raise plain ValueErrors naming their field
        raise ConfigError(f"{source}: [{where}]: {exc}") from None


def _is_dataclass(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _typed(hint: Any, value: Any, where: str, key: str, source: str) -> Any:
    """``value`` checked against the annotation ``hint`` (the few types configs use); nested tables recurse."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        (hint,) = [h for h in typing.get_args(hint) if h is not type(None)]
    if _is_dataclass(hint):
        return _build(hint, value, where, source)
    origin, ok = typing.get_origin(hint), True
    if hint is bool:
        ok = isinstance(value, bool)
    elif hint is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif hint is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif hint is str:
        ok = isinstance(value, str)
    elif origin is list:
        ok = isinstance(value, list)
    elif origin is dict:
        ok = isinstance(value, dict)
    if not ok:
        name = getattr(hint, "__name__", str(hint))
        raise ConfigError(f"{source}: [{where}].{key}: must be of type {name}, got {value!r}")
    return float(value) if hint is float else value


REPO_CONFIG_DIR = Path(__file__).resolve().parents[3] / "train" / "configs"
"""``train/configs`` of the source tree (an editable install); ``./train/configs`` is looked at first."""
EXPERIMENTS = "experiments"
"""The folder of ``train/configs`` that holds the ablations (``--config experiments/NAME``)."""


def _config_folders() -> tuple[Path, ...]:
    return (Path("train") / "configs", REPO_CONFIG_DIR)


def config_names() -> list[str]:
    """The tasks ``--config NAME`` finds: the ``*.toml`` of ``./train/configs`` and of the source tree's."""
    return sorted({path.stem for folder in _config_folders() if folder.is_dir() for path in folder.glob("*.toml")})


def experiment_names() -> list[str]:
    """The ablations ``--config experiments/NAME`` finds, as ``experiments/NAME``."""
    folders = [folder / EXPERIMENTS for folder in _config_folders()]
    return sorted(
        {f"{EXPERIMENTS}/{path.stem}" for folder in folders if folder.is_dir() for path in folder.glob("*.toml")}
    )


def resolve_config_path(name_or_path: str) -> Path:
    """A config file path as given, or ``<name>.toml`` in ``./train/configs`` or the source tree's (a name with a
    slash, e.g. ``experiments/quick``, is looked up under them too)."""
    path = Path(name_or_path)
    if path.exists() or path.suffix:
        return path
    for folder in _config_folders():
        if (folder / f"{name_or_path}.toml").exists():
            return folder / f"{name_or_path}.toml"
    names = ", ".join(config_names() + experiment_names())
    raise ConfigError(f"no config {name_or_path!r} (a file, or a name in train/configs: {names})")
