"""Checked command-line arguments: argparse ``type=`` callables, and output paths checked before any work.

A bad value stops the command at parsing with argparse's two lines (usage, then ``argument --x: ...``), before
anything is simulated or written.
"""

from __future__ import annotations

import argparse
import math
import re
import tempfile
from pathlib import Path

DEVICE_PATTERN = re.compile(r"cpu|cuda(:\d+)?")


def checkpoint(text: str) -> Path:
    """A ``--checkpoint``: a task's name stands for its shipped policy (``policies/<task>.pt``), else a path."""
    from manyquad.policy.tasks import resolve_checkpoint

    return resolve_checkpoint(text)


def env_factory(text: str) -> str:
    """An ``--env-factory``: ``module.path:callable``, imported now (before a run folder is made or an env built)."""
    from manyquad.policy.env_factory import resolve_env_factory

    try:
        resolve_env_factory(text)
    except (ImportError, AttributeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(f"{text}: {exc}") from None
    return text


def positive_float(text: str) -> float:
    value = _number(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text}")
    return value


def non_negative_float(text: str) -> float:
    value = _number(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text}")
    return value


def grid_count(text: str) -> int:
    """A number of grid values spanning an interval: an integer >= 2 (its two ends at least)."""
    value = positive_int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f"must be an integer >= 2 (the grid's two ends at least), got {text}")
    return value


def load_list(text: str) -> list[float]:
    """Loads [kg] separated by commas, each a finite number >= 0."""
    return _non_negative_list(text, "load [kg]")


def roughness_list(text: str) -> list[float]:
    """Heightfield roughness levels [m, peak to peak] separated by commas, each a finite number >= 0."""
    return _non_negative_list(text, "roughness [m]")


def _non_negative_list(text: str, what: str) -> list[float]:
    items = [item.strip() for item in text.split(",") if item.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"must name at least one {what}, got {text!r}")
    return [non_negative_float(item) for item in items]


COMMAND_WORDS = ("zero", "random", "goal")
"""The words ``play --command`` takes besides ``VX,VY,WZ``."""


def play_command(text: str) -> tuple[float, float, float] | str:
    """:func:`velocity_command` or one of :data:`COMMAND_WORDS`."""
    if text.strip() in COMMAND_WORDS:
        return text.strip()
    try:
        return velocity_command(text)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{exc} (or one of {', '.join(COMMAND_WORDS)})") from None


def velocity_command(text: str) -> tuple[float, float, float]:
    """``VX,VY,WZ``: v_x [m/s], v_y [m/s], yaw rate [rad/s], finite (``evaluation.commands.parse_command``)."""
    from manyquad.evaluation.commands import CommandError, parse_command

    try:
        return parse_command(text)
    except CommandError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def perturbation(text: str) -> dict:
    """A ``--perturb NAME=VALUE``: PerturbationConfig fields (``perturbation_config.perturbation_term``)."""
    from manyquad.envs.perturbation_config import perturbation_term

    try:
        return perturbation_term(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def device(text: str) -> str:
    """``cpu`` or ``cuda[:N]``, and the CUDA device must exist on this machine."""
    if not DEVICE_PATTERN.fullmatch(text):
        raise argparse.ArgumentTypeError(f"must be cpu or cuda[:N], got {text!r}")
    if text.startswith("cuda"):
        import torch

        index = int(text.split(":")[1]) if ":" in text else 0
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if index >= count:
            raise argparse.ArgumentTypeError(f"{text}: this machine has {count} CUDA device(s); use cpu")
    return text


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp")
"""What a figure output may end in: the formats matplotlib's default (Agg) canvas writes."""


def figure_file(text: str) -> Path:
    """A figure output (``-o``/``--figure``): a file ending in one of :data:`FIGURE_SUFFIXES`, not a folder."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a folder; name the figure file (e.g. {path / 'figure.png'})")
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise argparse.ArgumentTypeError(f"{text}: a figure must end in {', '.join(FIGURE_SUFFIXES)}")
    return path


def check_writable_file(path: Path, what: str) -> None:
    """Fail now, before the work, if ``path`` cannot be written: a folder, under a file, or in a place where no file
    can be made (read-only, ``/proc``). Missing folders are fine (the commands create them); nothing is left
    behind by the check."""
    from manyquad.errors import ManyquadError

    if path.is_dir():
        raise ManyquadError(f"{what} {path}: is a folder, not a file")
    if path.exists():
        try:
            with path.open("ab"):  # appends nothing: the file stays as it is
                pass
        except OSError as exc:
            raise ManyquadError(f"{what} {path}: not writable ({exc.strerror or exc})") from None
    try:
        check_writable_dir(path.parent, "its folder")
    except ManyquadError as exc:
        raise ManyquadError(f"{what} {path}: {exc}") from None


def check_writable_dir(path: Path, what: str) -> None:
    """Fail now if the folder ``path`` cannot be created or written: a temporary file is made (and removed) in it,
    or in its nearest existing folder when it is still to be created (``os.access`` says yes to root anywhere,
    ``/proc`` included)."""
    from manyquad.errors import ManyquadError

    if path.exists() and not path.is_dir():
        raise ManyquadError(f"{what} {path}: exists and is not a folder")
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ManyquadError(f"{what} {path}: {existing} is not a folder")
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=".manyquad-check-", delete=True):
            pass
    except OSError as exc:
        raise ManyquadError(f"{what} {path}: {existing} is not writable ({exc.strerror or exc})") from None
