"""A reward term is one declaration (``manyquad.envs.rewards.REWARD_TERMS``): the config's weights, the command
terms, the columns and the logging follow from it, and a new term takes one kernel and one entry. A termination term
likewise (``manyquad.kernels.termination.TERMINATION_TERMS``): one Warp function and one entry."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from manyquad.envs import rewards
from manyquad.envs.config import EnvConfig, RewardConfig


def test_the_config_the_command_terms_and_the_log_are_the_declarations():
    weights = [f.name for f in dataclasses.fields(RewardConfig) if f.name.endswith("_weight")]
    assert weights == [f"{t.name}_weight" for t in rewards.REWARD_TERMS]
    assert {t.name: t.weight for t in rewards.REWARD_TERMS} == {
        name.removesuffix("_weight"): getattr(RewardConfig(), name) for name in weights
    }
    assert RewardConfig().active_terms == ("forward", "orientation", "energy")  # the paper's reward
    assert rewards.TERM_NAMES[:5] == ("forward", "orientation", "energy", "action_bound", "action_rate")
    assert rewards.COMMAND_TERMS == (
        "lin_vel_tracking", "yaw_rate_tracking", "lin_vel_progress", "yaw_rate_progress", "lin_vel_abs_error",
        "yaw_rate_abs_error", "zero_command_frequency",
    )  # fmt: skip
    assert rewards.ALWAYS_LOGGED == ("forward", "orientation", "energy", "action_bound", "action_rate")
    rewards.check_terms()


def test_a_broken_declaration_is_refused():
    forward = rewards.term("forward")
    with pytest.raises(RuntimeError, match="no kernel"):
        rewards.check_terms((dataclasses.replace(forward, kernel="reward_terms.no_such_term"),))
    with pytest.raises(RuntimeError, match="takes 5 arguments"):
        rewards.check_terms((dataclasses.replace(forward, inputs=("motion",)),))
    with pytest.raises(RuntimeError, match="unknown inputs"):
        rewards.check_terms((dataclasses.replace(forward, inputs=("forward_max", "terrain")),))
    with pytest.raises(RuntimeError, match="declared twice"):
        rewards.check_terms((forward, forward))
    with pytest.raises(KeyError, match="no reward term 'fast'"):
        rewards.term("fast")


NEW_KERNEL = '''
import warp as wp

from manyquad.kernels.base_motion import M_BASE_HEIGHT


@wp.kernel
def base_height_term(
    weight: float,
    column: int,
    # Data in:
    motion_in: wp.array2d[float],
    command_in: wp.array2d[float],
    # Data out:
    reward_terms_out: wp.array2d[float],
):
    """``base_height``: ``weight * z_base`` [m] (reads the command only to be a command term)."""
    w = wp.tid()
    reward_terms_out[w, column] = weight * motion_in[w, M_BASE_HEIGHT] + 0.0 * command_in[w, 0]
'''

NEW_ENTRY = """
    RewardTerm(
        name="base_height",
        kernel="new_terms:base_height_term",
        inputs=("motion", "command"),
        weight=0.0,
        doc="Weight of the base's height [1/m].",
    ),
"""

SCRIPT = '''
import importlib.abc, importlib.machinery, pathlib, sys

import numpy as np
import torch


class WithNewEntry(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """``manyquad.envs.rewards`` with one more entry at the end of REWARD_TERMS (as a contributor would add it)."""

    def find_spec(self, name, path, target=None):
        if name != "manyquad.envs.rewards":
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        self.origin, spec.loader = spec.origin, self
        return spec

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        source = pathlib.Path(self.origin).read_text()
        end = '\\n)\\n"""Every reward term, in the order'
        assert source.count(end) == 1
        exec(compile(source.replace(end, ENTRY.rstrip() + end), self.origin, "exec"), module.__dict__)


sys.meta_path.insert(0, WithNewEntry())

from manyquad.envs import CommandConfig, EnvConfig, ManyQuadrupedEnv, RewardConfig, rewards
from manyquad.kernels.base_motion import M_BASE_HEIGHT
from manyquad.policy.config import config_from_dict

assert rewards.TERM_NAMES[-1] == "base_height" and "base_height" in rewards.COMMAND_TERMS
assert RewardConfig().base_height_weight == 0.0  # a config field, from the entry
try:
    EnvConfig(robots={"a1": 1}, reward=RewardConfig(base_height_weight=1.0))
    raise AssertionError("a command term without commands was accepted")
except ValueError as exc:
    assert "base_height track a command: set commands.enabled" in str(exc), exc
