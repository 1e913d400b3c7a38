"""rsl-rl's ``OnPolicyRunner``, changed only where a long run needs it: checkpoints, resume, progress.

rsl-rl's learn loop is used as it is. What changes:

- ``save`` writes atomically (``manyquad.training.checkpoint``) and names a checkpoint by the number of completed
  iterations ``n``, storing ``iter = n``. rsl-rl calls ``save`` after every iteration (``save_interval = 1`` in its
  config); we write a file every ``[runner].save_interval`` iterations and after the last one.
- ``load`` restores rsl-rl's state (models, optimizer, ``iter``) and then, explicitly, the adaptive learning rate
  into ``alg.learning_rate`` and every optimizer param group. Because ``iter`` counts completed iterations, rsl-rl's
  ``learn`` resumes at the next one (rsl-rl's own ``model_<it>.pt`` would re-run iteration ``it``).
- The algorithm is ``manyquad.training.ppo.DevicePPO`` (rsl-rl's PPO, its update without host syncs) unless
  ``[ppo] device_schedule = false`` picks rsl-rl's own; :func:`set_learning_rate` serves both, and checkpoints of
  either load in the other.
- The logger prints one progress line per iteration (``manyquad.training.progress``).
- ``learn(..., deadline=t)`` stops at the first iteration boundary after ``time.monotonic()`` passes ``t``,
  with a checkpoint: the logger's per-iteration hook (run on every rank) writes it and raises :class:`_TimeUp`,
  which ends rsl-rl's loop; ``learn`` catches it. A GPU call of bounded length resumes from there.
- Under ``torchrun`` (``manyquad.training.distributed``): NCCL between GPUs or gloo on the CPU; rank 0 decides
  the time limit for all; ``check_sync`` compares every rank's parameters after each update.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner

import manyquad
from manyquad.policy.phases import PhaseValues, phase_at
from manyquad.training import distributed
from manyquad.training.checkpoint import save_checkpoint
from manyquad.training.interrupt import StopRequest
from manyquad.training.ppo import DevicePPO
from manyquad.training.progress import ProgressLogger


def set_learning_rate(alg: Any, learning_rate: float) -> None:
    """PPO's learning rate (what its adaptive schedule reads) and every optimizer param group's [1/update]."""
    alg.learning_rate = learning_rate
    if isinstance(alg, DevicePPO):
        return  # its setter fills the device tensor that its param groups hold
    for group in alg.optimizer.param_groups:
        group["lr"] = learning_rate


class _TimeUp(Exception):
    """Ends rsl-rl's learn loop at an iteration boundary once the run's time is up, or a signal asked it to stop."""


class ManyQuadRunner(OnPolicyRunner):
    """On-policy PPO runner over a run folder (TensorBoard events, checkpoints, the latest pointer)."""

    current_learning_iteration: int  # rsl-rl's attribute (set in its __init__ and learn); rsl-rl has no types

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
        check_sync: bool = False,
        phases: list[PhaseValues] | None = None,
        phase_starts: list[int] | None = None,
    ):
        """``infos`` goes into every checkpoint (what ``play`` needs to rebuild the env and the policy).
        ``phases`` (the config's values first) switch at ``phase_starts`` (completed iterations)."""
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
        self.logger.after_iteration = self._after_iteration
        self.check_sync = check_sync
        # rsl-rl stores `git status` and `git diff` of the repos holding these files in <run>/git/ (our code's);
        # GIT_OPTIONAL_LOCKS=0 keeps that `git status` from refreshing (writing) the repo's index.
        self.logger.git_status_repos = [manyquad.__file__]
        os.environ.setdefault("GIT_OPTIONAL_LOCKS", "0")
        self._end_iteration = 0
        self._saved_iteration = -1
        self._stopped_at = 0
        self.phases = phases or []
        self.phase_starts = phase_starts or []
        self.phase = 0
        """The phase in force (0: the config's own values)."""
        self.stop_request = StopRequest()
        """Set by a signal (``training.interrupt``): the run stops after the current iteration, checkpointed."""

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
        self.enter_phase_of(self.current_learning_iteration)
        self.logger.deadline = deadline  # the progress line's ETA and the time limit below
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len=init_at_random_ep_len)
        except _TimeUp:
            if self.logger.writer is not None:
                self.logger.stop_logging_writer()
            self.current_learning_iteration = self._stopped_at
            why = f"{self.stop_request.name} received" if self.stop_request.requested else "time limit reached"
            print(f"{why}: stopped after iteration {self._stopped_at} (checkpointed)", flush=True)
            return
        self.current_learning_iteration = self._end_iteration  # rsl-rl leaves the last iteration's 0-based index

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's set-up, with the CPU (gloo) allowed besides one GPU per rank (NCCL)."""
        ctx = distributed.context_from_env()
        if not ctx.enabled or self.device.startswith("cuda"):
            super()._configure_multi_gpu()
            return
        self.gpu_world_size, self.is_distributed = ctx.world_size, True
        self.gpu_local_rank, self.gpu_global_rank = ctx.local_rank, ctx.rank
        self.cfg["multi_gpu"] = {"global_rank": ctx.rank, "local_rank": ctx.local_rank, "world_size": ctx.world_size}
        distributed.init_process_group(ctx, self.device)

    def enter_phase_of(self, iteration: int) -> None:
        """Switch to the phase in force once ``iteration`` iterations are done (nothing if already in it)."""
        if not self.phases:
            return
        phase = phase_at(iteration, self.phase_starts)
        if phase == self.phase:
            return
        values = self.phases[phase]
        self.alg.entropy_coef = values.entropy_coef
        self.env.set_reward(values.reward)
        self.phase = phase
        active = ", ".join(f"{t} {values.reward.weight(t):g}" for t in values.reward.active_terms)
        print(
            f"phase {phase} from iteration {iteration + 1}: entropy_coef {values.entropy_coef:g}; reward {active}",
            flush=True,
        )

    def _after_iteration(self, it: int) -> None:
        """Every rank, after iteration ``it`` (0-based): check the ranks agree; switch phase; stop in time,
        checkpointed."""
        done = it + 1
        if done < self._end_iteration:
            self.enter_phase_of(done)
        if self.is_distributed and self.check_sync:
            if not distributed.parameters_in_sync([self.alg.actor, self.alg.critic], self.device):
                raise RuntimeError(f"iteration {done}: the ranks' policy parameters differ")
            if self.gpu_global_rank == 0:
                print(f"parameters in sync on {self.gpu_world_size} ranks after iteration {done}", flush=True)
        deadline = self.logger.deadline
        time_up = deadline is not None and time.monotonic() >= deadline and done < self._end_iteration
        time_up = time_up or (self.stop_request.requested and done < self._end_iteration)
        if self.is_distributed:
            time_up = distributed.broadcast_flag(time_up, self.device)
        if time_up:
            if self.logger.writer is not None:  # rank 0
                self._write_checkpoint(done)
            self._stopped_at = done
            raise _TimeUp

    def save(self, path: str | None = None, infos: dict | None = None) -> None:
        """Checkpoint after rsl-rl's iteration ``current_learning_iteration`` (0-based): write ``model_<n>.pt``,
        ``n = current_learning_iteration + 1``, when ``n`` is a multiple of the save interval or the last one.

        ``path`` (rsl-rl's name for the file) is ignored: files are named by ``n`` in the run folder. rsl-rl calls
        this on rank 0 only.
        """
        done = self.current_learning_iteration + 1
        if done != self._saved_iteration and (done % self.save_interval == 0 or done == self._end_iteration):
            self._write_checkpoint(done, infos)

    def _write_checkpoint(self, done: int, infos: dict | None = None) -> None:
        state = self.alg.save()
        state["iter"] = done
        state["infos"] = {**self.infos, **(infos or {}), "learning_rate": self.alg.learning_rate, "iterations": done}
        save_checkpoint(self.run_dir, state, done)
        self._saved_iteration = done

    def load(
        self, path: str | Path, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None
    ) -> dict:
        """Restore models, optimizer, iteration count and learning rate; return the checkpoint's ``infos``."""
        infos = super().load(str(path), load_cfg, strict, map_location or self.device)
        set_learning_rate(self.alg, infos["learning_rate"])
        self._saved_iteration = self.current_learning_iteration
        return infos
