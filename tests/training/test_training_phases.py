"""Training phases: a run's entropy coefficient and reward weights change at the configured fractions, the env's
reward after a switch is exactly that of an env built with the new weights, and bad phases are named errors."""

import dataclasses
import re

import pytest
import torch
from training_helpers import CONFIG_DIR, run_cli

from manyquad.envs import ManyQuadrupedEnv
from manyquad.envs.config import EnvConfig, RewardConfig
from manyquad.policy.config import ConfigError, load_config
from manyquad.policy.phases import PhaseSection, phase_at, phase_start_iterations, phase_values


def _tiny_velocity(folder, extra: str = "") -> str:
    """velocity.toml shrunk to a 12- and a 16-joint robot, 1 env each, 4 iterations: phases at 2 and 3."""
    text = (CONFIG_DIR / "velocity.toml").read_text()
    text = re.sub(r"robots = \[.*?\]\n", 'robots = ["a1", "dog1"]\n', text, flags=re.S)
    text = text.replace("envs_per_robot = 1024", "envs_per_robot = 1").replace('device = "cuda:0"', 'device = "cpu"')
    text = text.replace("[512, 256, 128]", "[32, 32]").replace("num_steps_per_env = 12", "num_steps_per_env = 8")
    text = re.sub(r"total_samples = .*\n", "max_iterations = 4\nsave_interval = 1\n", text)
    text = text.replace("save_interval = 100\n", "").replace("start = 0.8", "start = 0.75") + extra
    path = folder / "velocity_tiny.toml"
    path.write_text(text)
    return str(path)


def test_phase_arithmetic():
    phases = (
        PhaseSection(start=0.5, reward={"lin_vel_abs_error_weight": 10.0}),
        PhaseSection(start=0.8, entropy_coef=0.0),
    )
    starts = phase_start_iterations(phases, 2544)
    assert starts == [1272, 2036]
    assert [phase_at(i, starts) for i in (0, 1271, 1272, 2035, 2036, 2544)] == [0, 0, 1, 1, 2, 2]
    values = phase_values(phases, 0.01, RewardConfig())
    assert [v.entropy_coef for v in values] == [0.01, 0.01, 0.0]
    assert [v.reward.lin_vel_abs_error_weight for v in values] == [0.0, 10.0, 10.0]  # phases are cumulative


def test_a_run_switches_phase_at_the_configured_iterations_and_a_resume_starts_in_its_phase(tmp_path):
    config = _tiny_velocity(tmp_path)
    out = run_cli(["train", "--config", config, "--run-dir", tmp_path / "run", "--max-iterations", 3])
    assert re.search(r"it 2/3 .*\nphase 1 from iteration 3: entropy_coef 0.01; .*lin_vel_abs_error 10", out)
    assert "phase 2" not in out
    # The resumed run (3 iterations done) starts in phase 2: no entropy bonus from its first iteration.
    out = run_cli(["train", "--resume", tmp_path / "run"])
    assert re.search(r"phase 2 from iteration 4: entropy_coef 0;(.*\n)*it 4/4", out)


def test_set_reward_gives_the_reward_of_an_env_built_with_it():
    before = EnvConfig(robots={"a1": 2, "dog1": 1}, device="cpu", use_graph=True)
    after_reward = RewardConfig(forward_weight=4.0, energy_weight=0.0, roll_pitch_weight=0.5, lin_vel_z_weight=0.1)
    switched = ManyQuadrupedEnv(before)
    built = ManyQuadrupedEnv(dataclasses.replace(before, reward=after_reward))
    generator = torch.Generator().manual_seed(0)
    actions = [torch.rand(3, switched.num_actions, generator=generator) * 2 - 1 for _ in range(8)]
    for a in actions[:4]:
        switched.step(a)
        built.step(a)
    switched.set_reward(after_reward)
    for a in actions[4:]:
        _, reward_switched, _, _ = switched.step(a)
        _, reward_built, _, _ = built.step(a)
        assert torch.equal(reward_switched, reward_built)
    assert switched.captured  # the new launches were captured again


@pytest.mark.parametrize(
    "extra, message",
    [
        ("[[phases]]\nstart = 0.6\n", r"\[\[phases\]\] 3: start: must be in \(0.75, 1\)"),
        ("[[phases]]\nstart = 0.9\nreward = { no_such_weight = 1.0 }\n", r"reward.no_such_weight: not a reward weight"),
        ("[[phases]]\nstart = 0.9\nreward = { energy_weight = -1.0 }\n", r"energy_weight must be finite and >= 0"),
        ("[[phases]]\nstart = 0.9\nentropy_coef = -0.1\n", r"entropy_coef: must be finite and >= 0"),
        ("[[phases]]\nstart = 0.9\nspeed = 1\n", r"\[phases.3\].speed: unknown key"),
    ],
)
def test_a_bad_phase_is_an_error_naming_the_file_and_the_phase(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=rf"^velocity_tiny.toml: .*{message}"):
        load_config(_tiny_velocity(tmp_path, "\n" + extra))
