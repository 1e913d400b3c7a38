"""Velocity commands given from outside (``manyquad play --command``): one fixed command, or a timed sequence of
them read from a TOML file, turned into one command per control step.

A command is (v_x [m/s], v_y [m/s], yaw rate [rad/s]) in the base's heading frame, as the env observes it
(``EnvConfig.commands``, ``kernels/commands.py``). A command file is a list of segments, each held for its
duration, in order::

    [[segment]]            # walk forward
    duration = 4.0         # [s], > 0
    vx = 0.8               # [m/s]; an omitted component is 0
    [[segment]]            # sideways, to the left
    duration = 3.0
    vy = 0.4
    [[segment]]            # turn in place, counter-clockwise
    duration = 3.0
    wz = 0.8               # [rad/s]
    [[segment]]            # stop
    duration = 2.0

No torch, no warp: numpy and the standard library only.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

COMPONENTS = ("vx", "vy", "wz")
"""A command's components, as a command file names them: v_x [m/s], v_y [m/s], yaw rate [rad/s]."""


class CommandError(ValueError):
    """A malformed command or command file; the message names the argument, or the file and the field."""


@dataclass(frozen=True)
class CommandSegment:
    """One command held for ``duration_s``."""

    duration_s: float
    """How long the command holds [s], > 0."""
    command: tuple[float, float, float]
    """(v_x [m/s], v_y [m/s], yaw rate [rad/s]) in the heading frame."""


def parse_command(text: str) -> tuple[float, float, float]:
    """``VX,VY,WZ`` (three finite numbers separated by commas) -> (v_x, v_y, yaw rate)."""
    items = [item.strip() for item in text.split(",")]
    if len(items) != 3:
        raise CommandError(f"a command is VX,VY,WZ (three numbers separated by commas), got {text!r}")
    values = []
    for name, item in zip(COMPONENTS, items, strict=True):
        try:
            value = float(item)
        except ValueError:
            raise CommandError(f"{name} in {text!r}: not a number: {item!r}") from None
        if not math.isfinite(value):
            raise CommandError(f"{name} in {text!r}: must be finite, got {item!r}")
        values.append(value)
    return values[0], values[1], values[2]


def load_command_file(path: str | Path) -> list[CommandSegment]:
    """The segments of a command file (format: this module's docstring); :class:`CommandError` naming the file and
    the field for a missing file, bad TOML, an unknown key, a non-finite number or a duration <= 0."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CommandError(f"{path}: no such command file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CommandError(f"{path}: unreadable command file ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CommandError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(data) - {"segment"})
    if unknown:
        raise CommandError(f"{path}: unknown key {unknown[0]!r} (a command file holds [[segment]] tables only)")
    segments = data.get("segment")
    if not isinstance(segments, list) or not segments:
        raise CommandError(f"{path}: no [[segment]] (each: duration [s] and vx, vy, wz)")
    return [_segment(path, i, table) for i, table in enumerate(segments)]


def _segment(path: Path, index: int, table: object) -> CommandSegment:
    where = f"{path}: segment[{index}]"
    if not isinstance(table, dict):
        raise CommandError(f"{where}: must be a table ([[segment]]), got {table!r}")
    unknown = sorted(set(table) - {"duration", *COMPONENTS})
    if unknown:
        raise CommandError(f"{where}.{unknown[0]}: unknown key (known: duration, {', '.join(COMPONENTS)})")
    if "duration" not in table:
        raise CommandError(f"{where}.duration: missing (the segment's length [s])")
    values = {key: _number(where, key, table.get(key, 0.0)) for key in ("duration", *COMPONENTS)}
    if values["duration"] <= 0.0:
        raise CommandError(f"{where}.duration: must be > 0 [s], got {values['duration']:g}")
    return CommandSegment(values["duration"], (values["vx"], values["vy"], values["wz"]))


def _number(where: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CommandError(f"{where}.{key}: must be a number, got {value!r}")
    if not math.isfinite(value):
        raise CommandError(f"{where}.{key}: must be finite, got {value!r}")
    return float(value)


def total_duration(segments: list[CommandSegment]) -> float:
    """The sequence's length [s]."""
    return sum(segment.duration_s for segment in segments)


def command_per_step(segments: list[CommandSegment], steps: int, control_dt: float) -> np.ndarray:
    """The command of each of ``steps`` control steps, (steps, 3): step ``i`` (time ``i control_dt`` [s]) takes the
    segment that holds at that time; past the last segment's end the last command holds."""
    ends = np.cumsum([segment.duration_s for segment in segments])
    times = np.arange(steps) * control_dt
    # A step starting within rounding of a segment's end belongs to the next segment.
    index = np.minimum(np.searchsorted(ends, times + 1e-9 * control_dt, side="right"), len(segments) - 1)
    commands = np.array([segment.command for segment in segments], dtype=np.float64)
    return commands[index]
