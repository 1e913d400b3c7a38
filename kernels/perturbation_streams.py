"""The perturbation kernels' random streams in plain Python (no warp import): their salts, and a replica of Warp's
generator (PCG, ``warp/native/rand.h``) with the draws the kernels take, in their order and in float32.

The kernels (``perturbations.py``) draw from ``rand_init(seed + salt, key + counter * RNG_STRIDE)``; the native
MuJoCo loop (``manyquad.evaluation.native_perturbations``) draws from the same streams here, so that a robot there
gets the env's actuator factors, latency, pushes and observation noise.
"""

import math

import numpy as np

SALT_ACTUATOR = 7477
"""The reset's actuator factors' stream."""
SALT_LATENCY = 7481
"""The reset's latency's stream."""
SALT_PUSH = 7487
"""The reset's first push time's stream; ``SALT_PUSH + 1``: each push's stream."""
SALT_NOISE = 7489
"""The observation noise's stream."""
RNG_STRIDE = 104729
"""Offset of one control step in a world's stream (the reset's)."""
RANDN_EPSILON = np.float32(5.96e-8)
"""Warp's offset of ``randf`` in ``randn``, keeping the log finite."""

_U32 = 0xFFFFFFFF


def _pcg(state: int) -> int:
    b = (state * 747796405 + 2891336453) & _U32
    c = (((b >> ((b >> 28) + 4)) ^ b) * 277803737) & _U32
    return ((c >> 22) ^ c) & _U32


class WorldStream:
    """The stream ``world_rng(seed, salt, key, counter)`` of one world, one term and one control step, and the draws
    of ``perturbations.py`` from it, each advancing the stream as the kernels' ``wp.randf`` does (the kernels draw
    ``u`` themselves and hand it to ``uniform_in`` / ``int_in``)."""

    def __init__(self, seed: int, salt: int, key: int, counter: int):
        # int32 sums wrap like their uint32 casts: everything modulo 2^32.
        self.state = _pcg(((seed + salt) + _pcg((key + counter * RNG_STRIDE) & _U32)) & _U32)

    def randf(self) -> np.float32:
        """Warp's ``randf``: uniform in [0, 1), 24 bits."""
        self.state = _pcg(self.state)
        return np.float32(self.state >> 8) * np.float32(1.0 / 16777216.0)

    def randn(self) -> np.float32:
        """Warp's ``randn`` (Box-Muller, the log's draw first)."""
        radius = np.sqrt(np.float32(-2.0) * np.log(self.randf() + RANDN_EPSILON))
        return radius * np.cos(np.float32(2.0 * math.pi) * self.randf())

    def uniform_in(self, lo: float, hi: float) -> float:
        """``uniform_in(lo_hi, wp.randf(rng))``: ``lo + (hi - lo) u`` in float32."""
        lo32, hi32 = np.float32(lo), np.float32(hi)
        return float(lo32 + (hi32 - lo32) * self.randf())

    def int_in(self, lo: int, hi: int) -> int:
        """``int_in(lo_hi, wp.randf(rng))``: an integer uniform in [lo, hi]."""
        return min(lo + int(self.randf() * np.float32(hi - lo + 1)), hi)
