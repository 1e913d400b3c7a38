"""Step a topology group: ``substeps`` physics steps, each preceded by a control callback, as one graph.

``before_step()`` runs once per call (e.g. mapping the policy's actions to CPG commands) and
``before_substep(state, control)`` before every physics step, on the current state; the
whole sequence is captured once (``wp.ScopedCapture``, on CUDA and on Warp's CPU device alike)
and replayed, so it must not allocate or read back to the host.
"""

from __future__ import annotations

from collections.abc import Callable

import newton
import warp as wp

from manyquad.sim.groups import RobotGroup

SubstepCallback = Callable[[newton.State, newton.Control], None]


class GroupStepper:
    """Advances one group by ``substeps`` physics steps per call, replaying a captured graph."""

    def __init__(
        self,
        group: RobotGroup,
        substeps: int,
        dt: float,
        before_substep: SubstepCallback | None = None,
        before_step: Callable[[], None] | None = None,
        use_graph: bool = True,
    ):
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.group = group
        self.substeps = substeps
        self.dt = dt
        self.before_substep = before_substep
        self.before_step = before_step
        self.use_graph = use_graph and (group.device.is_cpu or wp.is_mempool_enabled(group.device))
        self._graph = None

    def _advance(self) -> None:
        g = self.group
        state_0, state_1 = g.state_0, g.state_1
        if self.before_step is not None:
            self.before_step()
        for _ in range(self.substeps):
            if self.before_substep is not None:
                self.before_substep(state_0, g.control)
            g.physics_step(state_0, state_1, self.dt)
            state_0, state_1 = state_1, state_0
        if state_0 is not g.state_0:  # odd substep count: end on the same buffers as we began
            g.state_0.assign(state_0)

    def step(self) -> None:
        if not self.use_graph:
            self._advance()
            return
        if self._graph is None:
            self._advance()  # warm-up: compiles modules and allocates the solver's lazy buffers
            with wp.ScopedCapture(device=self.group.device) as capture:
                self._advance()
            self._graph = capture.graph
            return
        wp.capture_launch(self._graph)
