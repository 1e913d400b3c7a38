"""``manyquad experiment robustness``: each sweep's level reaches the env as its perturbation, the rows and the
summary count what happened, and the command line writes its JSON and one figure per sweep."""

import json
from pathlib import Path

import pytest

from manyquad.cli import main
from manyquad.evaluation.robustness import SWEEPS, check_sweeps, robustness, robustness_report, sweep_summary

POLICY = Path(__file__).resolve().parents[2] / "policies" / "velocity.pt"


def test_every_sweep_s_levels_make_valid_perturbations_and_the_nominal_is_the_default_world():
    from manyquad.envs import PerturbationConfig

    for sweep in SWEEPS.values():
        if sweep.nominal is None:  # every level perturbs (the push directions)
            assert all(sweep.perturbations(level) != PerturbationConfig() for level in sweep.levels), sweep.name
            continue
        assert sweep.nominal in sweep.levels, sweep.name
        nominal = sweep.perturbations(sweep.nominal)
        if sweep.name == "friction":  # the files' friction is 1.0: the nominal level sets it to what it is
            assert nominal.friction == [1.0, 1.0]
        else:
            assert nominal == PerturbationConfig(), sweep.name
        for level in sweep.levels:
            sweep.perturbations(level)  # validated by PerturbationConfig
    with pytest.raises(ValueError, match="no sweep 'wind'"):
        check_sweeps(["push", "wind"])


def test_pushes_are_dealt_only_above_the_nominal_level():
    rows = robustness(POLICY, ["push"], ["a1"], seconds=3.2, envs_per_robot=2)
    push = {row["level"]: row for row in rows if row["sweep"] == "push"}
    assert push[0.0]["pushes"] == 0 and push[0.0]["falls_per_push"] is None
    assert all(push[level]["pushes"] >= 2 for level in (0.5, 1.0, 1.5))  # 2 envs, each pushed 2-3 s after its reset
    summary = {(row["sweep"], row["level"]): row for row in sweep_summary(rows)}
    assert summary["push", 1.0]["pushes"] == push[1.0]["pushes"] and summary["push", 1.0]["robots"] == 1


def test_the_command_writes_rows_and_a_figure_per_sweep(tmp_path, capsys):
    out = tmp_path / "robust.json"
    argv = ["experiment", "robustness", "--checkpoint", POLICY, "--baseline", POLICY, "--sweeps", "latency"]
    argv += ["--robots", "a1", "--envs", "1", "--seconds", "0.2", "--json", out, "--figures", tmp_path / "fig"]
    assert main([str(a) for a in argv]) == 0
    printed = capsys.readouterr().out
    assert "robustness of policy" in printed and "robustness of baseline" in printed
    rows = json.loads(out.read_text())["rows"]
    assert sorted((row["policy"], row["level"]) for row in rows) == [
        ("baseline", 0.0), ("baseline", 1.0), ("baseline", 2.0), ("policy", 0.0), ("policy", 1.0), ("policy", 2.0),
    ]  # fmt: skip
    latency = {row["level"]: row for row in rows if row["policy"] == "policy"}
    assert latency[0.0]["error_ratio"] == pytest.approx(1.0)
    assert latency[2.0]["tracking_error"] != latency[0.0]["tracking_error"]  # the delay reaches the walk
    figure = tmp_path / "fig" / "robustness_latency.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_push_direction_sweep_pushes_every_level_and_has_no_error_ratio():
    rows = robustness(POLICY, ["push_direction"], ["a1"], seconds=3.2, envs_per_robot=1)
    assert [row["level"] for row in rows] == [0.0, 90.0, 180.0, 270.0]
    assert all(row["pushes"] >= 1 and row["error_ratio"] is None for row in rows)


@pytest.mark.slow  # two spawned processes import and load every module anew (about 100 s on 2 cores)
def test_jobs_give_the_rows_of_one_process():
    kwargs = {"sweeps": ["latency"], "robots": ["a1"], "seconds": 0.3, "envs_per_robot": 1}
    one = robustness_report(POLICY, POLICY, **kwargs)
    two = robustness_report(POLICY, POLICY, jobs=2, **kwargs)
    assert [(row["policy"], row["sweep"], row["level"]) for row in one][:2] == [
        ("policy", "latency", 0.0), ("policy", "latency", 1.0),
    ]  # fmt: skip
    assert two == one
