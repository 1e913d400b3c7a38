"""Fit a fresh critic to a loaded actor before the actor learns again (``manyquad train --init-from P
--critic-warmup N``).

A committed policy holds its actor only (``manyquad export``), so a run started from it begins with a random
critic. Its value estimates make the first advantages noise, and PPO follows that noise: continuing
``policies/smooth_amplitude_cpu.pt`` this way dropped the training reward from 0.07 to 0.04 a step within 50
iterations and it did not come back. With a warm-up, the first ``N`` updates train the critic only: the actor's
parameters (its action noise included) take no gradient, and the learning rate stays at the configured one
(the adaptive schedule would otherwise read the zero KL of a frozen actor as room to raise it up to 1e-2).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def frozen_actor(alg: Any) -> Iterator[None]:
    """Within the block, PPO (rsl-rl's ``PPO``) updates the critic only, at a fixed learning rate."""
    params = list(alg.actor.parameters())
    trainable = [p.requires_grad for p in params]
    schedule, learning_rate = alg.schedule, alg.learning_rate
    for p in params:
        p.requires_grad_(False)  # no gradient: Adam and the gradient all-reduce skip parameters without one
    alg.schedule = "fixed"
    try:
        yield
    finally:
        for p, flag in zip(params, trainable, strict=True):
            p.requires_grad_(flag)
        alg.schedule, alg.learning_rate = schedule, learning_rate
        for group in alg.optimizer.param_groups:
            group["lr"] = learning_rate


def warm_up_critic_first(alg: Any, iterations: int) -> None:
    """Make the next ``iterations`` calls of ``alg.update`` critic-only (:func:`frozen_actor`)."""
    if iterations < 0:
        raise ValueError(f"critic warm-up: iterations must be >= 0, got {iterations}")
    update = alg.update
    left = iterations

    def update_critic_first() -> dict[str, float]:
        nonlocal left
        if left == 0:
            return update()
        left -= 1
        with frozen_actor(alg):
            return update()

    alg.update = update_critic_first
