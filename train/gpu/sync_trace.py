"""Where DevicePPO's update still synchronizes with the host on CUDA: each synchronizing call's stack (our frames and
torch's callers), once per distinct place. Run on the GPU machine: python3 train/gpu/sync_trace.py"""

import collections
import sys
import traceback
import warnings
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "training"))
import test_device_ppo as t

from manyquad.policy.config import PPOSection

_, device = t._pair(PPOSection(num_learning_epochs=1, num_mini_batches=4), on="cuda:0")
t._update(device, 0)
places: collections.Counter[str] = collections.Counter()


def show(message, category, filename, lineno, file=None, line=None):
    stack = "".join(traceback.format_stack(limit=9)[:-1])
    places[stack] += 1


warnings.showwarning = show
warnings.simplefilter("always")
torch.cuda.synchronize()
torch.cuda.set_sync_debug_mode("warn")
t._update(device, 1)
torch.cuda.set_sync_debug_mode(0)
for stack, count in places.most_common():
    print(f"== {count} sync(s) at:\n{stack}")
