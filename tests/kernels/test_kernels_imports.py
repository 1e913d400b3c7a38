"""The kernels layer imports Warp (and numpy) only: no torch, no newton. Its tables of constants and layouts import
no warp either: the numpy controller on a robot reads them."""

import subprocess
import sys

MODULES = (
    "constants",
    "structs",
    "cpg",
    "pattern",
    "leg_kinematics",
    "joint_pd",
    "action_layout",
    "action_terms",
    "base_state",
    "base_motion",
    "observation",
    "observation_layout",
    "reward_terms",
    "termination",
    "commands",
    "env_step",
    "perturbations",
    "perturbation_streams",
)
PLAIN_MODULES = ("constants", "action_layout", "observation_layout", "structs", "perturbation_streams")
"""The tables: plain Python."""


def _imported(modules: tuple[str, ...], roots: tuple[str, ...]) -> str:
    code = (
        "import sys\n"
        + "".join(f"import manyquad.kernels.{m}\n" for m in modules)
        + f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {roots!r})\n"
        + "print(','.join(bad))\n"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


def test_kernel_modules_pull_in_neither_torch_nor_newton():
    bad = _imported(MODULES, ("torch", "newton", "mujoco_warp"))
    assert bad == "", f"manyquad.kernels imported: {bad}"


def test_the_constant_tables_pull_in_no_warp():
    bad = _imported(PLAIN_MODULES, ("warp", "torch", "newton"))
    assert bad == "", f"manyquad.kernels' tables imported: {bad}"
