"""Ordering the env's Warp work with torch's, on CUDA, without host synchronization.

Who owns which stream: the env runs its Warp work on streams of its own (``manyquad.sim.streams``), never on
torch's. Torch's stream may be CUDA's legacy default stream (torch's default), on which a CUDA graph cannot be
captured ("unknown stream" from ``wp.ScopedCapture``), or any stream the caller made current. So the env does not
borrow it; around each piece of env work the two are ordered by events instead:

- on entry, the env's main stream waits for the work torch has issued so far (e.g. the copy of the actions);
- on exit, torch's current stream waits for the env's main stream (e.g. before rsl-rl reads the observations).

Neither blocks the host, so the host can queue the next rollout step while the GPU still runs this one.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
import warp as wp


class TorchHandoff:
    """Enter and leave the env's main stream in order with torch's current stream (a no-op on the CPU)."""

    def __init__(self, device: wp.Device, main: wp.Stream | None):
        self.device = device
        self.main = main
        if main is None:
            return
        self._torch_ready = wp.Event(device)
        self._env_done = wp.Event(device)
        self._torch_streams: dict[int, wp.Stream] = {}

    def _torch_stream(self) -> wp.Stream:
        """Warp's view of torch's current stream on the env's device (made once per torch stream)."""
        current = torch.cuda.current_stream(self.device.ordinal)
        stream = self._torch_streams.get(current.cuda_stream)
        if stream is None:
            stream = self._torch_streams[current.cuda_stream] = wp.stream_from_torch(current)
        return stream

    @contextlib.contextmanager
    def __call__(self) -> Iterator[None]:
        """Run the body's Warp launches on the env's main stream, after torch's pending work and before torch's
        next."""
        if self.main is None:
            yield
            return
        torch_stream = self._torch_stream()
        self.main.wait_stream(torch_stream, event=self._torch_ready)
        with wp.ScopedStream(self.main, sync_enter=False):
            yield
        torch_stream.wait_stream(self.main, event=self._env_done)
