"""A robot as a standalone MuJoCo MJCF file, written by MuJoCo's own writer from the env's Newton model.

The model is the env's, built the same way (``sim.groups.build_model``: the robot's USD import without its drives,
one world, Newton's ground plane, on the CPU) and handed to ``SolverMuJoCo`` with the env's solver options
(``sim.groups.solver_options``) and ``save_to_mjcf``: Newton converts it to an ``MjSpec`` and writes
``spec.to_xml()``. So masses, inertias, joints and their limits, armature, geoms with their contact filters,
friction, solref/solimp and margins, the integrator (implicitfast), cone, solver and its iterations are those the
env simulates. Two things Newton sets only at run time are written in afterwards, through MuJoCo's spec again:

- ``option/timestep``: ``SolverMuJoCo.step`` sets it on every call (the env's ``physics_dt``); the saved file would
  hold MuJoCo's default of 2 ms.
- the joint-limit ``solreflimit``: Newton derives it per joint from its limit stiffness and damping
  (``joint_limit_ke``/``kd``, "force space") when it compiles the model, and deliberately does not save it
  (``save_to_mjcf`` keeps only authored MuJoCo values); the saved file would hold MuJoCo's default (0.02, 1)
  instead of, on A1, time constants of 7-61 ms and damping ratios of 0.09-0.26. We copy the compiled model's
  ``jnt_solref``. Without it the same torques gave joint angles 0.3 rad apart within 0.3 s of a sweep into the
  limits; with it, 1e-5 to 1e-4 (``tests/evaluation/test_sim2sim.py``).

Actuation: the file has **no actuators**. The env's PD law (``kernels/joint_pd.py``) is an explicit torque, clipped
to the joint's limit, written into Newton's ``control.joint_f``, which SolverMuJoCo copies verbatim into MuJoCo's
``qfrc_applied``. The sim-to-sim loop (``evaluation.sim2sim``) does the same with ``data.qfrc_applied``: MuJoCo
motor actuators would only add a ``ctrl`` indirection and their own force clamp (the joints'
``actuatorfrcrange``, which the file carries from the USD torque limits but which acts on actuators only).

Names: MuJoCo's joints and bodies are Newton's labels with ``/`` replaced by ``_`` (``/Robot/joints/FL_knee`` ->
``_Robot_joints_FL_knee``); geoms are the shape's label and Newton's shape index (``/Robot/FL_calf/foot_0``).
:func:`mjcf_joint_name` and :func:`mjcf_geom_label` give them from our robot layout.
"""

from __future__ import annotations

import logging
import re
import tempfile
from pathlib import Path

import numpy as np

from manyquad.control.constants import LEG_NAMES
from manyquad.files import write_text
from manyquad.robots.authoring import ROOT_PATH, joint_label, link_names

GEOM_INDEX_SUFFIX = re.compile(r"_\d+$")
"""Newton appends its shape index to each geom's name."""


def mjcf_joint_name(leg: int, joint: int) -> str:
    """The MJCF name of one of our leg joints, e.g. ``_Robot_joints_FL_knee`` (leg FL..HR, joint abd..ankle)."""
    return f"{ROOT_PATH}/joints/{joint_label(leg, joint)}".replace("/", "_")


def mjcf_base_body_name() -> str:
    """The MJCF name of the base body."""
    return f"{ROOT_PATH}/base".replace("/", "_")


def mjcf_geom_label(name: str) -> str:
    """The USD prim path of an exported geom: its MJCF name without Newton's shape index."""
    return GEOM_INDEX_SUFFIX.sub("", name)


def foot_geom_label(leg: int, dof: int) -> str:
    """The USD prim path of a leg's foot sphere (on its last link), as the robot's USD reader finds it."""
    return f"{ROOT_PATH}/{LEG_NAMES[leg]}_{link_names(dof)[-1]}/foot"


def base_geom_label() -> str:
    """The USD prim path of the base's collision box."""
    return f"{ROOT_PATH}/base/collision"


def export_mjcf(
    robot: str, out_path: str | Path, *, physics_dt: float = 0.001, usd_dir: str | Path | None = None
) -> Path:
    """Write ``robot`` (a library name, a ``.usda`` path, or a ``.usda`` in ``usd_dir``) standing on the ground
    plane as a standalone MJCF file at ``out_path``, with the env's solver options and ``physics_dt`` [s] as its
    timestep. Returns the path."""
    import mujoco
    import newton

    from manyquad.robots.usd_reader import robot_stem
    from manyquad.sim.groups import SimConfig, build_model, load_assets, solver_options

    config = SimConfig(physics_dt=physics_dt, control_mode="torque")
    asset = load_assets([robot], usd_dir, config)[robot]
    model = build_model([asset], np.zeros(1, dtype=np.int32), "cpu", config)
    solver_logger = logging.getLogger(newton.solvers.SolverMuJoCo.__module__)
    level = solver_logger.level
    solver_logger.setLevel(logging.WARNING)  # not its "Saved mujoco model to <temporary file>"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            saved = Path(tmp) / f"{robot_stem(robot)}.xml"
            solver = newton.solvers.SolverMuJoCo(model, **solver_options(config), save_to_mjcf=str(saved))
            spec = mujoco.MjSpec.from_file(str(saved))
    finally:
        solver_logger.setLevel(level)
    compiled = solver.mj_model
    spec.modelname = robot_stem(robot)
    spec.option.timestep = physics_dt
    for joint in spec.joints:
        index = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_JOINT, joint.name)
        if compiled.jnt_limited[index]:
            joint.solref_limit = compiled.jnt_solref[index].copy()
    spec.comment = (
        f"manyquad robot {robot}: Newton {newton.__version__} SolverMuJoCo(save_to_mjcf) of the env's model and"
        f" solver options, timestep {physics_dt:g} s and Newton's joint-limit solref written in. No actuators: apply"
        " the PD torques through qfrc_applied (manyquad.sim.mjcf_export)."
    )
    out_path = Path(out_path)
    return write_text(out_path, spec.to_xml())
