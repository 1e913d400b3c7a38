"""Warp kernels of the CPG-RL control layer (Warp and numpy only: no torch, no newton)."""
