"""Fit a fresh critic to a loaded actor before the actor learns again (``manyquad train --init-from P
--critic-warmup N``).

A committed policy holds its actor only (``manyquad export``), so a run started from it begins with a random
critic. Its value estimates make the first advantages noise, and PPO follows that noise: continuing a smooth CPU
policy (``smooth_amplitude_cpu``, docs/experiments.md) this way dropped the training reward from 0.07 to 0.04 a step
within 50 iterations and it did not come back. With a warm-up, the first ``N`` updates train the critic only: the
actor's parameters (its action noise included) take no gradient, and the learning rate stays at the configured one
(the adaptive schedule would otherwise read the zero KL of a frozen actor as room to raise it up to 1e-2).
Then the actor learns from the learning rate its own run ended at (the file's ``infos``), not the config's
initial one: Adam's first steps move every weight by about the learning rate whatever the gradient, and at the
initial 1e-3 that undid the same policy (training reward 0.069 to 0.052 a step within 40 updates, the adaptive
schedule down to 1e-5 in the first one).

It keeps the policy from collapsing, not from drifting: continuing that policy (2 CPU ranks, 40
warm-up updates) still lost ground over the next 140 updates (training reward 0.069 to 0.056 a step; robots that
meet the smooth-CPG goal 9 to 3). A run is best continued from its own checkpoint (``--resume``), which keeps the
critic and Adam's moments; this is for a policy whose run is gone.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from manyquad.training.runner import set_learning_rate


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
        alg.schedule = schedule
        set_learning_rate(alg, learning_rate)


def warm_up_critic_first(alg: Any, iterations: int, actor_learning_rate: float | None = None) -> None:
    """Make the next ``iterations`` calls of ``alg.update`` critic-only (:func:`frozen_actor`); after them, the
    learning rate is ``actor_learning_rate`` (None: the configured one)."""
    if iterations < 1:
        raise ValueError(f"critic warm-up: iterations must be >= 1, got {iterations}")
    if actor_learning_rate is not None and not 0.0 < actor_learning_rate <= 1.0:
        raise ValueError(f"critic warm-up: the actor's learning rate must be in (0, 1], got {actor_learning_rate}")
    update = alg.update
    left = iterations

    def update_critic_first() -> dict[str, float]:
        nonlocal left
        if left == 0:
            return update()
        left -= 1
        with frozen_actor(alg):
            losses = update()
        if left == 0 and actor_learning_rate is not None:
            set_learning_rate(alg, actor_learning_rate)
        return losses

    alg.update = update_critic_first
