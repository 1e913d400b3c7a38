"""The policies committed under ``policies/``: small, current, and they drive the robots on the CPU out of the box.

``all16_cpu.pt`` sees the paper's observation; ``all16_cpu_heading.pt`` the heading as well (``observe_heading``).
The GPU-trained ones (``paper_h200.pt``, ``paper_h200_0144a77.pt``, ``fast_h200.pt``: the paper's 1.4e8 samples on
an H200, docs/results.md) see the paper's observation. ``smooth_cpu.pt`` (issue 14) sees the heading and was trained
with the low-pass filter on the CPG frequency command, which its config carries into play. ``heldout_cpu.pt``
(issue 17) sees the heading and was trained on the paper's 13 robots, without HyQ, Dog3 and B1.
``smooth_amplitude_cpu.pt`` (issue 14) adds the filter on the amplitude command. ``omni_cpu.pt`` (issue 15) takes
velocity commands, steers each leg's stride and runs its oscillators at 1 Hz or more (``[env.cpg] frequency_min_hz``).
``smooth_coupled_cpu.pt`` (issue 14) is ``smooth_amplitude_cpu``'s env with the phases coupled towards a trot;
``smooth_coupled_gains_cpu.pt`` adds Laikago's PD gains doubled (``[env] pd_gain_scale``);
``smooth_coupled_spread_half_cpu.pt`` Aliengo's too and a cost on the spread of the legs' frequency commands.
The GPU-trained ``heldout_h200.pt`` (13 robots), ``hardware_h200.pt`` (A1 and Go1 at v_max 1 m/s, issue 17) and
``omni_h200.pt`` (issue 15) see the paper's observation (the omni one with its commands), like ``fast_h200.pt``.
The headline ``paper_heading_h100.pt`` is the paper's experiment (1.4e8 samples, one H100) with the heading observed.
``all16_coupled_cpu.pt`` (issue 17) is ``heldout_coupled_cpu.pt``'s setup with all 16 robots: its baseline.
``smooth_coupled_spread_ceiling_h100.pt`` (issue 14) is the spread policy's config with per-robot frequency ceilings,
trained from scratch to the paper's 1.4e8 samples on one H100. ``omni_stand_h100.pt`` (issue 15) is ``omni``'s env with
the legs free to stop under the zero command (``[env.cpg] stand_on_zero_command``), 6e8 samples on one H100.
``smooth_coupled_spread_ceiling_gait_h100.pt`` (issue 14) is the ceiling policy's config with every episode started in
the trot's phases (``[env.reset] start_in_gait``), 1.4e8 samples on one H100. ``omni_smooth_h200.pt`` (issue 15) is
``omni_stand_abs_ft_h100.pt`` fine-tuned with both CPG command filters (0.2 s), 2e8 samples more on one H200.
``omni_smooth_yaw_h200.pt`` (issue 15) is that run continued with the yaw-rate cost at 15 and every episode started in
the trot, 1.76e8 samples more on one H200. ``omni_yaw_ent_h200.pt`` (issue 15), the best tracker, is the yaw-cost run
continued without the entropy bonus, 2e8 samples more on one H200.
"""

import math
from pathlib import Path

import pytest
import torch

from manyquad.evaluation.evaluate import evaluate_checkpoint
from manyquad.evaluation.play import play
from manyquad.kernels.env_step import OBS_VERSION

