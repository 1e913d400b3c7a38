"""The velocity task's env (commands, tracking terms, steering) trains end to end through rsl-rl on the CPU, and its
checkpoint rebuilds an actor of the right size: ``velocity.toml`` with two robots, one env each, a few iterations."""

import re
import shutil

import numpy as np
import torch
from training_helpers import CONFIG_DIR, run_cli

from manyquad.envs import ManyQuadrupedEnv
from manyquad.policy.policy_file import build_actor, evaluation_env_config, load_policy_checkpoint
from manyquad.training.checkpoint import list_checkpoints
from manyquad.training.curves import plotted_statistics, read_curves, robot_spread


def _tiny_omni(folder) -> str:
    """velocity.toml, shrunk: a 12-joint and a 16-joint robot, 1 env each, 16 steps per env, a small MLP."""
    text = (CONFIG_DIR / "velocity.toml").read_text()
    text = re.sub(r"robots = \[.*?\]\n", 'robots = ["a1", "dog1"]\n', text, flags=re.S)
    text = text.replace("envs_per_robot = 1024", "envs_per_robot = 1").replace('device = "cuda:0"', 'device = "cpu"')
    text = text.replace("[512, 256, 128]", "[64, 64]")
    text = text.replace("num_steps_per_env = 12", "num_steps_per_env = 16")
    text = re.sub(r"total_samples = .*\n", "max_iterations = 3\n", text)
    path = folder / "omni_tiny.toml"
    path.write_text(text)
    return str(path)


def test_omni_trains_three_iterations_and_its_checkpoint_plays(tmp_path):
    out = run_cli(["train", "--config", _tiny_omni(tmp_path), "--run-dir", tmp_path / "run"])
    assert "it 3/3" in out
    # The progress line reports each robot's tracking error, not its forward velocity (meaningless under commands).
    (line,) = [line for line in out.splitlines() if line.startswith("it 3/3")]
    errors = line.split("| err_v[m/s] ")[1].split()
    assert errors[::2] == ["a1", "dog1"] and all(0.0 <= float(e) < 5.0 for e in errors[1::2])
    # Its training curves plot the tracking errors (a forward-velocity panel would show about 0).
    curves = read_curves(tmp_path / "run")
    assert [stat for stat, _ in plotted_statistics(curves)][:2] == ["lin_vel_error", "yaw_rate_error"]
    assert all(np.isfinite(curves.robots[name]["lin_vel_error"]).all() for name in ("a1", "dog1"))
    out = run_cli(["curves", tmp_path / "run", "-o", tmp_path / "curves.png", "--window", 1])
    assert (tmp_path / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    a1_error = curves.robots["a1"]["lin_vel_error"][-1]
    assert f"a1             err_v {a1_error:.2f} m/s" in out and "v_x" not in out
    # Two commanded runs compare by their tracking errors: the mean over the robots and the worst robot.
    other = shutil.copytree(tmp_path / "run", tmp_path / "other", ignore=shutil.ignore_patterns("*.pt"))
    mean, worst = robot_spread(curves, "lin_vel_error", window=1)
    errors = np.stack([curves.robots[name]["lin_vel_error"] for name in curves.robots])
    np.testing.assert_allclose((mean, worst), (errors.mean(axis=0), errors.max(axis=0)), rtol=1e-6)
    out = run_cli(["curves", tmp_path / "run", other, "-o", tmp_path / "compare.png", "--window", 1])
    assert out.count(f"mean {mean[-1]:.2f} m/s, worst {worst[-1]:.2f} m/s") == 2
    assert "linear tracking error of 2 runs" in out
    (checkpoint,) = list_checkpoints(tmp_path / "run")[-1:]
    state, cfg = load_policy_checkpoint(checkpoint, "cpu")
    assert cfg.env.steering and cfg.env.commands.enabled and state["infos"]["num_actions"] == 16
    env = ManyQuadrupedEnv(evaluation_env_config(cfg.env, ["a1", "dog1"], 1, "cpu"))
    obs = env.get_observations()
    actor = build_actor(state, obs, env.num_actions, "cpu")
    env.set_command(torch.tensor([0.5, 0.0, 0.0]))
    for _ in range(5):
        with torch.no_grad():
            obs, *_ = env.step(actor(env.get_observations()))
    assert obs["policy"].shape == (2, 64) and torch.isfinite(obs["policy"]).all()


def test_the_velocity_config_is_the_commanded_task_in_the_fast_layout():
    from manyquad.policy.config import load_config

    gpu = load_config(CONFIG_DIR / "velocity.toml")
    assert gpu.env.num_envs == 16 * 1024 and gpu.runner.num_steps_per_env == 12 and gpu.max_iterations == 2544
    env = gpu.env
    assert env.steering and env.commands.enabled
    assert (env.commands.lin_vel_x, env.commands.lin_vel_y, env.commands.yaw_rate) == (
        [-1.0, 1.5],
        [-0.5, 0.5],
        [-1.0, 1.0],
    )
    assert "forward" not in env.reward.active_terms and "orientation" not in env.reward.active_terms
    assert {"lin_vel_tracking", "yaw_rate_tracking", "lin_vel_progress", "yaw_rate_progress", "roll_pitch"} <= set(
        env.reward.active_terms
    )
    assert env.cpg.frequency_min_hz == 1.0  # no standing by stopping the oscillators (docs/results.md)
