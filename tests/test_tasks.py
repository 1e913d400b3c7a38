"""The tasks: each has its config and its shipped policy, the README's table is ``manyquad tasks --markdown``, a
task's name stands for its policy wherever a command takes ``--checkpoint``, and the goals judge rows as stated."""

from pathlib import Path

import pytest

from manyquad.cli import main
from manyquad.evaluation import goals
from manyquad.evaluation.goal_docs import DocsBlockError, goal_block, read_block, replace_block, tasks_block
from manyquad.policy.config import load_config
from manyquad.policy.tasks import HEADLINE, TASKS, TaskError, get_task, resolve_checkpoint

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", TASKS)
def test_every_task_has_its_config_policy_and_goal(name):
    task = get_task(name)
    assert task.config_path.is_file() and task.policy_path.is_file()
    assert load_config(task.config_path).name == name
    assert task.goal in goals.GOALS
    derived = task.policy_config()["derived"]
    assert derived["num_actions"] in (8, 16) and len(derived["robot_names"]) >= 13


def test_policies_holds_only_the_tasks_policies():
    assert sorted(p.stem for p in (ROOT / "policies").glob("*.pt")) == sorted(TASKS)
    assert HEADLINE in TASKS


def test_the_readme_table_is_what_manyquad_tasks_prints():
    body = read_block((ROOT / "README.md").read_text(), "tasks")
    assert body is not None, "README.md has no tasks block"
    assert body.strip() == tasks_block().strip(), "README's tasks table is stale: run `manyquad tasks --write-docs`"


@pytest.mark.parametrize("name", TASKS)
def test_the_results_goal_tables_are_the_recorded_measurements(name):
    body = read_block((ROOT / "docs" / "results.md").read_text(), f"goal:{name}")
    assert body is not None, f"docs/results.md has no goal:{name} block"
    assert TASKS[name].goal_record() is not None, f"no recorded goal: run `manyquad goal {name} --record`"
    assert body.strip() == goal_block(name).strip(), "stale goal table: run `manyquad tasks --write-docs`"


def test_write_docs_fills_the_blocks_and_names_a_missing_one(tmp_path, monkeypatch):
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("# x\n<!-- tasks:begin -->\nold\n<!-- tasks:end -->\nafter\n")
    blocks = "".join(f"<!-- goal:{name}:begin -->\n<!-- goal:{name}:end -->\n" for name in TASKS)
    (tmp_path / "docs" / "results.md").write_text(blocks)
    monkeypatch.chdir(tmp_path)
    assert main(["tasks", "--write-docs"]) == 0
    readme = (tmp_path / "README.md").read_text()
    assert read_block(readme, "tasks").strip() == tasks_block().strip() and readme.endswith("after\n")
    assert (
        read_block((tmp_path / "docs" / "results.md").read_text(), "goal:velocity").strip()
        == goal_block("velocity").strip()
    )
    with pytest.raises(DocsBlockError, match=r"README.md: no <!-- tasks:begin -->"):
        replace_block("no block here", "tasks", "x", "README.md")


def test_a_task_name_stands_for_its_shipped_policy(tmp_path, monkeypatch):
    assert resolve_checkpoint("velocity") == TASKS["velocity"].policy_path
    assert resolve_checkpoint("runs/x/model_5.pt") == Path("runs/x/model_5.pt")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "forward").write_text("a file of that name wins")  # a path that exists is a path
    assert resolve_checkpoint("forward") == Path("forward")


def test_unknown_task_and_bad_goal_arguments_are_one_line_errors(capsys):
    with pytest.raises(TaskError, match=r"no task 'walk' \(tasks: forward, paper"):
        get_task("walk")
    assert main(["goal", "walk"]) == 2
    assert "manyquad goal: no task 'walk'" in capsys.readouterr().err
    assert main(["goal", "forward", "--record", "--checkpoint", "paper"]) == 2
    assert "--record keeps the shipped policy's result" in capsys.readouterr().err


def test_goal_result_verdicts_and_tables():
    rows = [
        {"robot": "a1", "v": 1.6, "meets": True, "misses": []},
        {"robot": "spot", "v": 1.2, "meets": False, "misses": ["v_x 1.20 < 1.55"]},
    ]
    result = goals.GoalResult("forward", "the goal", [("v", "v_x [m/s]", "{:.2f}")], rows)
    assert (result.met, result.meets, result.summary) == (1, False, "no: 1 of 2 robots")
    assert "| spot | 1.20 | no: v_x 1.20 < 1.55 |" in result.markdown()
    assert result.text().splitlines()[1].split() == ["a1", "1.60", "yes"]
    assert result.as_json()["robots_meeting_it"] == 1


def test_forward_goal_judges_each_robot_against_the_paper(monkeypatch):
    """The real goal on the headline policy, shortened: each verdict follows from its row's own numbers."""
    monkeypatch.setattr(goals, "FORWARD_SECONDS", 0.5)
    monkeypatch.setattr(goals, "FORWARD_ENVS", 1)
    result = goals.forward_goal(TASKS["forward"].policy_path)
    assert len(result.rows) == 16
    for row in result.rows:
        paper = goals.paper_velocity(row["robot"])
        assert row["paper_velocity"] == paper
        assert row["meets"] == (row["forward_velocity"] >= paper and row["falls"] == 0)
        assert row["of_paper"] == pytest.approx(row["forward_velocity"] / paper)
