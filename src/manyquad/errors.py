"""The project's own errors: bad input (a file, a field, an argument) that the command line reports in one line.

Every error a user can cause and fix derives from :class:`ManyquadError`; its message names the file, the field or
the argument. ``manyquad`` prints such a message without a traceback (``--debug`` shows it), and exits with 2.
"""

from __future__ import annotations


class ManyquadError(Exception):
    """Bad input that the user can fix; the message says what and where."""


class CheckpointError(ManyquadError, ValueError):
    """A checkpoint or exported policy file is missing, unreadable, or does not fit the env it is loaded into."""
