"""Fixtures of the training tests: the env they train on (real and fake), and one trained ``quick`` run.

Every test that takes ``env_factory`` runs twice: on the project's env (``manyquad.envs.ManyQuadrupedEnv``) and on
``fake_env.FakeQuadrupedEnv`` (same API, no physics), which tests the training machinery apart from the env.
The real variant is skipped only while ``src/manyquad/envs/env.py`` does not exist; once it does, an env that
fails to import or step fails these tests.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from training_helpers import CONFIG_DIR, FAKE_ENV_FACTORY, factory_args, run_cli

import manyquad

REAL_ENV_FILE = Path(manyquad.__file__).parent / "envs" / "env.py"


@pytest.fixture(scope="session", params=["real", "fake"])
def env_factory(request) -> str | None:
    """``--env-factory`` value: None for the real env, the fake env's ``module:class`` otherwise."""
    if request.param == "real" and not REAL_ENV_FILE.exists():
        pytest.skip(f"{REAL_ENV_FILE} does not exist yet")
    return None if request.param == "real" else FAKE_ENV_FACTORY


@pytest.fixture(scope="session")
def quick_run(env_factory, tmp_path_factory) -> tuple[Path, str]:
    """``manyquad train --config experiments/quick --max-iterations 2`` once per env: its run folder and its stdout."""
    run = tmp_path_factory.mktemp("quick") / "run"
    argv = ["train", "--config", CONFIG_DIR / "experiments" / "quick.toml", "--run-dir", run, "--max-iterations", 2]
    return run, run_cli(argv + factory_args(env_factory))
