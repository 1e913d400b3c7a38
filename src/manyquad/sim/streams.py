"""Topology groups side by side on the GPU: one CUDA stream per group, forked from and joined to a main stream.

The groups' solvers are independent (own model, state and buffers), and one alone does not fill the GPU (at 4096
envs the 3-robot 16-joint group of 768 worlds costs 72 % of the 13-robot group of 3328 worlds per substep). So
each group's work goes on its own stream; the streams wait for the main stream before (fork) and the main stream
waits for them after (join), through events: no host synchronization, and the same calls inside a CUDA graph
capture make parallel branches of the graph. On the CPU there are no streams: every branch is the device itself
and the groups run one after the other.
"""

from __future__ import annotations

import contextlib

import warp as wp


class GroupStreams:
    """A main stream and one stream per branch (branch 0 is the main stream itself)."""

    def __init__(self, device: wp.Device, branches: int):
        if branches < 1:
            raise ValueError(f"GroupStreams needs at least one branch, got {branches}")
        self.main: wp.Stream | None = None
        self._streams: list[wp.Stream | None] = [None] * branches
        self._side: list[wp.Stream] = []  # branches 1.. (the main stream is branch 0)
        if device.is_cpu:
            return
        self.main = wp.Stream(device)
        self._side = [wp.Stream(device) for _ in range(branches - 1)]
        self._streams = [self.main, *self._side]
        # One event per fork and per join edge, created once (recording reuses them; no allocation per step).
        self._fork_events = [wp.Event(device) for _ in range(branches - 1)]
        self._join_events = [wp.Event(device) for _ in range(branches - 1)]

    def on(self, branch: int) -> contextlib.AbstractContextManager:
        """Make ``branch``'s stream Warp's current one (no implicit synchronization: :meth:`fork` orders it)."""
        stream = self._streams[branch]
        return contextlib.nullcontext() if stream is None else wp.ScopedStream(stream, sync_enter=False)

    def fork(self) -> None:
        """Every branch's later work waits for the main stream's work issued so far."""
        if self.main is None:
            return
        for stream, event in zip(self._side, self._fork_events, strict=True):
            stream.wait_stream(self.main, event=event)

    def join(self) -> None:
        """The main stream's later work waits for every branch's work issued so far."""
        if self.main is None:
            return
        for stream, event in zip(self._side, self._join_events, strict=True):
            self.main.wait_stream(stream, event=event)
