"""Training the paper's experiments: typed TOML configs, the rsl-rl runner, checkpoints, ``train`` and ``play``.

Imports stay light here (no torch, no newton): ``manyquad --help`` and config errors must be fast.
"""
