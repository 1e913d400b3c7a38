"""How the policy's CPG commands reach the oscillators beyond the paper's mapping: low-pass filters, a frequency
floor, a phase coupling towards a gait and a swing lift that follows the frequency (none of them in the paper; all
off by default). No physics imports: the env config, the numpy deployment controller and the ONNX export all read it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from manyquad.control.constants import F_MAX_HZ, F_MIN_HZ, GAIT_PHASE_OFFSETS

METADATA_PREFIX = "manyquad.cpg."
"""ONNX metadata keys under which ``manyquad export`` records the fields that differ from the paper's CPG
(``manyquad.cpg.frequency_tau_s`` etc.); the deployment controller reads them back (:meth:`CpgConfig.from_metadata`)."""


@dataclass(kw_only=True, frozen=True)
class CpgConfig:
    """Between the policy's CPG commands and the oscillators. Every field at its default: the paper's CPG bit for
    bit."""

    frequency_tau_s: float = 0.0
    """Time constant [s] of a first-order low-pass filter on each leg's frequency command, applied once per control
    step (``kernels/cpg.py``, ``low_pass_command``: ``f += (1 - exp(-control_dt / tau)) (f_cmd - f)``); the
    oscillator runs at, and the observation's ``cpg_omega`` shows, the filtered frequency. 0: off (the command
    itself). A reset starts it at 0 Hz, the command at rest. Without it the trained policies switch each leg between
    0 and 5 Hz from one step to the next; with ``tau`` the policy cannot stop a leg running at ``f`` before its phase
    has advanced another ``2 pi f tau``."""

    amplitude_tau_s: float = 0.0
    """Time constant [s] of the same filter on each leg's amplitude command mu (``mu += gain (mu_cmd - mu)``), once
    per control step; r then converges to the filtered mu. 0: off. A reset starts it at ``MU_MIN``, the command at
    rest. With the frequency filter alone the trained policy moves its modulation to the amplitude and swings mu
    between its bounds within a stride (docs/results.md, "The filter trained in")."""

    frequency_min_hz: float = F_MIN_HZ
    """Lowest frequency command [Hz]: the action's frequency entry in [-1, 1] maps onto [frequency_min_hz, 5 Hz]
    (``kernels/cpg.py``, ``action_to_cpg_command``). The paper's 0 lets a policy stop its oscillators and stand;
    the commanded CPU runs learned exactly that, under every command (docs/results.md). Above 0 every leg keeps
    stepping, and a zero command means stepping in place."""

    stand_on_zero_command: bool = False
    """With a floor (``frequency_min_hz`` > 0) and velocity commands: where an env's command is exactly (0, 0, 0),
    its frequency command maps onto [0, 5 Hz] again, so that the policy can stop its legs and stand there, while
    every other command keeps the floor (``kernels/cpg.py``, ``action_to_cpg_command``). Under the floor alone
    the GPU omni policy steps in place and drifts at up to 0.09 m/s (docs/results.md, "The GPU run")."""

    swing_lift_full_hz: float = 0.0
    """With steering (``[env] steering``): the frequency [Hz] at and above which a leg's swing lift and stance depth
    are full; below it both scale with the leg's frequency, ``min(1, f / swing_lift_full_hz)`` (``kernels/pattern.py``,
    ``swing_lift``), so that a leg stopped under ``stand_on_zero_command`` stands on its foot at -h instead of
    holding it in the air wherever its phase stopped. 0: off (the paper's lift at every frequency). At or below
    ``frequency_min_hz`` it acts only where the floor is lifted (the zero command) and leaves walking unchanged."""

    phase_coupling: float = 0.0
    """Weight w [rad/s] of a coupling between the four oscillators' phases that pulls them towards
    ``coupling_gait``: ``theta_i' = omega_i + w sum_{j != i} sin(theta_j - theta_i - (psi_j - psi_i))``
    (``kernels/cpg.py``, ``coupled_oscillator_step``); a small phase error decays at rate ``4 w``. 0: off, the
    paper's uncoupled oscillators ("we do not consider explicit phase coupling"). Without it the policy can bring
    legs into step only by stopping some and running others (the bang-bang frequencies of the first trained
    policies), and LittleDog tips over while its random initial phases are still far from the trot
    (docs/results.md)."""

    coupling_gait: str = "trot"
    """The gait ``phase_coupling`` pulls towards: a key of ``control.constants.GAIT_PHASE_OFFSETS`` (trot, pace, bound,
    pronk, walk). Read only where ``phase_coupling`` > 0."""

    def __post_init__(self):
        def finite(value) -> bool:
            return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)

        for name in ("frequency_tau_s", "amplitude_tau_s"):
            tau = getattr(self, name)
            if not finite(tau) or tau < 0.0:
                raise ValueError(f"CpgConfig.{name} must be finite and >= 0 s (0: off), got {tau!r}")
        if not finite(self.phase_coupling) or self.phase_coupling < 0.0:
            raise ValueError(
                f"CpgConfig.phase_coupling must be finite and >= 0 rad/s (0: off), got {self.phase_coupling!r}"
            )
        if self.coupling_gait not in GAIT_PHASE_OFFSETS:
            raise ValueError(
                f"CpgConfig.coupling_gait must be one of {', '.join(GAIT_PHASE_OFFSETS)}, got {self.coupling_gait!r}"
            )
        f_min = self.frequency_min_hz
        if not finite(f_min) or not F_MIN_HZ <= f_min < F_MAX_HZ:
            raise ValueError(
                f"CpgConfig.frequency_min_hz must lie in [{F_MIN_HZ}, {F_MAX_HZ}) Hz (the frequency command's range),"
                f" got {f_min!r}"
            )
        lift = self.swing_lift_full_hz
        if not finite(lift) or not 0.0 <= lift <= F_MAX_HZ:
            raise ValueError(f"CpgConfig.swing_lift_full_hz must lie in [0, {F_MAX_HZ}] Hz (0: off), got {lift!r}")
        if not isinstance(self.stand_on_zero_command, bool):
            raise ValueError(
                f"CpgConfig.stand_on_zero_command must be true or false, got {self.stand_on_zero_command!r}"
            )
        if self.stand_on_zero_command and f_min == F_MIN_HZ:
            raise ValueError(
                "CpgConfig.stand_on_zero_command lifts the frequency floor under a zero command: it needs"
                f" frequency_min_hz > {F_MIN_HZ} Hz, got {f_min!r}"
            )

    def to_metadata(self) -> dict[str, str]:
        """The fields that differ from their defaults, as ``{METADATA_PREFIX + name: repr(value)}`` (empty for the
        paper's CPG)."""
        default = CpgConfig()
        return {
            METADATA_PREFIX + f.name: _metadata_value(getattr(self, f.name))
            for f in fields(self)
            if getattr(self, f.name) != getattr(default, f.name)
        }

    @classmethod
    def from_metadata(cls, metadata: Mapping[str, str], source: str = "metadata") -> CpgConfig:
        """Inverse of :meth:`to_metadata`: fields absent from ``metadata`` keep their defaults; other keys are
        ignored. A value that is not a number raises ``ValueError`` naming the key and ``source``."""
        values: dict[str, Any] = {}  # float fields and bool flags
        for f in fields(cls):
            key = METADATA_PREFIX + f.name
            if key in metadata and f.type == "str":
                values[f.name] = metadata[key]
            elif key in metadata:
                try:
                    value = float(metadata[key])
                except ValueError:
                    raise ValueError(f"{source}: {key} must be a number, got {metadata[key]!r}") from None
                if f.type == "bool":  # written as 1.0 / 0.0
                    if value not in (0.0, 1.0):
                        raise ValueError(f"{source}: {key} must be 1.0 or 0.0 (a flag), got {metadata[key]!r}")
                    values[f.name] = value == 1.0
                else:
                    values[f.name] = value
        try:
            return cls(**values)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None


FREQUENCY_CEILING_LIMIT_HZ = 20.0
"""The highest ceiling a robot's frequency command may have [Hz]: 50 physics steps of 1 ms per cycle, and a fifth of
a cycle per 10 ms control step."""


def check_frequency_ceilings(ceilings: Mapping[str, float], f_min_hz: float, source: str) -> None:
    """Raise ``ValueError`` naming ``source`` and the robot unless every ceiling [Hz] is a number in
    (``f_min_hz``, ``FREQUENCY_CEILING_LIMIT_HZ``]: the range the frequency action maps onto must not be empty."""
    for name, f_max in ceilings.items():
        number = isinstance(f_max, int | float) and not isinstance(f_max, bool)
        if not number or not f_min_hz < f_max <= FREQUENCY_CEILING_LIMIT_HZ:
            raise ValueError(
                f"{source}[{name!r}] must be a number in ({f_min_hz}, {FREQUENCY_CEILING_LIMIT_HZ}] Hz (above the"
                f" frequency floor), got {f_max!r}"
            )


def _metadata_value(value: float | bool | str) -> str:
    """A field's value as metadata text: a name as itself, a number or a flag as ``repr(float)`` (a flag as 1.0)."""
    return value if isinstance(value, str) else repr(float(value))
