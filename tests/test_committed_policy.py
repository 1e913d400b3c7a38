"""The policy committed under ``policies/``: small, current, and it drives the robots on the CPU out of the box."""

import math
from pathlib import Path

import pytest
import torch

from manyquad.kernels.env_step import OBS_VERSION
from manyquad.training.play import play

POLICY = Path(__file__).resolve().parents[1] / "policies" / "all16_cpu.pt"


def test_committed_policy_is_the_actor_alone_for_this_observation():
    assert POLICY.stat().st_size < 2_000_000  # the MLP and its normalizer, no optimizer or critic
    state = torch.load(POLICY, map_location="cpu", weights_only=False)
    assert "optimizer_state_dict" not in state and "critic_state_dict" not in state
    assert state["infos"]["obs_version"] == OBS_VERSION
    assert len(state["infos"]["robot_names"]) == 16


def test_committed_policy_plays_every_morphology_on_cpu():
    robots = ["a1", "anymal_c", "dog1"]  # morphologies 1, 2 and 3 (16 joints)
    rows = play(POLICY, robots=robots, seconds=1.0)
    assert [row["robot"] for row in rows] == robots
    for row in rows:
        assert all(math.isfinite(row[key]) for key in row if key != "robot"), row
        assert 0.0 <= row["cpg_frequency"] <= 5.0 and 0.5 <= row["cpg_amplitude"] <= 4.0, row


@pytest.mark.slow
def test_committed_policy_walks_a1_forward_faster_than_half_a_metre_per_second():
    (row,) = play(POLICY, robots=["a1"], seconds=5.0)
    assert row["falls"] == 0 and row["forward_velocity"] > 0.5, row
