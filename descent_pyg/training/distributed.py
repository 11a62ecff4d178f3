"""DistributedDataParallel helpers (``torchrun``: gloo on CPU, nccl on GPU)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import List, Sequence

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class DistContext:
    """Where this process stands in a (possibly single-process) run."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def init_distributed(prefer_cuda: bool = True) -> DistContext:
    """Initialise the process group when launched by ``torchrun`` (``WORLD_SIZE`` > 1)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    use_cuda = prefer_cuda and torch.cuda.is_available()
    if world <= 1:
        return DistContext(device=torch.device("cuda" if use_cuda else "cpu"))
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    dist.init_process_group(backend="nccl" if use_cuda else "gloo")
    device = torch.device(f"cuda:{local}") if use_cuda else torch.device("cpu")
    if use_cuda:
        torch.cuda.set_device(device)
    return DistContext(rank=rank, world_size=world, local_rank=local, device=device)


def all_reduce_mean(values: torch.Tensor, ctx: DistContext) -> torch.Tensor:
    """Mean of a tensor over ranks (identity when not distributed)."""
    if not ctx.enabled:
        return values
    out = values.clone()
    dist.all_reduce(out, op=dist.ReduceOp.SUM)
    return out / ctx.world_size


def any_rank(flags: Sequence[bool], ctx: DistContext) -> List[bool]:
    """Each flag OR-ed over the ranks, in one ``all_reduce`` (MAX) of a small tensor.

    A decision that any one rank triggers (leave the epoch at the deadline, skip a non-finite step) is
    then taken by every rank at the same step, so their collective calls keep pairing up. In a single
    process the flags come back unchanged and nothing is communicated.
    """
    if not ctx.enabled:
        return [bool(f) for f in flags]
    votes = torch.tensor([int(bool(f)) for f in flags], dtype=torch.int32, device=ctx.device)
    dist.all_reduce(votes, op=dist.ReduceOp.MAX)
    return [bool(v) for v in votes.tolist()]


def max_over_ranks(value: float, ctx: DistContext) -> float:
    """The largest ``value`` over the ranks (one ``all_reduce`` MAX; the value itself in a single process)."""
    if not ctx.enabled:
        return float(value)
    out = torch.tensor([float(value)], dtype=torch.float64, device=ctx.device)
    dist.all_reduce(out, op=dist.ReduceOp.MAX)
    return float(out.item())


def same_on_all_ranks(values: Sequence[float], ctx: DistContext) -> bool:
    """Whether every rank holds the same ``values`` (one ``all_reduce`` MAX of ``[v, -v]``; True alone)."""
    if not ctx.enabled:
        return True
    mine = torch.tensor([float(v) for v in values], dtype=torch.float64, device=ctx.device)
    both = torch.cat([mine, -mine])  # max over ranks of v, and of -v (= -min)
    dist.all_reduce(both, op=dist.ReduceOp.MAX)
    return bool(torch.equal(both[: len(mine)], -both[len(mine):]))


def cleanup_distributed(ctx: DistContext) -> None:
    """Barrier + destroy (avoids the exit hangs measured on CPU/gloo, docs/environment.md)."""
    if ctx.enabled and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()
