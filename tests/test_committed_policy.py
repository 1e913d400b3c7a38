"""The shipped policies, one per task (``policies/<task>.pt``): small, current, and they drive the robots on the CPU.

``paper.pt`` sees the paper's observation; the forward-walking ones (``forward``, ``forward_fast``, ``hardware``,
``heldout``, ``cpu``) and ``smooth.pt`` see the heading as well (``observe_heading``). ``heldout.pt`` was trained on
13 robots, without the paper's held-out HyQ, Dog3 and B1. ``velocity.pt`` takes velocity commands, steers each leg's
stride and runs its oscillators at 1 Hz or more, except under the zero command, where its legs may stop;
``robust.pt`` is the same task trained under perturbations.
Each config travels in the file's ``infos`` and is read back into play (the CPG filters, the frequency ceilings,
the PD gain scale, the coupling).
"""

import math
from pathlib import Path

import pytest
import torch

from manyquad.evaluation.evaluate import evaluate_checkpoint
from manyquad.evaluation.play import play
from manyquad.kernels.env_step import OBS_VERSION

POLICIES = Path(__file__).resolve().parents[1] / "policies"
PAPER_POLICY = POLICIES / "paper.pt"
FORWARD_POLICY = POLICIES / "forward.pt"
FORWARD_FAST_POLICY = POLICIES / "forward_fast.pt"
VELOCITY_POLICY = POLICIES / "velocity.pt"
ROBUST_POLICY = POLICIES / "robust.pt"
SMOOTH_POLICY = POLICIES / "smooth.pt"
HELDOUT_POLICY = POLICIES / "heldout.pt"
HARDWARE_POLICY = POLICIES / "hardware.pt"
CPU_POLICY = POLICIES / "cpu.pt"
HELD_OUT = ("b1", "dog3", "hyq")
"""The paper's held-out robots (its Section V-B)."""
OBSERVATION_SIZE = {
    PAPER_POLICY: 53,
    FORWARD_POLICY: 55,
    FORWARD_FAST_POLICY: 55,
    VELOCITY_POLICY: 64,  # the paper's 53 with 16 previous actions (61), then the command (3)
    ROBUST_POLICY: 64,  # the velocity task's observation
    SMOOTH_POLICY: 55,
    HELDOUT_POLICY: 55,
    HARDWARE_POLICY: 55,
    CPU_POLICY: 55,
}
TRAINED_ON = {HELDOUT_POLICY: 13}
"""How many robots a policy was trained on, where not all 16."""


def _play_by_robot(policy, robots: list[str], seconds: float = 4.0) -> dict[str, dict]:
    """``play``'s rows keyed by robot name: play orders its rows by topology group, not as ``robots`` names them."""
    return {row["robot"]: row for row in play(policy, robots=robots, seconds=seconds)}


def _steady(policy, robots: list[str]) -> dict[str, dict]:
    """``eval``'s rows keyed by robot: one env each, 5 s, the first 2 s (the start from 0 Hz) left out."""
    result, _ = evaluate_checkpoint(policy, robots, seconds=5.0, warmup_s=2.0, envs_per_robot=1)
    return {row["robot"]: row for row in result.rows}


def test_there_is_one_shipped_policy_per_task():
    assert sorted(POLICIES.glob("*.pt")) == sorted(OBSERVATION_SIZE)


@pytest.mark.parametrize("policy", OBSERVATION_SIZE, ids=lambda p: p.stem)
def test_committed_policy_is_the_actor_alone_for_this_observation(policy):
    assert policy.stat().st_size < 2_000_000  # the MLP and its normalizer, no optimizer or critic
    state = torch.load(policy, map_location="cpu", weights_only=False)
    assert "optimizer_state_dict" not in state and "critic_state_dict" not in state
    assert state["infos"]["obs_version"] == OBS_VERSION
    trained_on = set(state["infos"]["robot_names"])
    assert len(trained_on) == TRAINED_ON.get(policy, 16)
    assert trained_on.isdisjoint(HELD_OUT) == (policy == HELDOUT_POLICY)
    assert state["infos"]["obs_dims"]["policy"] == OBSERVATION_SIZE[policy]
    observes_heading = state["infos"]["train_config"]["env"].get("observe_heading", False)  # absent: before it existed
    assert observes_heading == (OBSERVATION_SIZE[policy] == 55)


