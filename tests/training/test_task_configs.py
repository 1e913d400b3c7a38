"""The tasks: each ``train/configs/<task>.toml`` trains its shipped ``policies/<task>.pt`` again from scratch.

A task's config resolves to the config its shipped policy recorded (``policies/<task>.config.json``), key for key,
except its name and experiment name; where the recorded run stopped before its config's budget (the CPU run, at its
time limit), the task's budget is the iterations that run made. ``velocity`` is a new one-run recipe for a policy
trained by a chain of fine-tunes, so it has no recorded config to match. Chains of ``extends`` stay short: no
config extends more than two levels deep.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
import torch
from training_helpers import CONFIG_DIR, ROOT

from manyquad.policy.config import config_from_dict, config_names, experiment_names, load_config

POLICIES = ROOT / "policies"
TASKS = ("paper", "forward", "forward_fast", "velocity", "robust", "smooth", "heldout", "hardware", "cpu")
RECORDED = tuple(task for task in TASKS if task != "velocity")
"""The tasks whose config is the shipped policy's recorded one."""
BUDGET_SET = {"cpu": "max_iterations"}
"""Tasks whose recorded run stopped early: the budget key the task config sets instead of the recorded one."""


def _comparable(data: dict, budget_key: str | None) -> dict:
    data = json.loads(json.dumps(data))
    data.pop("name")
    data["runner"].pop("experiment_name")
    if budget_key is not None:
        data["runner"].pop("max_iterations"), data["runner"].pop("total_samples")
    return data


def test_the_tasks_are_the_top_level_configs_and_each_has_its_shipped_policy():
    assert sorted(config_names()) == sorted(TASKS)
    assert sorted(path.stem for path in POLICIES.glob("*.pt")) == sorted(TASKS)
    for task in TASKS:
        assert (POLICIES / f"{task}.config.json").is_file(), task


@pytest.mark.parametrize("task", RECORDED)
def test_a_task_config_resolves_to_its_shipped_policys_recorded_config(task):
    cfg = load_config(CONFIG_DIR / f"{task}.toml")
    assert cfg.runner.experiment_name == f"manyquad_{task}"
    # A recorded config predates the keys added since; read through the loader, they take their defaults (off).
    recorded = config_from_dict(json.loads((POLICIES / f"{task}.config.json").read_text())["train_config"])
    budget_key = BUDGET_SET.get(task)
    assert _comparable(cfg.to_dict(), budget_key) == _comparable(recorded.to_dict(), budget_key)


@pytest.mark.parametrize("task", RECORDED)
def test_a_task_trains_as_many_iterations_as_its_shipped_policy_did(task):
    cfg = load_config(CONFIG_DIR / f"{task}.toml")
    infos = torch.load(POLICIES / f"{task}.pt", map_location="cpu", weights_only=False)["infos"]
    assert cfg.max_iterations == infos["iterations"]
    if task in BUDGET_SET:  # stopped early: the budget set is the iterations made, not the recorded samples
        assert getattr(cfg.runner, BUDGET_SET[task]) == infos["iterations"]


def _depth(path: Path, seen: tuple[Path, ...] = ()) -> int:
    """How many ``extends`` lie above ``path`` (0: a standalone config)."""
    base = tomllib.loads(path.read_text()).get("extends")
    if base is None:
        return 0
    base_path = path.parent / f"{base}.toml"
    if not base_path.exists():
        base_path = CONFIG_DIR / f"{base}.toml"
    assert base_path.exists() and base_path.resolve() not in seen, (path, base)
    return 1 + _depth(base_path, (*seen, path.resolve()))


ALL_CONFIGS = sorted(CONFIG_DIR.rglob("*.toml"))


@pytest.mark.parametrize("path", ALL_CONFIGS, ids=lambda p: str(p.relative_to(CONFIG_DIR)))
def test_no_config_extends_more_than_two_levels_deep(path):
    assert _depth(path) <= 2
    if path.parent == CONFIG_DIR:  # a task: at most one base
        assert _depth(path) <= 1


def test_the_experiments_each_extend_a_task():
    assert experiment_names()
    for name in experiment_names():
        path = CONFIG_DIR / f"{name}.toml"
        assert tomllib.loads(path.read_text()).get("extends") in TASKS, name
        cfg = load_config(path)
        assert cfg.name == path.stem and cfg.runner.experiment_name == f"manyquad_{path.stem}"
