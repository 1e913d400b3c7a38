"""Sim-to-sim: the exported MJCF is the env's Newton model; the committed policy walks in native MuJoCo as in ours.

- ``manyquad export --mjcf`` writes a file that MuJoCo loads, with the robot's mass, joints, limits, armature,
  friction, timestep and integrator, and no actuators;
- the same PD law applied on Newton's SolverMuJoCo (MuJoCo Warp, the env's solver) and on native MuJoCo with the
  exported file gives the same trajectory (a sweep that drives the joints into their limits and the robot off the
  ground: the joint-limit solref and the timestep that the export writes in matter here);
- ``manyquad.evaluation.sim2sim`` runs the committed policy on A1 for 2 s in native MuJoCo: it walks, at our env's
  velocity within ``VELOCITY_TOLERANCE``;
- ``manyquad sim2sim`` rejects a missing or invalid ``--onnx`` file with a one-line message.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from evaluation_helpers import run_cli

from manyquad.cli import main
from manyquad.evaluation.native_mujoco import load_mjcf_robot
from manyquad.evaluation.sim2sim import episode_ends, heading_velocity, sim2sim
from manyquad.robots.usd_reader import load_robot_usd, robot_usd_path
from manyquad.sim import mjcf_export

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "policies" / "paper.pt"
ROBOTS = ("a1", "dog1")
"""A 12-joint and a 16-joint robot."""
VELOCITY_TOLERANCE = 0.10
"""|native / ours - 1| allowed over 2 s on A1. The sensors agree to 1e-5 at first, but the walking robot is
chaotic: the two trajectories part after about 0.2 s (a 1e-5 observation difference grows to actions 0.5 apart
within 0.3 s); over 2 s the mean velocities agreed to 1.7 % (1.442 vs 1.468 m/s)."""
TRAJECTORY_TOLERANCE = 1e-3
"""[m, rad] max |native - Newton| of the base position and joint angles over the open-loop sweep (observed over 0.3 s:
6e-6 on A1, 1.3e-4 on Dog1; with MuJoCo's default joint-limit solref instead of the one the export writes in, 0.29
and 0.06)."""


@pytest.fixture(scope="module")
def mjcf_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("mjcf")
    run_cli(["export", "--mjcf", out, "--robots", ",".join(ROBOTS)])
    return out


@pytest.fixture(scope="module")
def paper_onnx(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("onnx") / "paper.onnx"
    run_cli(["export", "--checkpoint", POLICY, "-o", path])
    return path


@pytest.mark.parametrize("name", ROBOTS)
def test_exported_mjcf_holds_the_robot(mjcf_dir, name):
    asset = load_robot_usd(robot_usd_path(name))
    params, builder = asset.params, asset.builder
    model = mujoco.MjModel.from_xml_path(str(mjcf_dir / f"{name}.xml"))
    assert model.nu == 0  # torques through qfrc_applied
    assert model.opt.timestep == pytest.approx(0.001)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert float(np.sum(model.body_mass)) == pytest.approx(asset.total_mass, rel=1e-6)
    assert model.njnt == 1 + params.dof  # the free base and the leg joints
    robot = load_mjcf_robot(mjcf_dir / f"{name}.xml", params.dof, 0.001)
    joints = [model.dof_jntid[dof] for dof in robot.joint_dof]
    assert model.jnt_limited[joints].all()
    ranges = model.jnt_range[joints]
    np.testing.assert_allclose(ranges[:, 0], asset.geometry.joint_lower.reshape(-1), atol=1e-5)
    np.testing.assert_allclose(ranges[:, 1], asset.geometry.joint_upper.reshape(-1), atol=1e-5)
    armature = np.asarray(builder.joint_armature)[asset.joint_dofs.reshape(-1)]
    np.testing.assert_allclose(model.dof_armature[robot.joint_dof], armature, rtol=1e-6)
    feet = [asset.foot_shapes[leg] for leg in range(4)]
    np.testing.assert_allclose(model.geom_friction[robot.foot_geoms, 0], np.asarray(builder.shape_material_mu)[feet])
    np.testing.assert_allclose(model.geom_size[robot.foot_geoms, 0], params.foot_radius, rtol=1e-6)
    ground = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE]
    assert len(ground) == 1 and model.geom_bodyid[ground[0]] == 0


@pytest.mark.parametrize("name", ROBOTS)
def test_exported_mjcf_steps_like_newton(mjcf_dir, name):
    """Open loop (a PD sweep computed from each side's own state), from the env's reset pose."""
    import newton

    from manyquad.sim.groups import SimConfig, build_group

    asset = load_robot_usd(robot_usd_path(name))
    p = asset.params
    group = build_group([name], {name: 1}, {name: asset}, "cpu", SimConfig())
    robot = load_mjcf_robot(mjcf_dir / f"{name}.xml", p.dof, 0.001)
    m = robot.model
    d = mujoco.MjData(m)
    nominal, height = p.nominal_q.reshape(-1), p.nominal_base_z + 0.01
    d.qpos[:7] = [0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0]
    d.qpos[robot.joint_qpos] = nominal
    coords, dofs = asset.joint_coords.reshape(-1), asset.joint_dofs.reshape(-1)
    q = group.state_0.joint_q.numpy()
    q[:7] = [0.0, 0.0, height, 0.0, 0.0, 0.0, 1.0]
    q[coords] = nominal
    group.state_0.joint_q.assign(q)
    newton.eval_fk(group.model, group.state_0.joint_q, group.state_0.joint_qd, group.state_0)
    sweep = np.tile([0.3, 1.0, 2.0, 1.0][: p.joints_per_leg], 4) * 0.6
    tau_max = p.max_torque.reshape(-1)

    def pd(target, q, qd):
        return np.clip(p.paper.kp * (target - q) - p.paper.kd * qd, -tau_max, tau_max)

    worst = 0.0
    for k in range(300):
        target = nominal + sweep * np.sin(2.0 * np.pi * 2.0 * k * 0.001)
        s0, s1 = group.state_0, group.state_1
        q, qd = s0.joint_q.numpy(), s0.joint_qd.numpy()
        f = np.zeros(group.model.joint_dof_count, dtype=np.float32)
        f[dofs] = pd(target, q[coords], qd[dofs])
        group.control.joint_f.assign(f)
        group.solver.step(s0, s1, group.control, None, 0.001)
        group.state_0, group.state_1 = s1, s0
        d.qfrc_applied[robot.joint_dof] = pd(target, d.qpos[robot.joint_qpos], d.qvel[robot.joint_dof])
        mujoco.mj_step(m, d)
        q = group.state_0.joint_q.numpy()
        worst = max(worst, np.abs(q[:3] - d.qpos[:3]).max(), np.abs(q[coords] - d.qpos[robot.joint_qpos]).max())
    moved = np.abs(d.qpos[robot.joint_qpos] - nominal).max()
    print(f"{name}: worst |native - Newton| {worst:.1e} over 0.3 s; joints moved up to {moved:.2f} rad")
    assert moved > 0.3  # the sweep is not vacuous
    assert worst < TRAJECTORY_TOLERANCE


def test_the_committed_policy_walks_in_native_mujoco_as_in_our_env(mjcf_dir, paper_onnx):
    (row,) = sim2sim(["a1"], onnx=paper_onnx, checkpoint=POLICY, seconds=2.0, mjcf_dir=mjcf_dir)
    native, ours = row["native"], row["env"]
    print(f"a1 over 2 s: native MuJoCo {native}, our env {ours}")
    assert native["forward_velocity"] > 0.3
    assert native["falls"] == 0 and ours["falls"] == 0
    assert row["velocity_ratio"] == pytest.approx(native["forward_velocity"] / ours["forward_velocity"])
    assert abs(row["velocity_ratio"] - 1.0) < VELOCITY_TOLERANCE
    assert native["heading_velocity"] == pytest.approx(ours["heading_velocity"], rel=VELOCITY_TOLERANCE)


def test_sim2sim_cli_without_a_checkpoint_writes_native_rows(mjcf_dir, paper_onnx, tmp_path):
    out = tmp_path / "s2s.json"
    text = run_cli(["sim2sim", "--onnx", paper_onnx, "--robots", "a1", "--seconds", "0.2", "--mjcf-dir", mjcf_dir,
                    "--json", out])  # fmt: skip
    assert "v_x MuJoCo" in text
    (row,) = json.loads(out.read_text())["rows"]
    assert row["robot"] == "a1" and row["env"] is None and row["velocity_ratio"] is None
    assert np.isfinite(row["native"]["forward_velocity"]) and row["native"]["falls"] == 0


def test_a_robot_file_exports_and_runs_in_native_mujoco(paper_onnx, tmp_path):
    """``--robots path.usda`` in export --mjcf and sim2sim: the file's stem names the MJCF."""
    import shutil

    robot = tmp_path / "my_a1.usda"
    shutil.copy(robot_usd_path("a1"), robot)
    out = tmp_path / "mjcf"
    run_cli(["export", "--mjcf", out, "--robots", robot])
    assert (out / "my_a1.xml").is_file()
    report = tmp_path / "s2s.json"
    run_cli(["sim2sim", "--onnx", paper_onnx, "--robots", robot, "--seconds", "0.2", "--mjcf-dir", out,
             "--json", report])  # fmt: skip
    (row,) = json.loads(report.read_text())["rows"]
    assert row["robot"] == str(robot) and np.isfinite(row["native"]["forward_velocity"])


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda t: t / "nope.onnx", "nope.onnx: no such ONNX file"),
        (lambda t: _write(t / "bad.onnx", bytes(range(256)) * 8), "bad.onnx: not an ONNX model"),
        (lambda t: _write(t / "empty.onnx", b""), "empty.onnx: not an ONNX model"),
    ],
)
def test_sim2sim_rejects_a_bad_onnx_file_in_one_line(tmp_path, capsys, make, fragment):
    code = main(["sim2sim", "--onnx", str(make(tmp_path)), "--robots", "a1", "--seconds", "0.1"])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith("Warp CUDA warning")]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("manyquad sim2sim: ") and fragment in lines[0], err


