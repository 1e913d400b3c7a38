"""Fixtures of the kernel tests: a Warp device (the CPU unless ``MANYQUAD_TEST_DEVICE=cuda:0`` says otherwise, on
the GPU machine) and a fresh random generator whose seed is reported."""

import os

import numpy as np
import pytest
import warp as wp

DEVICE = os.environ.get("MANYQUAD_TEST_DEVICE", "cpu")


@pytest.fixture(scope="session")
def device() -> str:
    """The Warp device the kernels run on, initialised once."""
    wp.init()
    if DEVICE != "cpu" and not wp.is_cuda_available():
        pytest.exit(f"MANYQUAD_TEST_DEVICE={DEVICE}, but Warp sees no CUDA device", returncode=2)
    return DEVICE


class SeededRng:
    """A numpy generator plus its seed, for assertion messages (``MANYQUAD_TEST_SEED=<seed>`` replays one)."""

    def __init__(self, seed: int):
        self.seed = seed
        self.gen = np.random.default_rng(seed)

    @property
    def msg(self) -> str:
        return f"seed={self.seed} (rerun with MANYQUAD_TEST_SEED={self.seed})"


@pytest.fixture
def rng() -> SeededRng:
    """Fresh random inputs on every run; the seed is printed in every assertion message."""
    env = os.environ.get("MANYQUAD_TEST_SEED")
    seed = int(env) if env else int(np.random.SeedSequence().entropy % (2**32))
    return SeededRng(seed)
