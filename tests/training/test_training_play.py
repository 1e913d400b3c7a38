"""``manyquad play`` runs a checkpoint of the ``quick`` run and reports per robot."""

import dataclasses
import json
import math

import pytest
import torch
from tensordict import TensorDict
from training_helpers import factory_args, run_cli

from manyquad.policy.policy_file import build_actor, load_policy_checkpoint

COLUMNS = ["robot", "v_x[m/s]", "tilt[deg]", "turned[deg]", "falls", "f[Hz]", "r", "sd(v_x)"]


def _table(out: str) -> list[list[str]]:
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split() == COLUMNS)
    return [line.split() for line in lines[start + 1 :] if line.strip()]


def test_play_prints_a_row_of_finite_numbers_per_trained_robot(quick_run, env_factory, tmp_path):
    run, _ = quick_run
    report = tmp_path / "play.json"
    argv = ["play", "--checkpoint", run / "model_2.pt", "--seconds", 1.0, "--json", report]
    rows = _table(run_cli(argv + factory_args(env_factory)))
    trained = torch.load(run / "model_2.pt", weights_only=False)["infos"]["robot_names"]
    assert [row[0] for row in rows] == trained and len(rows) == 16
    for row in rows:
        assert len(row) == len(COLUMNS) and all(math.isfinite(float(x)) for x in row[1:]), row
        assert int(row[4]) >= 0 and float(row[2]) >= 0.0 and 0.0 <= float(row[3]) <= 180.0
        assert 0.0 <= float(row[5]) <= 5.0
        assert float(row[7]) >= 0.0  # the spread over the default 8 envs per robot
    data = json.loads(report.read_text())
    assert [r["robot"] for r in data["robots"]] == trained and data["seconds"] == 1.0 and data["envs_per_robot"] == 8
    assert all(math.isfinite(r[key]) for r in data["robots"] for key in r if key != "robot")


def test_play_on_chosen_robots(quick_run, env_factory):
    run, _ = quick_run
    argv = ["play", "--checkpoint", run / "model_2.pt", "--robots", "dog3,a1", "--seconds", 0.2]
    rows = _table(run_cli(argv + factory_args(env_factory)))
    assert sorted(row[0] for row in rows) == ["a1", "dog3"]


def test_play_means_over_several_envs_per_robot(quick_run, env_factory):
    if env_factory is not None:
        pytest.skip("the fake env has no initial conditions to spread")
    run, _ = quick_run
    argv = ["play", "--checkpoint", run / "model_2.pt", "--robots", "a1", "--envs", 3, "--seconds", 0.3]
    rows = _table(run_cli(argv))
    assert [row[0] for row in rows] == ["a1"]
    assert float(rows[0][7]) > 0.0, rows  # three initial conditions: three different velocities


def test_play_policy_is_the_deterministic_actor_with_its_normalizer(quick_run):
    run, _ = quick_run
    state, cfg = load_policy_checkpoint(run / "model_2.pt", "cpu")
    assert cfg.name == "quick"
    dim = state["infos"]["obs_dims"]["policy"]
    obs = {"policy": torch.randn(3, dim), "critic": torch.randn(3, state["infos"]["obs_dims"]["critic"])}
    obs = TensorDict(obs, batch_size=[3])
    actor = build_actor(state, obs, 8, "cpu")
    normalizer = state["actor_state_dict"]
    assert torch.equal(actor.obs_normalizer._mean, normalizer["obs_normalizer._mean"])
    assert int(normalizer["obs_normalizer.count"]) == 2 * 16 * 24  # updated on both rollouts of the run
    with torch.inference_mode():
        assert torch.equal(actor(obs), actor(obs))  # the mean, no sampling
        latent = (obs["policy"] - actor.obs_normalizer._mean) / (actor.obs_normalizer._std + actor.obs_normalizer.eps)
        assert torch.allclose(actor(obs), actor.mlp(latent))


def test_evaluation_runs_full_episodes_whatever_training_spread():
    from manyquad.envs import EnvConfig, ResetConfig
    from manyquad.policy.policy_file import evaluation_env_config

    trained = EnvConfig(robots={"a1": 64}, reset=ResetConfig(spread_time_outs=True, yaw_range=0.2))
    cfg = evaluation_env_config(trained, ["a1", "go1"], 3, "cpu", seed=4)
    assert cfg.robots == {"a1": 3, "go1": 3} and cfg.seed == 4
    assert not cfg.reset.spread_time_outs and cfg.reset.yaw_range == 0.2
    # A reset override (play --start-in-gait's) keeps the full episodes.
    in_gait = dataclasses.replace(trained.reset, start_in_gait=True)
    cfg = evaluation_env_config(trained, ["a1"], 1, "cpu", reset=in_gait)
    assert cfg.reset.start_in_gait and not cfg.reset.spread_time_outs and cfg.reset.yaw_range == 0.2


def test_play_couples_the_phases_when_asked(quick_run, env_factory, tmp_path):
    """``--phase-coupling`` on a policy trained without it: the envs run the coupled oscillators (another gait,
    another velocity) and the header and JSON say so; one robot, a short run."""
    from manyquad.evaluation.play import play

    if env_factory is not None:
        pytest.skip("the fake env has no oscillators to couple")
    run, _ = quick_run
    report = tmp_path / "coupled.json"
    argv = ["play", "--checkpoint", run / "model_2.pt", "--robots", "a1", "--seconds", 0.3, "--envs", 2]
    out = run_cli([*argv, "--phase-coupling", 4.0, "--coupling-gait", "pace", "--json", report])
    assert "phases coupled: w = 4.0 rad/s, pace" in out
    data = json.loads(report.read_text())
    assert (data["phase_coupling"], data["coupling_gait"]) == (4.0, "pace")
    coupled = play(run / "model_2.pt", robots=["a1"], seconds=0.3, envs_per_robot=2, phase_coupling=4.0)
    plain = play(run / "model_2.pt", robots=["a1"], seconds=0.3, envs_per_robot=2)
    assert coupled[0]["forward_velocity"] != plain[0]["forward_velocity"]  # the coupling changed the gait