cfg = EnvConfig(
    robots={"a1": 1}, commands=CommandConfig(enabled=True), reward=RewardConfig(base_height_weight=3.0)
)
env = ManyQuadrupedEnv(cfg)
_, _, _, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
column = rewards.TERM_NAMES.index("base_height")
got = env._reward_terms_t[:, column].numpy()
want = np.float32(3.0) * env._motion_t[:, M_BASE_HEIGHT].numpy()
assert np.array_equal(got, want) and (got > 0.0).all(), (got, want)
assert "/robot/a1/reward_base_height" in extras["log"]
table = {"name": "t", "env": {"robots": {"a1": 1}, "commands": {"enabled": True}, "reward": {"base_height_weight": 2}},
         "runner": {"max_iterations": 1}}
assert config_from_dict(table).env.reward.weight("base_height") == 2.0  # a TOML key too
print("ok")
'''


def test_a_new_term_is_one_kernel_and_one_entry(tmp_path: Path):
    """A kernel in its own file and one ``RewardTerm`` entry appended to ``REWARD_TERMS`` (nothing else): the env
    config takes its weight (and refuses it without commands, as it reads the command), the env launches it into
    its own column and logs it, and a TOML config may set it."""
    (tmp_path / "new_terms.py").write_text(NEW_KERNEL)
    script = tmp_path / "run.py"
    script.write_text(f"ENTRY = {NEW_ENTRY!r}\n" + textwrap.dedent(SCRIPT))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stdout[-3000:] + proc.stderr[-3000:]


def test_the_paper_config_launches_the_paper_s_terms_only():
    launches = rewards.reward_launches(
        rewards.TermInputs(
            control_dt=0.01, forward_max=0.015, lin_vel_sigma=0.25, yaw_rate_sigma=0.25, motion="m", command="c",
            rpy_at_reset="rpy", action_raw="a_raw", action="a", action_prev="a_prev",
        ),
        EnvConfig(robots={"a1": 1}).reward.active_weights,
        "terms",
    )  # fmt: skip
    assert [(kernel.func.__name__, args) for kernel, args in launches] == [
        ("forward_term", [8.0, 0, 0.015, "m", "terms"]),
        ("orientation_term", [0.25, 1, "m", "rpy", "terms"]),
        ("energy_term", [1e-5, 2, "m", "terms"]),
    ]


NEW_CONDITION = '''
import warp as wp

from manyquad.kernels.base_motion import M_TILT
from manyquad.kernels.termination import TerminationModel


@wp.func
def is_upside_down(motion_in: wp.array2d[float], w: int, length: int, model: TerminationModel) -> bool:
    """``upside_down``: the base's z axis more than 3 rad from the world's."""
    return motion_in[w, M_TILT] > 3.0
'''

TERMINATION_SCRIPT = """
import numpy as np
import warp as wp

import new_condition
from manyquad.kernels import base_motion as bm
from manyquad.kernels import termination as tm

# The one entry: first in priority, a fall, its own code.
tm.TERMINATION_TERMS = (tm.Termination("upside_down", new_condition.is_upside_down, 9), *tm.TERMINATION_TERMS)
m = np.zeros((3, bm.MOTION_DIM), dtype=np.float32)
m[:, bm.MOTION_COLUMN["finite"]] = 1.0
m[:, bm.MOTION_COLUMN["base_height"]] = 1.0
m[:, bm.MOTION_COLUMN["tilt"]] = [3.1, 2.0, 0.1]  # upside down (and tilted), tilted, upright
model = tm.TerminationModel()
model.nominal_height = wp.array(np.ones(3, np.float32), dtype=float)
model.time_out_length = wp.array(np.full(3, 100, np.int32), dtype=int)
model.min_height_fraction, model.max_tilt, model.base_contact_height = 0.5, 1.0, -1.0
done, time_out, reason = (wp.zeros(3, dtype=int) for _ in range(3))
inputs = [model, wp.array(m, dtype=float), wp.zeros(3, dtype=int), wp.zeros(1, dtype=int)]
wp.launch(tm.evaluate_termination, dim=3, inputs=inputs, outputs=[done, time_out, reason])
assert reason.numpy().tolist() == [9, tm.DONE_TILT, tm.DONE_NONE], reason.numpy()
assert done.numpy().tolist() == [1, 1, 0] and time_out.numpy().tolist() == [0, 0, 0]
print("ok")
"""


def test_a_new_termination_is_one_function_and_one_entry(tmp_path: Path):
    """A Warp condition in its own file and one ``Termination`` entry: the termination kernel, made from the list,
    decides it in its priority and writes its code."""
    (tmp_path / "new_condition.py").write_text(NEW_CONDITION)
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(TERMINATION_SCRIPT))
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stdout[-3000:] + proc.stderr[-3000:]
