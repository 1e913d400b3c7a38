"""The package as users install it: a built wheel carries manyquad.kernels and the robot assets."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_kernels_import_without_torch_or_newton():
    code = (
        "import sys, manyquad.kernels.cpg, manyquad.kernels.joint_pd;"
        "print('torch' in sys.modules, 'newton' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


@pytest.fixture(scope="module")
def wheel_site(tmp_path_factory):
    pytest.importorskip("build")
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(dist), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = dist.glob("manyquad-*.whl")
    site = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
    )
    return site


def test_wheel_imports_kernels_and_assets(wheel_site, tmp_path):
    code = (
        "import manyquad.kernels.cpg as k, manyquad.assets as a, manyquad.robots.spec as s;"
        "print(k.__file__); print(a.ASSET_DIR); print(len(s.load_all_specs()), len(list(a.ASSET_DIR.glob('*.usda'))))"
    )
    env = {"PYTHONPATH": str(wheel_site), "PATH": ""}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert proc.returncode == 0, proc.stderr
    kernel_file, asset_dir, counts = proc.stdout.splitlines()
    assert kernel_file.startswith(str(wheel_site)) and asset_dir.startswith(str(wheel_site))
    assert counts == "16 16"