POLICIES = Path(__file__).resolve().parents[1] / "policies"
POLICY = POLICIES / "all16_cpu.pt"
HEADING_POLICY = POLICIES / "all16_cpu_heading.pt"
PAPER_POLICY = POLICIES / "paper_h200.pt"
SMOOTH_POLICY = POLICIES / "smooth_cpu.pt"
HELDOUT_POLICY = POLICIES / "heldout_cpu.pt"
SMOOTH_AMPLITUDE_POLICY = POLICIES / "smooth_amplitude_cpu.pt"
OMNI_POLICY = POLICIES / "omni_cpu.pt"
HELDOUT_GPU_POLICY = POLICIES / "heldout_h200.pt"
HARDWARE_POLICY = POLICIES / "hardware_h200.pt"
OMNI_GPU_POLICY = POLICIES / "omni_h200.pt"
HARDWARE16_POLICY = POLICIES / "hardware16_h100.pt"
HELDOUT_HEADING_POLICY = POLICIES / "heldout_heading_h100.pt"
HELDOUT_COUPLED_POLICY = POLICIES / "heldout_coupled_cpu.pt"
SMOOTH_COUPLED_POLICY = POLICIES / "smooth_coupled_cpu.pt"
SMOOTH_GAINS_POLICY = POLICIES / "smooth_coupled_gains_cpu.pt"
SMOOTH_SPREAD_POLICY = POLICIES / "smooth_coupled_spread_half_cpu.pt"
PAPER_HEADING_POLICY = POLICIES / "paper_heading_h100.pt"
FAST_COUPLED_POLICY = POLICIES / "fast_heading_coupled_h100.pt"
SMOOTH_CEILING_POLICY = POLICIES / "smooth_coupled_spread_ceiling_h100.pt"
COUPLED_BASELINE_POLICY = POLICIES / "all16_coupled_cpu.pt"
OMNI_STAND_POLICY = POLICIES / "omni_stand_h100.pt"
OMNI_ABS_POLICY = POLICIES / "omni_stand_abs_ft_h100.pt"
SMOOTH_GAIT_POLICY = POLICIES / "smooth_coupled_spread_ceiling_gait_h100.pt"
OMNI_SMOOTH_POLICY = POLICIES / "omni_smooth_h200.pt"
OMNI_SMOOTH_YAW_POLICY = POLICIES / "omni_smooth_yaw_h200.pt"
OMNI_ENT_POLICY = POLICIES / "omni_yaw_ent_h200.pt"
HELD_OUT = ("b1", "dog3", "hyq")
"""The paper's held-out robots (its Section V-B)."""
OBSERVATION_SIZE = {
    POLICY: 53,
    HEADING_POLICY: 55,
    PAPER_POLICY: 53,
    POLICIES / "paper_h200_0144a77.pt": 53,
    POLICIES / "fast_h200.pt": 53,
    SMOOTH_POLICY: 55,
    HELDOUT_POLICY: 55,
    SMOOTH_AMPLITUDE_POLICY: 55,
    OMNI_POLICY: 64,  # the paper's 53 with 16 previous actions (61), then the command (3)
    HELDOUT_GPU_POLICY: 53,
    HARDWARE_POLICY: 53,
    OMNI_GPU_POLICY: 64,
    HARDWARE16_POLICY: 55,
    HELDOUT_HEADING_POLICY: 55,
    HELDOUT_COUPLED_POLICY: 55,
    SMOOTH_COUPLED_POLICY: 55,
    SMOOTH_GAINS_POLICY: 55,
    SMOOTH_SPREAD_POLICY: 55,
    PAPER_HEADING_POLICY: 55,
    FAST_COUPLED_POLICY: 55,
    SMOOTH_CEILING_POLICY: 55,
    COUPLED_BASELINE_POLICY: 55,
    OMNI_STAND_POLICY: 64,
    OMNI_ABS_POLICY: 64,
    SMOOTH_GAIT_POLICY: 55,
    OMNI_SMOOTH_POLICY: 64,
    OMNI_SMOOTH_YAW_POLICY: 64,
    OMNI_ENT_POLICY: 64,
}
TRAINED_ON = {
    HELDOUT_POLICY: 13,
    HELDOUT_GPU_POLICY: 13,
    HARDWARE_POLICY: 2,
    HELDOUT_HEADING_POLICY: 13,
    HELDOUT_COUPLED_POLICY: 13,
}
"""How many robots a policy was trained on, where not all 16."""


def _play_by_robot(policy, robots: list[str], seconds: float = 4.0) -> dict[str, dict]:
    """``play``'s rows keyed by robot name: play orders its rows by topology group, not as ``robots`` names them."""
    return {row["robot"]: row for row in play(policy, robots=robots, seconds=seconds)}


