"""rsl-rl's ``OnPolicyRunner``, changed only where a long run needs it: checkpoints, resume, progress.

rsl-rl's learn loop is used as it is. What changes:

- ``save`` writes atomically (``manyquad.training.checkpoint``) and names a checkpoint by the number of completed
  iterations ``n``, storing ``iter = n``. rsl-rl calls ``save`` after every iteration (``save_interval = 1`` in its
  config); we write a file every ``[runner].save_interval`` iterations and after the last one.
- ``load`` restores rsl-rl's state (models, optimizer, ``iter``) and then, explicitly, the adaptive learning rate
  into ``alg.learning_rate`` and every optimizer param group. Because ``iter`` counts completed iterations, rsl-rl's
  ``learn`` resumes at the next one (rsl-rl's own ``model_<it>.pt`` would re-run iteration ``it``).
- The logger prints one progress line per iteration (``manyquad.training.progress``).
- ``learn(..., deadline=t)`` stops at the first iteration boundary after ``time.monotonic()`` passes ``t``,
  with a checkpoint: ``save`` (rsl-rl calls it after every iteration) writes it and raises :class:`_TimeUp`,
  which ends rsl-rl's loop; ``learn`` catches it. A GPU call of bounded length resumes from there.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner

import manyquad
from manyquad.training.checkpoint import save_checkpoint
from manyquad.training.progress import ProgressLogger


class _TimeUp(Exception):
    """Ends rsl-rl's learn loop at an iteration boundary once the run's time is up."""


class ManyQuadRunner(OnPolicyRunner):
    """On-policy PPO runner over a run folder (TensorBoard events, checkpoints, the latest pointer)."""

    def __init__(
        self,
        env: VecEnv,
        train_cfg: dict[str, Any],
        run_dir: str | Path,
        *,
        device: str,
        save_interval: int,
        infos: dict[str, Any],
        robot_names: list[str],
        verbose: bool = False,
    ):
        """``infos`` goes into every checkpoint (what ``play`` needs to rebuild the env and the policy)."""
        super().__init__(env, train_cfg, log_dir=str(run_dir), device=device)
        self.run_dir = Path(run_dir)
        self.save_interval = save_interval
        self.infos = infos
        self.logger = ProgressLogger(
            log_dir=str(run_dir),
            cfg=self.cfg,
            env_cfg=env.cfg,
            num_envs=env.num_envs,
            is_distributed=self.is_distributed,
            gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank,
            device=device,
            robot_names=robot_names,
            verbose=verbose,
        )
        # rsl-rl stores `git status` and `git diff` of the repos holding these files in <run>/git/ (our code's);
        # GIT_OPTIONAL_LOCKS=0 keeps that `git status` from refreshing (writing) the repo's index.
        self.logger.git_status_repos = [manyquad.__file__]
        os.environ.setdefault("GIT_OPTIONAL_LOCKS", "0")
        self._end_iteration = 0
        self._saved_iteration = -1
        self._deadline: float | None = None

    @property
    def iterations_done(self) -> int:
        """Completed PPO iterations (after ``load``, and after ``learn``)."""
        return self.current_learning_iteration

    def learn(
        self, num_learning_iterations: int, init_at_random_ep_len: bool = False, deadline: float | None = None
    ) -> None:
        """rsl-rl's learn loop for ``num_learning_iterations`` more iterations (at least one), or until
        ``time.monotonic()`` passes ``deadline`` [s] (then it stops after the current iteration, checkpointed)."""
        if num_learning_iterations < 1:
            raise ValueError(f"learn: need at least one iteration, got {num_learning_iterations}")
        self._end_iteration = self.current_learning_iteration + num_learning_iterations
        self._deadline = deadline
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len=init_at_random_ep_len)
        except _TimeUp:
            self.logger.stop_logging_writer()
            self.current_learning_iteration = self._saved_iteration
            print(f"time limit reached: stopped after iteration {self._saved_iteration} (checkpointed)", flush=True)
            return
        self.current_learning_iteration = self._end_iteration  # rsl-rl leaves the last iteration's 0-based index

    def save(self, path: str | None = None, infos: dict | None = None) -> None:
        """Checkpoint after rsl-rl's iteration ``current_learning_iteration`` (0-based): write ``model_<n>.pt``,
        ``n = current_learning_iteration + 1``, when ``n`` is a multiple of the save interval or the last one.

        ``path`` (rsl-rl's name for the file) is ignored: files are named by ``n`` in the run folder.
        """
        done = self.current_learning_iteration + 1
        time_up = self._deadline is not None and time.monotonic() >= self._deadline and done < self._end_iteration
        scheduled = done != self._saved_iteration and (done % self.save_interval == 0 or done == self._end_iteration)
        if not (time_up or scheduled):
            return
        state = self.alg.save()
        state["iter"] = done
        state["infos"] = {**self.infos, **(infos or {}), "learning_rate": self.alg.learning_rate, "iterations": done}
        save_checkpoint(self.run_dir, state, done)
        self._saved_iteration = done
        if time_up:
            raise _TimeUp

    def load(
        self, path: str | Path, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None
    ) -> dict:
        """Restore models, optimizer, iteration count and learning rate; return the checkpoint's ``infos``."""
        infos = super().load(str(path), load_cfg, strict, map_location or self.device)
        learning_rate = infos["learning_rate"]
        self.alg.learning_rate = learning_rate
        for group in self.alg.optimizer.param_groups:
            group["lr"] = learning_rate
        self._saved_iteration = self.current_learning_iteration
        return infos
