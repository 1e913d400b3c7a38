"""The kernels layer imports Warp (and numpy) only: no torch, no newton (STYLE.md, layers with one-way imports)."""

import subprocess
import sys

MODULES = (
    "cpg",
    "pattern",
    "leg_kinematics",
    "joint_pd",
    "action_layout",
    "action_terms",
    "base_state",
    "base_motion",
    "observation",
    "reward_terms",
    "termination",
    "commands",
    "env_step",
)


def test_kernel_modules_pull_in_neither_torch_nor_newton():
    code = (
        "import sys\n"
        + "".join(f"import manyquad.kernels.{m}\n" for m in MODULES)
        + "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'newton', 'mujoco_warp'))\n"
        + "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"manyquad.kernels imported: {out.stdout.strip()}"
