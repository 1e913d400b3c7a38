"""manyquad: one CPG-RL locomotion policy for many quadrupeds, on NVIDIA Warp and Newton."""

__version__ = "0.1.0"