def test_heading_velocity_ignores_the_drift_off_the_x_axis():
    """1 m/s along a heading of 60 degrees (0.5 m/s in world x); a reset after step 50 (back to the origin, yaw 0).
    Each episode's first step starts at yaw 0, so it counts cos(60 deg) of its displacement."""
    dt, heading = 0.01, np.radians(60.0)
    direction = np.array([np.cos(heading), np.sin(heading)])
    steps = np.concatenate([np.arange(1, 51), np.arange(1, 51)])
    steps[49] = 0  # the reset puts the base at the origin
    base_xy = direction * dt * steps[:, None]
    yaw = np.where(steps > 0, heading, 0.0)
    done = steps == 0
    kept_full, kept_first = 100 - 1 - 2, 2  # the reset step is left out; the two first steps count cos(heading)
    want = (kept_full + kept_first * np.cos(heading)) / (kept_full + kept_first)
    assert heading_velocity(base_xy, yaw, done, dt) == pytest.approx(want)
    assert heading_velocity(base_xy, yaw, np.zeros(100), dt) < want - 0.2  # counting the reset's jump back


def test_episode_ends_are_the_falls_and_the_time_outs():
    fell = np.zeros(10, dtype=bool)
    fell[2] = True
    assert np.flatnonzero(episode_ends(fell, 4)).tolist() == [2, 6]


def test_the_sim2sim_module_imports_no_simulator():
    """The native loop needs numpy, MuJoCo and onnxruntime only (imported when used)."""
    code = "import sys, manyquad.evaluation.sim2sim; print(sorted({'warp', 'newton', 'torch'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_mjcf_names_follow_newton_labels():
    assert mjcf_export.mjcf_joint_name(3, 2) == "_Robot_joints_HR_knee"
    assert mjcf_export.mjcf_geom_label("/Robot/FL_calf/foot_0") == "/Robot/FL_calf/foot"
    assert mjcf_export.foot_geom_label(0, 16) == "/Robot/FL_foot/foot"


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path
