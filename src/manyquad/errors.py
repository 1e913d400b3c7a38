"""The project's own errors: bad input (a file, a field, an argument) that the command line reports in one line.

Every error a user can cause and fix derives from :class:`ManyquadError`; its message names the file, the field or
the argument. ``manyquad`` prints such a message without a traceback (``--debug`` shows it), and exits with 2: the
command line's one error boundary (``manyquad.cli.main``). Code below the command line raises these errors, or
turns the ``ValueError`` of a bad value into one where a command calls it (:func:`as_user_error`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


class ManyquadError(Exception):
    """Bad input that the user can fix; the message says what and where."""


class CheckpointError(ManyquadError, ValueError):
    """A checkpoint or exported policy file is missing, unreadable, or does not fit the env it is loaded into."""


class UsageError(ManyquadError, ValueError):
    """A command's arguments that do not fit together, or that name what is not there."""


@contextmanager
def as_user_error(*kinds: type[Exception]) -> Iterator[None]:
    """Inside the block, an exception of one of ``kinds`` (e.g. the ``ValueError`` of an unknown robot name) becomes
    a :class:`UsageError` with the same message, for the command line's error boundary; the original stays its
    cause (``--debug``)."""
    try:
        yield
    except ManyquadError:
        raise
    except kinds as exc:
        raise UsageError(str(exc)) from exc