@pytest.mark.parametrize("policy", OBSERVATION_SIZE, ids=lambda p: p.stem)
def test_committed_policy_is_the_actor_alone_for_this_observation(policy):
    assert policy.stat().st_size < 2_000_000  # the MLP and its normalizer, no optimizer or critic
    state = torch.load(policy, map_location="cpu", weights_only=False)
    assert "optimizer_state_dict" not in state and "critic_state_dict" not in state
    assert state["infos"]["obs_version"] == OBS_VERSION
    trained_on = set(state["infos"]["robot_names"])
    assert len(trained_on) == TRAINED_ON.get(policy, 16)
    assert trained_on.isdisjoint(HELD_OUT) == (
        policy in (HELDOUT_POLICY, HELDOUT_GPU_POLICY, HARDWARE_POLICY, HELDOUT_HEADING_POLICY, HELDOUT_COUPLED_POLICY)
    )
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
def test_committed_policy_walks_a1_forward_faster_than_half_a_metre_per_second():
    (row,) = play(POLICY, robots=["a1"], seconds=5.0)
    assert row["falls"] == 0 and row["forward_velocity"] > 0.5, row


@pytest.mark.slow
def test_heading_policy_holds_its_heading_over_20_s():
    rows = play(HEADING_POLICY, robots=["a1", "solo", "spot_micro"], seconds=20.0)
    for row in rows:  # without the heading these turn by 50 to 110 degrees (docs/results.md)
        assert row["heading_change_deg"] < 15.0 and row["forward_velocity"] > 0.8, row


@pytest.mark.slow
def test_the_paper_policy_walks_a1_and_anymal_c_at_90_percent_of_the_papers_velocity():
    rows = play(PAPER_POLICY, robots=["a1", "anymal_c"], seconds=20.0)
    for row, paper in zip(rows, (1.5, 1.4), strict=True):  # the paper: about 1.5 (its Figure 3), 1.4 (its text)
        assert row["falls"] == 0 and row["forward_velocity"] > 0.9 * paper, row


