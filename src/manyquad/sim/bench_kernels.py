"""Time our control kernels per physics substep against one SolverMuJoCo step, per topology group.

Both are captured as graphs of ``repeats`` launches (a CUDA graph on GPU, Warp's replay on CPU) and
timed on the same model in the same run, so the ratio compares like with like.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import warp as wp

from manyquad.control.controller import CpgController
from manyquad.sim.groups import RobotGroup


@dataclass(frozen=True)
class KernelTiming:
    robots: list[str]
    worlds: int
    kernels_us: float
    """Our kernels (oscillators, pattern, IK, PD) per substep [us]."""
    solver_us: float
    """One SolverMuJoCo step [us]."""

    @property
    def ratio(self) -> float:
        return self.kernels_us / self.solver_us


def _time_graph(device: wp.Device, body: Callable[[], None], repeats: int) -> float:
    body()  # compile and allocate outside the capture
    use_graph = device.is_cpu or wp.is_mempool_enabled(device)
    graph = None
    if use_graph:
        with wp.ScopedCapture(device=device) as capture:
            for _ in range(repeats):
                body()
        graph = capture.graph
    wp.synchronize_device(device)
    start = time.perf_counter()
    if graph is not None:
        wp.capture_launch(graph)
    else:
        for _ in range(repeats):
            body()
    wp.synchronize_device(device)
    return (time.perf_counter() - start) / repeats * 1e6


def time_group(group: RobotGroup, repeats: int = 200, dt: float = 0.001) -> KernelTiming:
    controller = CpgController(group, dt)
    controller.begin_control_step()
    state_0, state_1, control = group.state_0, group.state_1, group.control

    def kernels():
        controller.substep(state_0, control)

    def solver():
        group.physics_step(state_0, state_1, dt)
        group.physics_step(state_1, state_0, dt)

    joint_q, joint_qd = state_0.joint_q, state_0.joint_qd
    assert joint_q is not None and joint_qd is not None  # the robots have joints
    saved = wp.clone(joint_q), wp.clone(joint_qd)
    kernels_us = _time_graph(group.device, kernels, repeats)
    solver_us = _time_graph(group.device, solver, repeats // 2) / 2.0
    joint_q.assign(saved[0])
    joint_qd.assign(saved[1])
    return KernelTiming(list(group.robots), group.world_count, kernels_us, solver_us)
