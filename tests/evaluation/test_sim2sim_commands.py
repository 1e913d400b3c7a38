"""Sim-to-sim of a policy that observes a velocity command (the omni task's tiny one-iteration policy, on A1):

- ``check_onnx_policy`` takes every observation the deployment controller assembles (``OPTIONAL_BLOCKS``);
- the native loop holds the command (the policy observes it) and measures each control step as the env does: its
  recorded heading-frame velocities and yaw rates, recomputed here from the base's recorded positions and yaws,
  and its ``tracking_error`` and ``yaw_rate_error``, recomputed from those;
- ``manyquad sim2sim --command`` reports the tracking on both sides, our env holding the same command (and, as the
  native loop, running full-length episodes: the omni config spreads its time-outs);
- without a checkpoint, the native loop applies the CPG the ONNX file records (the omni config's frequency floor);
- a commanded policy without ``--command``, and ``--command`` with a policy that takes none, stop in one line that
  names the policy.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from evaluation_helpers import linear_policy, run_cli

from manyquad.cli import main
from manyquad.errors import ManyquadError
from manyquad.evaluation.native_mujoco import LoopSettings, NativeLoop, load_mjcf_robot
from manyquad.evaluation.sim2sim import TRACKING_KEYS, check_onnx_policy, env_summaries, native_series, native_summary
from manyquad.policy.deploy import OBS_DIM, OPTIONAL_BLOCKS

COMMAND = (0.4, -0.1, 0.3)
"""v_x [m/s], v_y [m/s], yaw rate [rad/s]."""
SECONDS = 0.3
"""Simulated time of the native loop [s]."""
SIDES_TOLERANCE = 1e-3
"""[m/s, rad/s] |native - ours| of the tracking errors over 0.2 s from the one start, before the two trajectories
part (observed: 2e-8 and 4e-6)."""


@pytest.mark.parametrize("action_dim", [8, 16])
def test_check_onnx_policy_takes_every_observation_the_controller_assembles(tmp_path, action_dim):
    base = OBS_DIM - 8 + action_dim
    for extra, (heading, command) in OPTIONAL_BLOCKS.items():
        layout = check_onnx_policy(linear_policy(tmp_path / f"p{base + extra}.onnx", base + extra, action_dim))
        assert (layout.obs_dim, layout.observes_heading, layout.observes_command) == (base + extra, heading, command)
    with pytest.raises(ManyquadError, match=f"p{base + 1}.onnx: the policy takes {base + 1} observation entries"):
        check_onnx_policy(linear_policy(tmp_path / f"p{base + 1}.onnx", base + 1, action_dim))


def test_the_native_loop_holds_the_command_and_measures_its_tracking(omni_checkpoint, omni_onnx_policy, tmp_path):
    from manyquad.policy.policy_file import load_policy_checkpoint
    from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path
    from manyquad.sim.mjcf_export import export_mjcf

    settings = LoopSettings.from_env_config(load_policy_checkpoint(omni_checkpoint, "cpu")[1].env)
    asset = load_robot_usd(robot_usd_path("a1"))
    path = export_mjcf("a1", tmp_path / "a1.xml", physics_dt=settings.physics_dt)
    loop = NativeLoop(load_mjcf_robot(path, asset.params.dof, settings.physics_dt), asset, omni_onnx_policy,
                      settings, COMMAND)  # fmt: skip
    series = native_series(loop, SECONDS)
    summary = native_summary(series, settings.control_dt, COMMAND)
    np.testing.assert_allclose(loop.controller.observation[-3:], COMMAND, rtol=1e-6)  # observed, last
    assert not series["done"].any()  # one episode from the origin at yaw 0: the positions tell the steps
    xy = np.vstack([np.zeros((1, 2)), series["base_xy"]])
    yaw = np.concatenate([[0.0], series["yaw"]])
    turned = np.angle(np.exp(1j * np.diff(yaw)))
    heading = yaw[:-1] + 0.5 * turned
    step = np.diff(xy, axis=0)
    v_x = np.cos(heading) * step[:, 0] + np.sin(heading) * step[:, 1]
    v_y = -np.sin(heading) * step[:, 0] + np.cos(heading) * step[:, 1]
    lin_vel_h = np.stack([v_x, v_y], axis=1) / settings.control_dt
    np.testing.assert_allclose(series["lin_vel_h"], lin_vel_h, atol=1e-9)
    np.testing.assert_allclose(series["yaw_rate"], turned / settings.control_dt, atol=1e-9)
    assert np.abs(lin_vel_h).max() > 0.01  # the base moved: the comparison is not of zeros
    error = np.hypot(COMMAND[0] - lin_vel_h[:, 0], COMMAND[1] - lin_vel_h[:, 1])
    assert summary["tracking_error"] == pytest.approx(np.mean(error), rel=1e-9)
    yaw_error = np.abs(COMMAND[2] - turned / settings.control_dt)
    assert summary["yaw_rate_error"] == pytest.approx(np.mean(yaw_error), rel=1e-9)
    assert summary["forward_velocity_h"] == pytest.approx(np.mean(v_x) / settings.control_dt, rel=1e-9)
    assert summary["command"] == pytest.approx(COMMAND)


def test_our_env_side_runs_full_length_episodes(omni_checkpoint, monkeypatch):
    """The native loop never times out early; nor may our env (the omni config spreads its time-outs)."""
    from manyquad.evaluation import evaluate
    from manyquad.policy.policy_file import load_policy_checkpoint

    class Built(Exception):
        pass

    def stop(policy_env, seconds):
        raise Built(policy_env.env_config.reset)

    assert load_policy_checkpoint(omni_checkpoint, "cpu")[1].env.reset.spread_time_outs  # not vacuous
    monkeypatch.setattr(evaluate, "evaluate", stop)
    with pytest.raises(Built) as built:
        env_summaries(omni_checkpoint, ["a1"], 0.1)
    reset = built.value.args[0]
    assert not reset.spread_time_outs and (reset.yaw_range, reset.joint_noise, reset.random_phase) == (0.0, 0.0, False)


def test_sim2sim_of_a_commanded_policy_reports_tracking_on_both_sides(omni_checkpoint, omni_onnx_policy, tmp_path):
    out = tmp_path / "s2s.json"
    text = run_cli(["sim2sim", "--checkpoint", omni_checkpoint, "--onnx", omni_onnx_policy, "--robots", "a1",
                    "--seconds", "0.2", "--command", ",".join(map(str, COMMAND)), "--json", out])  # fmt: skip
    assert "err_v MuJoCo" in text and "err_wz ours" in text
    report = json.loads(out.read_text())
    (row,) = report["rows"]
    assert report["command"] == list(COMMAND)
    native, ours = row["native"], row["env"]
    print(f"a1 over 0.2 s under {COMMAND}: native MuJoCo {native}, our env {ours}")
    assert set(TRACKING_KEYS) <= set(native) and set(TRACKING_KEYS) <= set(ours)
    assert native["command"] == pytest.approx(COMMAND)
    np.testing.assert_allclose(ours["command"], COMMAND, rtol=1e-6)  # the env held it (its own record)
    for key in ("tracking_error", "yaw_rate_error"):
        assert native[key] == pytest.approx(ours[key], abs=SIDES_TOLERANCE), key


def test_without_a_checkpoint_the_native_loop_takes_the_cpg_the_onnx_file_records(
    omni_checkpoint, omni_onnx_policy, monkeypatch
):
    from manyquad.evaluation import sim2sim as module
    from manyquad.policy.policy_file import load_policy_checkpoint

    trained = load_policy_checkpoint(omni_checkpoint, "cpu")[1].env.cpg
    assert trained.frequency_min_hz > 0.0  # not the paper's CPG (EnvConfig's default): not vacuous
    loops = []

    def keep(*args, **kwargs):
        loops.append(NativeLoop(*args, **kwargs))
        return loops[-1]

    monkeypatch.setattr(module, "NativeLoop", keep)
    module.sim2sim(["a1"], onnx=omni_onnx_policy, seconds=0.02, command=COMMAND)
    assert loops[0].controller.cpg == trained


@pytest.mark.parametrize(
    ("obs_dim", "action_dim", "command", "fragment"),
    [
        (64, 16, [], "p64.onnx: the policy observes a velocity command (trained with [env.commands]); pass --command"),
        (53, 8, ["--command", "0.5,0,0"], "--command: {dir}/p53.onnx observes no velocity command"),
    ],
)
def test_sim2sim_refuses_a_command_mismatch_in_one_line(tmp_path, capsys, obs_dim, action_dim, command, fragment):
    policy = linear_policy(tmp_path / f"p{obs_dim}.onnx", obs_dim, action_dim)
    code = main(["sim2sim", "--onnx", str(policy), "--robots", "a1", "--seconds", "0.1", *command])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("Warp CUDA warning")]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("manyquad sim2sim: ") and fragment.format(dir=tmp_path) in lines[0], err


def test_sim2sim_names_the_checkpoint_of_a_commanded_policy_without_command(omni_checkpoint, capsys):
    code = main(["sim2sim", "--checkpoint", str(omni_checkpoint), "--robots", "a1", "--seconds", "0.1"])
    err = capsys.readouterr().err
    assert code == 2 and f"manyquad sim2sim: {omni_checkpoint}: the policy observes a velocity command" in err, err


def test_a_malformed_command_stops_at_parsing(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["sim2sim", "--onnx", "policy.onnx", "--command", "0.5,0"])
    assert stop.value.code == 2
    assert "argument --command: a command is VX,VY,WZ" in capsys.readouterr().err
