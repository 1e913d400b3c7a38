"""The CPG-RL control layer's constants, written once, in plain Python (no warp import).

The Warp kernels (``cpg.py``, ``pattern.py``, ``leg_kinematics.py``, ``action_terms.py``, ``env_step.py``) read
them as compile-time constants: a kernel takes a module-level Python number as a constant, which is all that
``wp.constant`` declares (it returns its argument). The numpy twin of the layer (``manyquad.control.numpy_control``)
computes with the same numbers, through ``manyquad.control.constants``, which re-exports this module; a robot's
computer that runs the numpy controller needs numpy only, so nothing here imports warp.
"""

import math

LEG_COUNT = 4
"""Legs per robot, ordered FL, FR, HL, HR."""

# Rhythm generator (``cpg.py``).
MU_MIN = 0.5
"""Lower bound of the amplitude command mu [-] (r converges to mu)."""
MU_MAX = 4.0
"""Upper bound of the amplitude command mu [-]."""
F_MIN_HZ = 0.0
"""Lower bound of the oscillator frequency command [Hz] (the paper's; a config may raise it,
``CpgConfig.frequency_min_hz``)."""
F_MAX_HZ = 5.0
"""Upper bound of the oscillator frequency command [Hz] (the paper's, for every robot; ``EnvConfig.frequency_max_hz``
may set another per robot)."""
CONVERGENCE_A = 150.0
"""Convergence factor a of the amplitude equation [1/s]."""
TWO_PI = 6.283185307179586
"""2 pi; as a float32 kernel constant 6.2831855, one ulp above the real 2 pi."""

# Leg kinematics (``leg_kinematics.py``).
PI = 3.141592653589793
"""pi [rad]."""
REACH_MARGIN = 1.0e-6
"""Margin [m] kept inside the outer reach boundary Lt + Lc (keeps acos off its end point); also the sagittal
distance below which a target's direction is taken as undefined (straight down)."""
FOLD_MARGIN = 0.01
"""Margin kept outside the inner reach boundary |Lt - Lc|, as a fraction of Lt + Lc. Near the fully folded knee
(phi = pi) the distance is ill-conditioned in float32 (|s| error ~ Lt Lc 1e-7 / |s|); no robot's knee limits
come near it (|knee| <= 2.8 rad)."""
LATERAL_MARGIN = 1.0e-6
"""Margin [m] kept outside the lateral cylinder of radius |d| about the HAA axis."""
TINY = 1.0e-12
"""Guard for divisions and degenerate directions [m] or [m^2]."""


def low_pass_gain(dt: float, tau: float) -> float:
    """Gain ``1 - exp(-dt / tau)`` of the first-order low-pass filter ``tau x' = u - x`` over a step ``dt`` [s] in
    which the input ``u`` is held (the exact discretization); ``tau`` [s] = 0 gives 1 (no filter). Computed in float64
    on the host (``-math.expm1``: accurate for ``dt << tau``); the kernels take it as a float32 argument
    (``cpg.low_pass_command``), the numpy twin in its own dtype."""
    if not (math.isfinite(tau) and tau >= 0.0) or not dt > 0.0:
        raise ValueError(f"low_pass_gain: needs dt > 0 and a finite tau >= 0, got dt={dt}, tau={tau}")
    return 1.0 if tau == 0.0 else -math.expm1(-dt / float(tau))
