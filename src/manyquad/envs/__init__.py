"""The vectorized multi-robot environment and its rsl-rl adapter (torch lives here)."""
