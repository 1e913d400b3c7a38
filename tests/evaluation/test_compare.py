"""``manyquad compare BEFORE AFTER``: two real ``manyquad eval`` reports side by side, and its errors by name."""

from __future__ import annotations

import copy
import json

import pytest
from evaluation_helpers import run_cli

from manyquad.errors import ManyquadError
from manyquad.evaluation.compare import compare_reports, load_report

ROBOTS = ("a1", "dog1")


@pytest.fixture(scope="module")
def report_dir(checkpoint, tmp_path_factory):
    """A real evaluation of the tiny run's policy on both robots (1 s, 2 envs each)."""
    out = tmp_path_factory.mktemp("eval_for_compare")
    robots = ",".join(ROBOTS)
    run_cli(["eval", "--checkpoint", checkpoint, "--robots", robots, "--seconds", 1, "--envs", 2, "--out", out])
    return out


def _row_line(markdown: str, robot: str) -> list[str]:
    line = next(line for line in markdown.splitlines() if line.startswith(f"| {robot} |"))
    return [cell.strip() for cell in line.strip("|").split("|")]


def test_a_report_against_itself(report_dir, tmp_path):
    out = tmp_path / "cmp" / "comparison.md"
    stdout = run_cli(["compare", report_dir, report_dir / "report.json", "-o", out])
    written = out.read_text()
    assert written in stdout and "not like for like" not in written and "in one report only" not in written
    rows = {row["robot"]: row for row in json.loads((report_dir / "report.json").read_text())["robots"]}
    for robot in ROBOTS:
        cells = _row_line(written, robot)
        v = f"{rows[robot]['forward_velocity']:.2f}"
        assert cells[1] == f"{v} / {v}" and cells[2] == f"{rows[robot]['falls']} / {rows[robot]['falls']}"
        f_std = f"{rows[robot]['cpg_frequency_hz']['std']:.2f}"
        assert cells[3] == f"{f_std} / {f_std}"
        assert cells[7] == rows[robot]["smooth_goal"] and cells[9] == rows[robot]["smooth_goal_stepped"]
    met = sum(row["smooth_goal"] == "yes" for row in rows.values())
    falls = sum(row["falls"] for row in rows.values())
    assert f"pooled {met} -> {met}" in written and f"falls {falls} -> {falls}" in written


def test_changes_show_and_unlike_settings_are_named(report_dir, tmp_path):
    before = json.loads((report_dir / "report.json").read_text())
    after = copy.deepcopy(before)
    after["seconds"] = before["seconds"] * 2
    a1 = next(row for row in after["robots"] if row["robot"] == "a1")
    a1["falls"], a1["forward_velocity"] = a1["falls"] + 3, -0.25
    after["robots"] = [a1]  # dog1 only in the first
    path = tmp_path / "after.json"
    path.write_text(json.dumps(after))
    markdown = compare_reports(report_dir, path)
    cells = _row_line(markdown, "a1")
    old = next(row for row in before["robots"] if row["robot"] == "a1")
    assert cells[1] == f"{old['forward_velocity']:.2f} / -0.25"
    assert cells[2] == f"{old['falls']} / {old['falls'] + 3}"
    assert cells[7].startswith("no: v_x -0.25 < ") and f"{old['falls'] + 3} falls" in cells[7]
    assert "| dog1 |" not in markdown and "in one report only (left out): dog1" in markdown
    assert f"**not like for like** (before / after): seconds {before['seconds']} / {after['seconds']}" in markdown
    assert f"falls {old['falls']} -> {old['falls'] + 3}" in markdown and "pooled " in markdown


def test_bad_reports_are_refused_by_name(report_dir, tmp_path):
    with pytest.raises(ManyquadError, match="no such evaluation report"):
        load_report(tmp_path / "missing")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(ManyquadError, match=r"broken\.json: not a readable evaluation report"):
        load_report(broken)
    report = json.loads((report_dir / "report.json").read_text())
    del report["robots"][1]["cpg_amplitude"]["time_std"]
    lacking = tmp_path / "lacking.json"
    lacking.write_text(json.dumps(report))
    with pytest.raises(ManyquadError, match=r"lacking\.json: robot dog1 has no field 'cpg_amplitude\.time_std'"):
        load_report(lacking)
    report["robots"][1]["cpg_amplitude"]["time_std"] = "0.3"
    lacking.write_text(json.dumps(report))
    with pytest.raises(ManyquadError, match=r"dog1's field 'cpg_amplitude\.time_std' must be a number, got '0\.3'"):
        load_report(lacking)
    report["robots"][1]["cpg_amplitude"]["time_std"] = 0.3
    report["robots"][0]["falls"] = None
    lacking.write_text(json.dumps(report))
    with pytest.raises(ManyquadError, match=r"robot a1's field 'falls' must be a number, got None"):
        load_report(lacking)
    lacking.write_text(json.dumps({**report, "robots": []}))
    with pytest.raises(ManyquadError, match="field 'robots' must be a non-empty list"):
        load_report(lacking)
    other = json.loads((report_dir / "report.json").read_text())
    for row in other["robots"]:
        row["robot"] = "go1_" + row["robot"]
    renamed = tmp_path / "renamed.json"
    renamed.write_text(json.dumps(other))
    with pytest.raises(ManyquadError, match="share no robot"):
        compare_reports(report_dir, renamed)
