"""The real env with a NaN put into one world's joint velocities at one control step (a physics blow-up, staged).

Training tests name it as ``--env-factory nan_env:NanOnceEnv``; :data:`RECORD` keeps what the test checks.
"""

from __future__ import annotations

import torch
import warp as wp

from manyquad.envs import EnvConfig, ManyQuadrupedEnv

POISON_STEP = 5
"""The control step before which world :data:`POISON_WORLD` of the first group gets a NaN joint velocity."""
POISON_WORLD = 1
RECORD: dict = {}


class NanOnceEnv(ManyQuadrupedEnv):
    def __init__(self, cfg: EnvConfig):
        super().__init__(cfg)
        self.steps = 0
        RECORD.clear()
        RECORD["env"] = self

    def step(self, actions: torch.Tensor):
        self.steps += 1
        if self.steps == POISON_STEP:
            g = self.groups[0]
            wp.to_torch(g.state_0.joint_qd).view(g.world_count, -1)[POISON_WORLD, 7] = float("nan")
            RECORD["lengths_before"] = self.episode_length_buf.clone()
        result = super().step(actions)
        if self.steps == POISON_STEP:
            RECORD["dones"] = result[2].clone()
            RECORD["lengths_after"] = self.episode_length_buf.clone()
            RECORD["reason"] = self._done_reason.numpy().copy()
            RECORD["finite"] = bool(torch.isfinite(result[0]["policy"]).all() and torch.isfinite(result[1]).all())
        return result
