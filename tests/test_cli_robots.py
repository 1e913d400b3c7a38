"""`manyquad robots list|author|check` as a user runs them."""

import json
import subprocess
import sys

from manyquad.assets import ASSET_DIR, SPEC_DIR
from manyquad.cli import main
from manyquad.robots import load_spec


def test_list_json_reads_the_usd_files(capsys):
    assert main(["robots", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 16
    a1 = next(r for r in rows if r["name"] == "a1")
    spec = load_spec(SPEC_DIR / "a1.toml")
    assert (a1["morphology"], a1["dof"], a1["h_m"], a1["kp"], a1["kd"]) == (1, 12, 0.3, 100.0, 2.7)
    assert abs(a1["mass_kg"] - spec.total_mass) < 1e-3


def test_list_table(capsys):
    assert main(["robots", "list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["name", "morph", "dof", "mass[kg]", "h[m]", "Kp", "Kd"]
    assert len(out) == 17 and any(line.startswith("dog3 ") and " 16 " in line for line in out)


def test_author_one_spec(tmp_path, capsys):
    out = tmp_path / "solo.usda"
    assert main(["robots", "author", str(SPEC_DIR / "solo.toml"), "-o", str(out)]) == 0
    assert out.read_text() == (ASSET_DIR / "solo.usda").read_text()


def test_check_stands_a_robot():
    # A subprocess, as a user runs it: the console entry point and its exit code.
    proc = subprocess.run(
        [sys.executable, "-m", "manyquad.cli", "robots", "check", str(ASSET_DIR / "spot_micro.usda"), "--seconds", "1"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = dict(line.split(None, 1) for line in proc.stdout.splitlines() if line.split(None, 1)[-1:] and " " in line)
    assert lines["stood"] == "yes"
    assert float(lines["tilt"].split()[0]) < 10.0
