"""`manyquad export -o NAME.pt`: a small policy file (actor, normalizer, infos) that play loads like a checkpoint."""

import json

import torch
from evaluation_helpers import run_cli

from manyquad.policy.export import POLICY_KEYS


def test_policy_file_is_small_and_plays(checkpoint, tmp_path):
    policy = tmp_path / "policies" / "tiny.pt"
    run_cli(["export", "--checkpoint", checkpoint, "-o", policy])
    state = torch.load(policy, weights_only=False)
    assert tuple(sorted(state)) == tuple(sorted(POLICY_KEYS))
    full = torch.load(checkpoint, weights_only=False)
    assert policy.stat().st_size < 0.6 * checkpoint.stat().st_size  # critic and optimizer left behind
    for key, value in full["actor_state_dict"].items():
        assert torch.equal(state["actor_state_dict"][key], value)
    out = tmp_path / "play.json"
    run_cli(["play", "--checkpoint", policy, "--robots", "a1", "--seconds", "0.5", "--json", out])
    rows = json.loads(out.read_text())["robots"]
    assert [r["robot"] for r in rows] == ["a1"]
    assert all(isinstance(r["forward_velocity"], float) for r in rows)
