"""Ctrl-C and SIGTERM during training: finish the iteration, checkpoint, stop cleanly.

Inside :func:`stop_requests`, the first SIGINT or SIGTERM only records the signal; the runner looks at it after
each iteration, writes a checkpoint and ends ``learn``, and the command exits with 128 + the signal's number (130,
143) and no traceback. A second signal while the iteration finishes interrupts at once (KeyboardInterrupt), as a
user pressing Ctrl-C twice expects; the last complete checkpoint stays.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """The signal that asked training to stop, if one did."""

    def __init__(self) -> None:
        self.signum: int | None = None

    @property
    def requested(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name if self.signum is not None else ""

    @property
    def exit_status(self) -> int:
        """The shell's status for a process ended by this signal: 128 + its number."""
        return 128 + self.signum if self.signum is not None else 0

    def handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:  # the second signal: stop now
            raise KeyboardInterrupt
        self.signum = signum
        name = signal.Signals(signum).name
        print(f"\n{name}: stopping after this iteration, with a checkpoint (again: stop at once)", flush=True)


@contextmanager
def stop_requests() -> Iterator[StopRequest]:
    """Catch SIGINT and SIGTERM for the block (in the main thread; elsewhere they are left alone)."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return
    previous = {s: signal.signal(s, request.handle) for s in SIGNALS}
    try:
        yield request
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