def test_the_headline_policy_starts_little_dog_and_walks_spot_micro_at_the_papers_velocity():
    # docs/results.md, "Finished: policies/paper_heading_h100.pt": over 8 envs x 20 s every robot at 103-165 % of the
    # paper, no fall; at 1061 iterations LittleDog fell 4 times while starting, so its first seconds are the check.
    state = torch.load(PAPER_HEADING_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    rows = play(PAPER_HEADING_POLICY, robots=["little_dog", "spot_micro"], seconds=4.0)
    for row, paper in zip(rows, (0.8, 1.2), strict=True):  # the paper's text: LittleDog 0.8, Spot-Micro 1.2 m/s
        assert row["falls"] == 0 and row["forward_velocity"] > 0.9 * paper, row


def test_the_four_minute_policy_starts_little_dog_and_walks_spot_micro_at_the_papers_velocity():
    # docs/results.md, "The 4-minute layout, as good": fast_heading's 16384 x 12 layout with the trot coupling, 1.4e8
    # samples; over 8 envs x 20 s every robot at 99-168 % of the paper, LittleDog and Spot falling once each while
    # starting. Uncoupled, the same layout let LittleDog fall 3 times while starting and left Spot-Micro at 90 %.
    state = torch.load(FAST_COUPLED_POLICY, map_location="cpu", weights_only=False)
    config = state["infos"]["train_config"]
    assert config["runner"]["total_samples"] == 1.4e8 and sum(config["env"]["robots"].values()) == 16384
    assert config["env"]["cpg"]["phase_coupling"] == 4.0
    rows = _play_by_robot(FAST_COUPLED_POLICY, ["little_dog", "spot_micro"])
    little_dog, spot_micro = rows["little_dog"], rows["spot_micro"]
    assert little_dog["falls"] <= 1 and little_dog["forward_velocity"] > 0.9 * 0.8, little_dog  # the paper: 0.8 m/s
    assert spot_micro["falls"] == 0 and spot_micro["forward_velocity"] > 0.9 * 1.2, spot_micro  # the paper: 1.2 m/s


def test_the_smooth_policy_keeps_its_cpg_frequency_steady_where_the_unfiltered_one_jumps():
    # A1, one env, 2 s to get going (a reset starts every oscillator at 0 Hz), then 3 s of steady walking.
    # docs/results.md (issue 14), A1 over 8 envs and 18 s: f std 0.13 Hz, all16_cpu_heading.pt 1.89 Hz.
    state = torch.load(SMOOTH_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["cpg"]["frequency_tau_s"] == 0.2
    stats = {}
    for policy in (SMOOTH_POLICY, HEADING_POLICY):
        result, _ = evaluate_checkpoint(policy, ["a1"], seconds=5.0, warmup_s=2.0, envs_per_robot=1)
        (row,) = result.rows
        stats[policy.stem] = row
    smooth, jumpy = stats["smooth_cpu"], stats["all16_cpu_heading"]
    assert smooth["falls"] == 0 and smooth["forward_velocity"] > 1.5, smooth
    assert smooth["cpg_frequency_hz"]["std"] < 0.5 < 1.0 < jumpy["cpg_frequency_hz"]["std"], (smooth, jumpy)
    assert smooth["action"]["step_change"] < 0.5 * jumpy["action"]["step_change"], (smooth, jumpy)


def test_the_heldout_policy_walks_b1_which_it_never_saw():
    # docs/results.md (issue 17), 8 envs x 20 s: B1 1.78 m/s, 108 % of what all16_cpu_heading.pt (trained on it) gives.
    state = torch.load(HELDOUT_POLICY, map_location="cpu", weights_only=False)
    assert "b1" not in state["infos"]["robot_names"]
    (row,) = play(HELDOUT_POLICY, robots=["b1"], seconds=4.0)
    assert row["falls"] == 0 and row["forward_velocity"] > 1.0, row


def test_the_amplitude_filtered_policy_keeps_both_cpg_commands_steady_on_dog2():
    # docs/results.md (issue 14), 1860 iterations, Dog2 over 8 envs x 18 s: f std 0.12 Hz, r std 0.14 (smooth_cpu 0.97).
    state = torch.load(SMOOTH_AMPLITUDE_POLICY, map_location="cpu", weights_only=False)
    cpg = state["infos"]["train_config"]["env"]["cpg"]
    assert (cpg["frequency_tau_s"], cpg["amplitude_tau_s"], cpg.get("frequency_min_hz", 0.0)) == (0.2, 0.2, 0.0)
    result, _ = evaluate_checkpoint(SMOOTH_AMPLITUDE_POLICY, ["dog2"], seconds=5.0, warmup_s=2.0, envs_per_robot=1)
    (row,) = result.rows
    assert row["falls"] == 0 and row["forward_velocity"] > 1.2, row
    assert row["cpg_frequency_hz"]["std"] < 0.5 and row["cpg_amplitude"]["std"] < 0.5, row


def test_the_coupled_smooth_policy_keeps_both_cpg_commands_steady_on_dog1():
    # docs/results.md (issue 14), 868 iterations, Dog1 over 8 envs x 18 s: f std 0.14 Hz, r std 0.25, 2.05 m/s.
    state = torch.load(SMOOTH_COUPLED_POLICY, map_location="cpu", weights_only=False)
    cpg = state["infos"]["train_config"]["env"]["cpg"]
    assert (cpg["frequency_tau_s"], cpg["amplitude_tau_s"]) == (0.2, 0.2)
    assert (cpg["phase_coupling"], cpg["coupling_gait"]) == (4.0, "trot")
    result, _ = evaluate_checkpoint(SMOOTH_COUPLED_POLICY, ["dog1"], seconds=5.0, warmup_s=2.0, envs_per_robot=1)
    (row,) = result.rows
    assert row["falls"] == 0 and row["forward_velocity"] > 1.5, row
    assert row["cpg_frequency_hz"]["std"] < 0.5 and row["cpg_amplitude"]["std"] < 0.5, row


def test_the_gains_policy_walks_laikago_smooth_at_the_gains_it_was_trained_with():
    # docs/results.md (issue 14), "Laikago's gains doubled": Laikago over 8 envs x 18 s walks at 2.2 m/s with no fall,
    # f std 0.35 Hz, r std 0.34 (at Table I's gains no smooth policy ever walked it).
    state = torch.load(SMOOTH_GAINS_POLICY, map_location="cpu", weights_only=False)
    env = state["infos"]["train_config"]["env"]
    assert env["pd_gain_scale"] == {"laikago": 2.0} and env["cpg"]["phase_coupling"] == 4.0
    result, _ = evaluate_checkpoint(SMOOTH_GAINS_POLICY, ["laikago"], seconds=5.0, warmup_s=2.0, envs_per_robot=1)
    (row,) = result.rows
    assert row["falls"] == 0 and row["forward_velocity"] > 1.5, row
    assert row["cpg_frequency_hz"]["std"] < 0.5 and row["cpg_amplitude"]["std"] < 0.5, row


def test_the_spread_policy_steps_dog3_at_one_frequency():
    # docs/results.md, "The spread policy" (issue 14): under smooth_coupled_gains_cpu.pt Dog3 holds its front legs
    # at about 3.2 Hz and its hind legs at 5 (pooled f std 0.92 Hz over 8 envs); the spread cost makes it one command.
    state = torch.load(SMOOTH_SPREAD_POLICY, map_location="cpu", weights_only=False)
    env = state["infos"]["train_config"]["env"]
    assert env["reward"]["frequency_spread_weight"] == 0.01 and env["pd_gain_scale"]["aliengo"] == 2.0
    result, _ = evaluate_checkpoint(SMOOTH_SPREAD_POLICY, ["dog3"], seconds=5.0, warmup_s=2.0, envs_per_robot=1)
    (row,) = result.rows
    assert row["falls"] == 0 and row["forward_velocity"] > 1.5, row
    assert row["cpg_frequency_hz"]["std"] < 0.3 and row["cpg_amplitude"]["std"] < 0.5, row


def test_the_gpu_smooth_policy_walks_b1_and_spot_micro_smooth_at_their_frequency_ceilings():
    # docs/results.md, "The smooth policy on the GPU" (issue 14): over 8 envs x 18 s every robot meets the smooth goal;
    # B1 1.81 m/s at its 3 Hz ceiling and Spot-Micro 1.55 at its 6 Hz one (the paper: 1.55 and 1.2), f std <= 0.06 Hz.
    state = torch.load(SMOOTH_CEILING_POLICY, map_location="cpu", weights_only=False)
    env = state["infos"]["train_config"]["env"]
    assert env["frequency_max_hz"] == {"spot_micro": 6.0, "b1": 3.0}
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    result, _ = evaluate_checkpoint(
        SMOOTH_CEILING_POLICY, ["b1", "spot_micro"], seconds=5.0, warmup_s=2.0, envs_per_robot=1
    )
    rows = {row["robot"]: row for row in result.rows}
    for robot, paper_velocity, ceiling in (("b1", 1.55, 3.0), ("spot_micro", 1.2, 6.0)):
        row = rows[robot]
        assert row["falls"] == 0 and row["forward_velocity"] > 0.9 * paper_velocity, row
        assert row["cpg_frequency_hz"]["std"] < 0.5 and row["cpg_amplitude"]["std"] < 0.5, row
        assert row["cpg_frequency_hz"]["mean"] == pytest.approx(ceiling, abs=0.3), row


def test_the_gait_start_smooth_policy_walks_little_dog_and_aliengo_smooth_and_starts_a1_and_aliengo():
    # docs/results.md, "Starting in the gait" (issue 14): every robot smooth over 8 envs x 18 s without a fall; from
    # rest A1 and Aliengo no longer fall (the ceiling policy: 2 each in 8 envs), LittleDog still may (2 in 8).
    state = torch.load(SMOOTH_GAIT_POLICY, map_location="cpu", weights_only=False)
    env = state["infos"]["train_config"]["env"]
    assert env["reset"]["start_in_gait"] and env["cpg"]["coupling_gait"] == "trot"
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    result, _ = evaluate_checkpoint(
        SMOOTH_GAIT_POLICY, ["little_dog", "aliengo"], seconds=5.0, warmup_s=2.0, envs_per_robot=1
    )
    rows = {row["robot"]: row for row in result.rows}
    for robot, velocity in (("little_dog", 0.8), ("aliengo", 1.2)):  # the paper's 0.8; Aliengo: 2/3 of its 1.84
        row = rows[robot]
        assert row["falls"] == 0 and row["forward_velocity"] > velocity, row
        assert row["cpg_frequency_hz"]["std"] < 0.5 and row["cpg_amplitude"]["std"] < 0.5, row
    started = _play_by_robot(SMOOTH_GAIT_POLICY, ["a1", "aliengo"], seconds=2.0)  # from rest: the start
    assert all(row["falls"] == 0 for row in started.values()), started


def _held_commands(policy, cases) -> list[dict]:
    """An omni policy (steering, commands, the 1 Hz floor) playing each (robot, command) of ``cases`` for 4 s from
    one env: its rows, after checking that none fell."""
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


def test_the_omni_policy_walks_forward_sideways_and_turns_on_command():
    # docs/results.md (issue 15). Standing still would give errors equal to the commands (0.6 m/s, 0.3 m/s, 0.5 rad/s).
    forward, sideways, turning = _held_commands(
        OMNI_POLICY, (("aliengo", (0.6, 0.0, 0.0)), ("anymal_c", (0.0, 0.3, 0.0)), ("dog3", (0.0, 0.0, 0.5)))
    )
    assert forward["forward_velocity"] > 0.4 and forward["tracking_error"] < 0.35, forward
    assert sideways["lateral_velocity"] > 0.15 and sideways["tracking_error"] < 0.2, sideways
    assert turning["yaw_rate"] > 0.25 and turning["yaw_rate_error"] < 0.3 and turning["speed"] < 0.2, turning


def test_the_gpu_heldout_policy_walks_b1_which_it_never_saw():
    # docs/results.md (issue 17), "Held-out robots with the GPU policy".
    state = torch.load(HELDOUT_GPU_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    (row,) = play(HELDOUT_GPU_POLICY, robots=["b1"], seconds=4.0)
    assert row["falls"] == 0 and row["forward_velocity"] > 1.0, row


def test_the_hardware_policy_walks_a1_at_its_one_metre_per_second():
    # docs/results.md (issue 17), "Payload": unloaded A1 1.26 m/s over 8 envs x 20 s, with v_max = 1 m/s.
    state = torch.load(HARDWARE_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["v_max"] == 1.0
    assert sorted(state["infos"]["robot_names"]) == ["a1", "go1"]
    (row,) = play(HARDWARE_POLICY, robots=["a1"], seconds=4.0)
    assert row["falls"] == 0 and 0.8 < row["forward_velocity"] < 1.6, row


def test_the_gpu_omni_policy_follows_forward_sideways_and_turning_commands():
    # docs/results.md (issue 15), "The GPU omni policy".
    forward, sideways, turning = _held_commands(
        OMNI_GPU_POLICY, (("go1", (1.0, 0.0, 0.0)), ("spot", (0.0, -0.4, 0.0)), ("dog2", (0.0, 0.0, -0.8)))
    )
    assert forward["forward_velocity"] > 0.7 and forward["tracking_error"] < 0.3, forward
    assert sideways["lateral_velocity"] < -0.25 and sideways["tracking_error"] < 0.2, sideways
    assert turning["yaw_rate"] < -0.5 and turning["yaw_rate_error"] < 0.3 and turning["speed"] < 0.2, turning


def test_the_stand_omni_policy_holds_still_on_zero_and_turns_on_command():
    # docs/results.md (issue 15), "omni_stand": 8 of 16 robots meet the goal; HyQ holds still at 0.026 m/s over 4 s.
    state = torch.load(OMNI_STAND_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["cpg"]["stand_on_zero_command"]
    still, turning = _held_commands(OMNI_STAND_POLICY, (("hyq", (0.0, 0.0, 0.0)), ("anymal_c", (0.0, 0.0, 0.8))))
    assert still["speed"] < 0.035, still  # omni_h200.pt: 0.042
    assert turning["yaw_rate"] > 0.5 and turning["yaw_rate_error"] < 0.3 and turning["speed"] < 0.2, turning


def test_the_error_cost_omni_policy_holds_spot_and_aliengo_still_where_omni_stand_drifts():
    # docs/results.md (issue 15), "The error costs on the GPU": 13 of 16 robots meet the goal. Here (1 env, 4 s) it
    # gives Spot 0.045 m/s and Aliengo 0.038 at the zero command and Dog2 an error of 0.098 m/s; omni_stand_h100.pt,
    # its start, gives 0.090, 0.067 and 0.134 and fails all three.
    state = torch.load(OMNI_ABS_POLICY, map_location="cpu", weights_only=False)
    reward = state["infos"]["train_config"]["env"]["reward"]
    assert reward["lin_vel_abs_error_weight"] == 10.0 and reward["yaw_rate_abs_error_weight"] == 5.0
    cases = (("spot", (0.0, 0.0, 0.0)), ("aliengo", (0.0, 0.0, 0.0)), ("dog2", (0.8, -0.3, 0.0)))
    spot, aliengo, dog2 = _held_commands(OMNI_ABS_POLICY, cases)
    assert spot["speed"] < 0.06 and aliengo["speed"] < 0.05, (spot, aliengo)
    assert dog2["tracking_error"] < 0.12 and dog2["yaw_rate_error"] < 0.2, dog2


def test_the_filtered_omni_policy_follows_commands_with_cpg_commands_that_change_twenty_times_less_per_step():
    # docs/results.md (issue 15), "Both filters on the commanded policy". Here (1 env, 4 s from a reset) the frequency
    # changes by 0.025-0.035 Hz per control step (Spot forward, ANYmal C sideways, Dog2 turning) and the amplitude by
    # 0.017-0.024; omni_stand_abs_ft_h100.pt, its start, gives 0.40-0.63 Hz and 0.07-0.21 on the same three.
    state = torch.load(OMNI_SMOOTH_POLICY, map_location="cpu", weights_only=False)
    cpg = state["infos"]["train_config"]["env"]["cpg"]
    assert cpg["frequency_tau_s"] == 0.2 and cpg["amplitude_tau_s"] == 0.2
    cases = (("spot", (0.8, 0.0, 0.0)), ("anymal_c", (0.0, 0.3, 0.0)), ("dog2", (0.0, 0.0, -0.8)))
    forward, sideways, turning = _held_commands(OMNI_SMOOTH_POLICY, cases)
    assert forward["forward_velocity"] > 0.6 and forward["tracking_error"] < 0.3, forward
    assert sideways["lateral_velocity"] > 0.25 and sideways["tracking_error"] < 0.1, sideways
    assert turning["yaw_rate"] < -0.6 and turning["yaw_rate_error"] < 0.15 and turning["speed"] < 0.1, turning
    for row in (forward, sideways, turning):
        assert row["cpg_frequency_hz"]["step_change"] < 0.06 and row["cpg_amplitude"]["step_change"] < 0.04, row
    (jumpy,) = _held_commands(OMNI_ABS_POLICY, cases[:1])
    assert jumpy["cpg_frequency_hz"]["step_change"] > 0.3 and jumpy["cpg_amplitude"]["step_change"] > 0.1, jumpy


def test_the_smooth_yaw_omni_policy_keeps_little_dog_up_where_the_filtered_policy_falls():
    # docs/results.md (issue 15), "The filtered policy continued". The goal's random commands, 2 envs, 3 s from a
    # reset, seed 0: omni_smooth_h200.pt, its start, falls 3 times on LittleDog (in the first second, while its legs
    # come into step); this policy, trained from the trot's phases, none, with a linear error of 0.15 m/s (0.33).
    from manyquad.evaluation.play import CommandPlan, play_commands

    state = torch.load(OMNI_SMOOTH_YAW_POLICY, map_location="cpu", weights_only=False)
    env = state["infos"]["train_config"]["env"]
    assert env["reset"]["start_in_gait"] and env["reward"]["yaw_rate_abs_error_weight"] == 15.0
    assert env["cpg"]["frequency_tau_s"] == 0.2 and env["cpg"]["amplitude_tau_s"] == 0.2

    def little_dog(policy: Path) -> dict:
        plan = CommandPlan("goal")
        (row,) = play_commands(policy, plan, robots=["little_dog"], seconds=3.0, envs_per_robot=2, seed=0).rows
        return row

    steady, start = little_dog(OMNI_SMOOTH_YAW_POLICY), little_dog(OMNI_SMOOTH_POLICY)
    assert steady["falls"] == 0 and steady["tracking_error"] < 0.25, steady
    assert start["falls"] > 0, start


def test_the_entropy_free_omni_policy_holds_go1_still_and_turns_the_two_small_robots_where_the_error_cost_one_misses():
    # docs/results.md (issue 15), "Without the entropy bonus on the GPU": 16 of 16 robots meet the goal. Here (1 env,
    # 4 s) Go1 moves at 0.033 m/s under the zero command and the yaw-rate error of Spot-Micro and LittleDog turning
    # at 0.8 rad/s is 0.103 and 0.095; omni_stand_abs_ft_h100.pt (13 of 16) gives 0.055, 0.147 and 0.142.
    state = torch.load(OMNI_ENT_POLICY, map_location="cpu", weights_only=False)
    config = state["infos"]["train_config"]
    assert config["ppo"]["entropy_coef"] == 0.0 and config["env"]["reward"]["yaw_rate_abs_error_weight"] == 15.0
    cases = (("go1", (0.0, 0.0, 0.0)), ("spot_micro", (0.0, 0.0, 0.8)), ("little_dog", (0.0, 0.0, -0.8)))
    still, spot_micro, little_dog = _held_commands(OMNI_ENT_POLICY, cases)
    assert still["speed"] < 0.045, still
    assert spot_micro["yaw_rate_error"] < 0.125 and little_dog["yaw_rate_error"] < 0.12, (spot_micro, little_dog)
    old_still, old_spot_micro, old_little_dog = _held_commands(OMNI_ABS_POLICY, cases)
    assert old_still["speed"] > 0.045, old_still
    assert old_spot_micro["yaw_rate_error"] > 0.125 and old_little_dog["yaw_rate_error"] > 0.12, (
        old_spot_micro,
        old_little_dog,
    )


def test_the_16_robot_hardware_policy_carries_15_kg_on_a1_at_more_than_0_8_metres_per_second():
    # docs/results.md (issue 17), "Payload": 1.31 m/s with 15 kg over 8 envs x 20 s, no fall (the goal: 0.8).
    from manyquad.evaluation.experiments import payload

    state = torch.load(HARDWARE16_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["v_max"] == 1.0 and len(state["infos"]["robot_names"]) == 16
    (row,) = payload(HARDWARE16_POLICY, robot="a1", loads=[15.0], seconds=5.0, envs_per_load=1)
    assert row["load_kg"] == 15.0 and row["falls"] == 0 and row["forward_velocity"] > 0.8, row


def test_the_heading_heldout_policy_walks_dog3_and_b1_which_it_never_saw():
    # docs/results.md (issue 17), "The heading observed": Dog3 1.59 m/s and B1 1.39 over 8 envs x 20 s, no fall.
    state = torch.load(HELDOUT_HEADING_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["runner"]["total_samples"] == 1.4e8
    rows = play(HELDOUT_HEADING_POLICY, robots=["b1", "dog3"], seconds=4.0)
    assert [row["robot"] for row in rows] == ["b1", "dog3"]
    assert all(row["falls"] == 0 and row["forward_velocity"] > 1.0 for row in rows), rows


def test_the_coupled_heldout_policy_walks_dog3_which_the_uncoupled_cpu_one_could_not():
    # docs/results.md (issue 17), "The phases coupled": over 8 envs x 20 s Dog3 2.27 m/s (126 % of all16_cpu_heading.pt)
    # and B1 1.63 with no fall; heldout_cpu.pt, the same config uncoupled, walked Dog3 at 0.71 m/s with 8 falls.
    state = torch.load(HELDOUT_COUPLED_POLICY, map_location="cpu", weights_only=False)
    assert state["infos"]["train_config"]["env"]["cpg"]["phase_coupling"] == 4.0
    rows = _play_by_robot(HELDOUT_COUPLED_POLICY, ["dog3", "b1"])
    dog3, b1 = rows["dog3"], rows["b1"]
    assert dog3["falls"] == 0 and dog3["forward_velocity"] > 0.8 * 1.80, dog3  # all16_cpu_heading.pt: 1.80 m/s
    assert b1["falls"] == 0 and b1["forward_velocity"] > 0.8 * 1.65, b1  # all16_cpu_heading.pt: 1.65 m/s


def test_the_coupled_all16_baseline_walks_hyq_dog3_and_b1():
    # docs/results.md, "The coupled all-16 baseline" (issue 17): over 8 envs x 20 s HyQ 1.55 m/s (3 falls, after its
    # start), Dog3 1.73 and B1 1.66 with none; heldout_coupled_cpu.pt, which never saw them, walks them at 98-131 %.
    state = torch.load(COUPLED_BASELINE_POLICY, map_location="cpu", weights_only=False)
    config = state["infos"]["train_config"]
    assert config["env"]["cpg"]["phase_coupling"] == 4.0 and len(state["infos"]["robot_names"]) == 16
    rows = _play_by_robot(COUPLED_BASELINE_POLICY, list(HELD_OUT))
    for robot in HELD_OUT:
        assert rows[robot]["forward_velocity"] > 1.0, rows[robot]
    assert rows["dog3"]["falls"] == 0 and rows["b1"]["falls"] == 0, rows