@pytest.mark.parametrize("policy", OBSERVATION_SIZE, ids=lambda p: p.stem)
def test_committed_policy_plays_every_morphology_on_cpu(policy):
    robots = ["a1", "anymal_c", "dog1"]  # morphologies 1, 2 and 3 (16 joints)
    rows = play(policy, robots=robots, seconds=1.0)
    assert [row["robot"] for row in rows] == robots
    for row in rows:
        assert all(math.isfinite(row[key]) for key in row if key != "robot"), row
        assert 0.0 <= row["cpg_frequency"] <= 5.0 and 0.5 <= row["cpg_amplitude"] <= 4.0, row


@pytest.mark.slow
def test_the_cpu_policy_walks_a1_forward_faster_than_half_a_metre_per_second():
    (row,) = play(CPU_POLICY, robots=["a1"], seconds=5.0)
    assert row["falls"] == 0 and row["forward_velocity"] > 0.5, row


@pytest.mark.slow
def test_the_cpu_policy_holds_its_heading_over_20_s():
    rows = play(CPU_POLICY, robots=["a1", "solo", "spot_micro"], seconds=20.0)
    for row in rows:  # without the heading these turn by 50 to 110 degrees (docs/results.md)
        assert row["heading_change_deg"] < 15.0 and row["forward_velocity"] > 0.8, row


@pytest.mark.slow
def test_the_paper_policy_walks_a1_and_anymal_c_at_90_percent_of_the_papers_velocity():
    rows = play(PAPER_POLICY, robots=["a1", "anymal_c"], seconds=20.0)
    for row, paper in zip(rows, (1.5, 1.4), strict=True):  # the paper: about 1.5 (its Figure 3), 1.4 (its text)
        assert row["falls"] == 0 and row["forward_velocity"] > 0.9 * paper, row


