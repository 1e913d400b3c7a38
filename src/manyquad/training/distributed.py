"""Training over several processes started by ``torchrun``: rsl-rl's multi-GPU PPO through torch.distributed.

Each rank simulates its own share of the envs of every robot (the mix split across ranks) on its own
device (``cuda:<LOCAL_RANK>``, or the CPU with the gloo backend for tests); rsl-rl averages the
gradients; only rank 0 writes TensorBoard events and checkpoints. Decisions every rank must take
together (stopping at a time limit) are broadcast from rank 0.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class DistributedContext:
    world_size: int
    rank: int
    local_rank: int

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def context_from_env() -> DistributedContext:
    """The ranks torchrun describes in WORLD_SIZE, RANK and LOCAL_RANK (one process: all zero)."""
    return DistributedContext(
        world_size=int(os.getenv("WORLD_SIZE", "1")),
        rank=int(os.getenv("RANK", "0")),
        local_rank=int(os.getenv("LOCAL_RANK", "0")),
    )


def split_robots(robots: dict[str, int], ctx: DistributedContext) -> dict[str, int]:
    """This rank's envs of each robot: every rank gets ``count // world_size``, the first ranks one more."""
    if not ctx.enabled:
        return dict(robots)
    share = {}
    for name, count in robots.items():
        if count < ctx.world_size:
            raise ValueError(
                f"robot mix: {name!r} has {count} envs, fewer than the {ctx.world_size} ranks that must each run it"
            )
        base, extra = divmod(count, ctx.world_size)
        share[name] = base + (1 if ctx.rank < extra else 0)
    return share


def rank_config(cfg, ctx: DistributedContext):
    """The training config of this rank: its share of the envs, its device, its own reset seed."""
    if not ctx.enabled:
        return cfg
    device = f"cuda:{ctx.local_rank}" if cfg.env.device.startswith("cuda") else "cpu"
    env = dataclasses.replace(
        cfg.env, robots=split_robots(cfg.env.robots, ctx), device=device, seed=cfg.env.seed + ctx.rank
    )
    return dataclasses.replace(cfg, env=env)


def init_process_group(ctx: DistributedContext, device: str) -> None:
    """NCCL between GPUs; gloo on the CPU (tests). Keep NVLink multicast off (NCCL_NVLS_ENABLE=0)."""
    if torch.distributed.is_initialized():
        return
    os.environ.setdefault("NCCL_NVLS_ENABLE", "0")
    backend = "nccl" if device.startswith("cuda") else "gloo"
    torch.distributed.init_process_group(backend=backend, rank=ctx.rank, world_size=ctx.world_size)
    if device.startswith("cuda"):
        torch.cuda.set_device(ctx.local_rank)


def finish(ctx: DistributedContext) -> None:
    """Leave the process group together once training ended on every rank.

    Without it, a rank that exits while another still tears down gloo aborts at interpreter shutdown
    ("terminate called without an active exception"), failing a run that trained correctly.
    """
    if not ctx.enabled or not torch.distributed.is_initialized():
        return
    torch.distributed.barrier()
    torch.distributed.destroy_process_group()


def broadcast_flag(flag: bool, device: str) -> bool:
    """Rank 0's ``flag`` on every rank."""
    value = torch.tensor([1 if flag else 0], dtype=torch.int32, device=device)
    torch.distributed.broadcast(value, src=0)
    return bool(value.item())


def parameters_in_sync(modules: list[torch.nn.Module], device: str) -> bool:
    """Whether every rank holds bit-identical parameters (a float64 checksum of each module's, gathered)."""
    flat = torch.cat([p.detach().reshape(-1).double() for m in modules for p in m.parameters()])
    checksum = torch.stack(
        [flat.sum(), (flat * flat).sum(), (flat * torch.arange(len(flat), device=flat.device)).sum()]
    )
    gathered = [torch.zeros_like(checksum) for _ in range(torch.distributed.get_world_size())]
    torch.distributed.all_gather(gathered, checksum.to(device))
    return all(torch.equal(g, gathered[0]) for g in gathered)
