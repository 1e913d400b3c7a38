"""Helpers of the evaluation tests."""

from __future__ import annotations

import contextlib
import io

from manyquad.cli import main


def run_cli(argv: list) -> str:
    """``manyquad ARGV`` in this process; its stdout."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main([str(a) for a in argv])
    assert rc == 0, out.getvalue()
    return out.getvalue()