def test_the_forward_policy_starts_little_dog_and_walks_spot_micro_at_the_papers_velocity():
    # Over 8 envs x 20 s every robot at 103-165 % of the paper, no fall; at 1061 of its 1425 iterations LittleDog
    # fell 4 times while starting, so its first seconds are the check.
    state = torch.load(FORWARD_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    rows = play(FORWARD_POLICY, robots=["little_dog", "spot_micro"], seconds=4.0)
    for row, paper in zip(rows, (0.8, 1.2), strict=True):  # the paper's text: LittleDog 0.8, Spot-Micro 1.2 m/s
        assert row["falls"] == 0 and row["forward_velocity"] > 0.9 * paper, row


def test_the_four_minute_policy_starts_little_dog_and_walks_spot_micro_at_the_papers_velocity():
    # 16384 x 12 with the trot coupling, 1.4e8 samples: over 8 envs x 20 s every robot at 99-168 % of the paper,
    # LittleDog and Spot falling once each while starting. Uncoupled (experiments/fast_heading), the same layout let
    # LittleDog fall 3 times while starting and left Spot-Micro at 90 %.
    state = torch.load(FORWARD_FAST_POLICY, map_location="cpu", weights_only=False)
    config = state["infos"]["train_config"]
    assert config["runner"]["total_samples"] == 1.4e8 and sum(config["env"]["robots"].values()) == 16384
    assert config["env"]["cpg"]["phase_coupling"] == 4.0
    rows = _play_by_robot(FORWARD_FAST_POLICY, ["little_dog", "spot_micro"])
    little_dog, spot_micro = rows["little_dog"], rows["spot_micro"]
    assert little_dog["falls"] <= 1 and little_dog["forward_velocity"] > 0.9 * 0.8, little_dog  # the paper: 0.8 m/s
    assert spot_micro["falls"] == 0 and spot_micro["forward_velocity"] > 0.9 * 1.2, spot_micro  # the paper: 1.2 m/s


def test_the_four_minute_policy_walks_hyq_dog3_and_b1_the_heldout_policy_never_saw():
    # The all-16 baseline of the held-out experiment: the robots heldout.pt never saw, walked by a policy that did.
    rows = _play_by_robot(FORWARD_FAST_POLICY, list(HELD_OUT))
    for robot in HELD_OUT:
        assert rows[robot]["forward_velocity"] > 1.0, rows[robot]
    assert rows["dog3"]["falls"] == 0 and rows["b1"]["falls"] == 0, rows


def test_the_smooth_policy_keeps_its_cpg_frequency_steady_where_the_unfiltered_one_jumps():
    # A1, one env, 2 s to get going (a reset starts every oscillator at 0 Hz), then 3 s of steady walking; the
    # cpu policy (no filter, no action terms) swings its legs' frequency between 0 and 5 Hz.
    state = torch.load(SMOOTH_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["cpg"]["frequency_tau_s"] == 0.2
    smooth, jumpy = _steady(SMOOTH_POLICY, ["a1"])["a1"], _steady(CPU_POLICY, ["a1"])["a1"]
    assert smooth["falls"] == 0 and smooth["forward_velocity"] > 1.5, smooth
    assert smooth["cpg_frequency_hz"]["std"] < 0.5 < 1.0 < jumpy["cpg_frequency_hz"]["std"], (smooth, jumpy)
    assert smooth["action"]["step_change"] < 0.5 * jumpy["action"]["step_change"], (smooth, jumpy)


def test_the_smooth_policy_keeps_both_cpg_commands_steady_on_dog1_dog2_dog3_and_laikago():
    # Both filters (frequency and amplitude), the trot coupling, the spread cost (Dog3's legs at one frequency:
    # without it, its front legs held about 3.2 Hz and its hind legs 5) and Laikago's gains doubled (at Table I's
    # no smooth policy walked Laikago).
    env = torch.load(SMOOTH_POLICY, map_location="cpu", weights_only=False)["infos"]["train_config"]["env"]
    assert (env["cpg"]["frequency_tau_s"], env["cpg"]["amplitude_tau_s"]) == (0.2, 0.2)
    assert (env["cpg"]["phase_coupling"], env["cpg"]["coupling_gait"]) == (4.0, "trot")
    assert env["reward"]["frequency_spread_weight"] == 0.01
    assert env["pd_gain_scale"] == {"laikago": 2.0, "aliengo": 2.0}
    rows = _steady(SMOOTH_POLICY, ["dog1", "dog2", "dog3", "laikago"])
    for robot, velocity, frequency_std in (
        ("dog1", 1.5, 0.5),
        ("dog2", 1.2, 0.5),
        ("dog3", 1.5, 0.3),
        ("laikago", 1.5, 0.5),
    ):
        row = rows[robot]
        assert row["falls"] == 0 and row["forward_velocity"] > velocity, row
        assert row["cpg_frequency_hz"]["std"] < frequency_std and row["cpg_amplitude"]["std"] < 0.5, row


def test_the_smooth_policy_walks_b1_and_spot_micro_smooth_at_their_frequency_ceilings():
    # Every robot meets the smooth goal over 8 envs x 18 s. Here (1 env, 5 s) B1 walks at 1.98 m/s at its 3 Hz
    # ceiling and Spot-Micro at 1.56 at its 6 Hz one (the paper: 1.55 and 1.2): the frequencies of their best
    # constant CPG commands.
    state = torch.load(SMOOTH_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["frequency_max_hz"] == {"spot_micro": 6.0, "b1": 3.0}
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    rows = _steady(SMOOTH_POLICY, ["b1", "spot_micro"])
    for robot, paper_velocity, ceiling in (("b1", 1.55, 3.0), ("spot_micro", 1.2, 6.0)):
        row = rows[robot]
        assert row["falls"] == 0 and row["forward_velocity"] > 0.9 * paper_velocity, row
        assert row["cpg_frequency_hz"]["std"] < 0.5 and row["cpg_amplitude"]["std"] < 0.5, row
        assert row["cpg_frequency_hz"]["mean"] == pytest.approx(ceiling, abs=0.3), row


def test_the_smooth_policy_walks_little_dog_and_aliengo_smooth_and_starts_a1_and_aliengo():
    # Every robot smooth over 8 envs x 18 s without a fall; from rest A1 and Aliengo do not fall (from random phases
    # instead of the trot's, 2 each in 8 envs), LittleDog still may (2 in 8).
    state = torch.load(SMOOTH_POLICY, map_location="cpu", weights_only=False)
    env = state["infos"]["train_config"]["env"]
    assert env["reset"]["start_in_gait"] and env["cpg"]["coupling_gait"] == "trot"
    rows = _steady(SMOOTH_POLICY, ["little_dog", "aliengo"])
    for robot, velocity in (("little_dog", 0.8), ("aliengo", 1.2)):  # the paper's 0.8; Aliengo: 2/3 of its 1.84
        row = rows[robot]
        assert row["falls"] == 0 and row["forward_velocity"] > velocity, row
        assert row["cpg_frequency_hz"]["std"] < 0.5 and row["cpg_amplitude"]["std"] < 0.5, row
    started = _play_by_robot(SMOOTH_POLICY, ["a1", "aliengo"], seconds=2.0)  # from rest: the start
    assert all(row["falls"] == 0 for row in started.values()), started


def _held_commands(policy, cases) -> list[dict]:
    """A commanded policy (steering, commands, the 1 Hz floor) playing each (robot, command) of ``cases`` for 4 s
    from one env: its rows, after checking that none fell."""
    from manyquad.evaluation.commands import CommandSegment
    from manyquad.evaluation.play import CommandPlan, play_commands

    state = torch.load(policy, map_location="cpu", weights_only=False)
    env = state["infos"]["train_config"]["env"]
    assert env["steering"] and env["commands"]["enabled"] and env["cpg"]["frequency_min_hz"] == 1.0
    rows = []
    for robot, command in cases:
        plan = CommandPlan("fixed", [CommandSegment(4.0, command)], source=str(command))
        (row,) = play_commands(policy, plan, robots=[robot], seconds=4.0, envs_per_robot=1).rows
        assert row["falls"] == 0, row
        rows.append(row)
    return rows


def test_the_velocity_policy_walks_forward_sideways_and_turns_on_command():
    # Standing still would give errors equal to the commands.
    cases = (
        ("aliengo", (0.6, 0.0, 0.0)),
        ("anymal_c", (0.0, 0.3, 0.0)),
        ("dog3", (0.0, 0.0, 0.5)),
        ("go1", (1.0, 0.0, 0.0)),
        ("spot", (0.0, -0.4, 0.0)),
        ("dog2", (0.0, 0.0, -0.8)),
    )
    forward, sideways, turning, fast, right, turning_right = _held_commands(VELOCITY_POLICY, cases)
    assert forward["forward_velocity"] > 0.4 and forward["tracking_error"] < 0.35, forward
    assert sideways["lateral_velocity"] > 0.15 and sideways["tracking_error"] < 0.2, sideways
    assert turning["yaw_rate"] > 0.25 and turning["yaw_rate_error"] < 0.3 and turning["speed"] < 0.2, turning
    assert fast["forward_velocity"] > 0.7 and fast["tracking_error"] < 0.3, fast
    assert right["lateral_velocity"] < -0.25 and right["tracking_error"] < 0.2, right
    assert turning_right["yaw_rate"] < -0.5 and turning_right["yaw_rate_error"] < 0.3, turning_right
    assert turning_right["speed"] < 0.2, turning_right


def test_the_velocity_policy_holds_still_under_the_zero_command():
    # The goal's bound is 0.05 m/s. Without the stand (its legs kept at 1 Hz or more) a commanded policy stepped in
    # place and drifted at up to 0.09 m/s; before the error costs and the entropy-free phase Spot, Aliengo and Go1
    # drifted at 0.055-0.090 m/s.
    state = torch.load(VELOCITY_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["cpg"]["stand_on_zero_command"]
    cases = [(robot, (0.0, 0.0, 0.0)) for robot in ("hyq", "spot", "aliengo", "go1")]
    hyq, spot, aliengo, go1 = _held_commands(VELOCITY_POLICY, cases)
    assert hyq["speed"] < 0.035 and spot["speed"] < 0.06 and aliengo["speed"] < 0.05, (hyq, spot, aliengo)
    assert go1["speed"] < 0.045, go1


def test_the_velocity_policy_turns_the_small_robots_and_walks_diagonally_within_the_goal():
    # The goal's bounds: 0.15 m/s and 0.2 rad/s. Before the yaw-rate cost and the entropy-free phase Spot-Micro and
    # LittleDog turning at 0.8 rad/s swayed to 0.142-0.147 rad/s of error.
    config = torch.load(VELOCITY_POLICY, map_location="cpu", weights_only=False)["infos"]["train_config"]
    assert config["ppo"]["entropy_coef"] == 0.0 and config["env"]["reward"]["yaw_rate_abs_error_weight"] == 15.0
    assert config["env"]["reward"]["lin_vel_abs_error_weight"] == 10.0
    cases = (
        ("anymal_c", (0.0, 0.0, 0.8)),
        ("spot_micro", (0.0, 0.0, 0.8)),
        ("little_dog", (0.0, 0.0, -0.8)),
        ("dog2", (0.8, -0.3, 0.0)),
    )
    anymal_c, spot_micro, little_dog, dog2 = _held_commands(VELOCITY_POLICY, cases)
    assert anymal_c["yaw_rate"] > 0.5 and anymal_c["yaw_rate_error"] < 0.3 and anymal_c["speed"] < 0.2, anymal_c
    assert spot_micro["yaw_rate_error"] < 0.125 and little_dog["yaw_rate_error"] < 0.12, (spot_micro, little_dog)
    assert dog2["tracking_error"] < 0.12 and dog2["yaw_rate_error"] < 0.2, dog2


def test_the_velocity_policy_keeps_little_dog_up_under_the_goals_random_commands():
    # The goal's random commands, 2 envs, 3 s from a reset, seed 0: the smallest robot's first second, while its
    # legs come into step, is where the commanded policies fell.
    from manyquad.evaluation.play import CommandPlan, play_commands

    plan = CommandPlan("goal")
    (row,) = play_commands(VELOCITY_POLICY, plan, robots=["little_dog"], seconds=3.0, envs_per_robot=2, seed=0).rows
    assert row["falls"] == 0 and row["tracking_error"] < 0.25, row


def test_the_hardware_policy_walks_a1_at_its_one_metre_per_second():
    # Unloaded A1 over 8 envs x 20 s at 1.30 m/s, with v_max = 1 m/s (the reward stops paying there).
    state = torch.load(HARDWARE_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["v_max"] == 1.0
    (row,) = play(HARDWARE_POLICY, robots=["a1"], seconds=4.0)
    assert row["falls"] == 0 and 0.8 < row["forward_velocity"] < 1.6, row


def test_the_hardware_policy_carries_15_kg_on_a1_at_more_than_0_8_metres_per_second():
    # 1.31 m/s with 15 kg over 8 envs x 20 s, no fall (the goal: 0.8).
    from manyquad.evaluation.experiments import payload

    state = torch.load(HARDWARE_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["v_max"] == 1.0 and len(state["infos"]["robot_names"]) == 16
    (row,) = payload(HARDWARE_POLICY, robot="a1", loads=[15.0], seconds=5.0, envs_per_load=1)
    assert row["load_kg"] == 15.0 and row["falls"] == 0 and row["forward_velocity"] > 0.8, row


def test_the_heldout_policy_walks_dog3_and_b1_which_it_never_saw():
    # Dog3 1.59 m/s and B1 1.39 over 8 envs x 20 s, no fall (HyQ it does not walk).
    state = torch.load(HELDOUT_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    rows = play(HELDOUT_POLICY, robots=["b1", "dog3"], seconds=4.0)
    assert [row["robot"] for row in rows] == ["b1", "dog3"]
    assert all(row["falls"] == 0 and row["forward_velocity"] > 1.0 for row in rows), rows
