"""DistributedDataParallel helpers (``torchrun``: gloo on CPU, nccl on GPU).

A run enters :func:`distributed_run`: when every rank gets through, they meet at a barrier and leave the process
group together; when one raises, it leaves at once (no barrier the others would never reach), its error is
recorded for ``torchrun``'s summary and re-raised, the process exits non-zero, and ``torchrun`` stops the others.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import timedelta
from typing import Iterator, List, Optional, Sequence

import torch
import torch.distributed as dist
from torch.distributed.elastic.multiprocessing.errors import ErrorHandler

log = logging.getLogger(__name__)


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


def init_distributed(prefer_cuda: bool = True, init_method: Optional[str] = None,
                     timeout_s: Optional[float] = None) -> DistContext:
    """Initialise the process group when launched by ``torchrun`` (``WORLD_SIZE`` > 1).

    Args:
        prefer_cuda: nccl on the local GPU when there is one, else gloo on the CPU.
        init_method: rendezvous URL (default ``env://``: ``MASTER_ADDR``/``MASTER_PORT``, as ``torchrun`` sets).
        timeout_s: how long a collective waits for the other ranks before it raises (default: torch's 30 min).
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    use_cuda = prefer_cuda and torch.cuda.is_available()
    if world <= 1:
        return DistContext(device=torch.device("cuda" if use_cuda else "cpu"))
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    extra = {"timeout": timedelta(seconds=timeout_s)} if timeout_s else {}
    dist.init_process_group(backend="nccl" if use_cuda else "gloo", init_method=init_method, rank=rank,
                            world_size=world, **extra)
    device = torch.device(f"cuda:{local}") if use_cuda else torch.device("cpu")
    if use_cuda:
        torch.cuda.set_device(device)
    ctx = DistContext(rank=rank, world_size=world, local_rank=local, device=device)
    members = torch.ones(1, device=device)
    dist.all_reduce(members, op=dist.ReduceOp.SUM)  # every rank counts itself: the size of the world they formed
    log.info("DDP rank %d of %d (%s): all_reduce counts %d ranks", rank, world, dist.get_backend(), int(members.item()))
    return ctx


@contextmanager
def distributed_run(prefer_cuda: bool = True, init_method: Optional[str] = None,
                    timeout_s: Optional[float] = None) -> Iterator[DistContext]:
    """The :class:`DistContext` of a run (see :func:`init_distributed`), left cleanly or at once on an error.

    On success the ranks meet at a barrier and destroy the group (:func:`cleanup_distributed`). On an exception
    this rank skips the barrier, which the other ranks, waiting in a training collective, would never enter:
    the error is logged, written to ``torchrun``'s error file (its summary shows it as the root cause) and
    re-raised, so the process exits and ``torchrun`` ends the other ranks.
    """
    ctx = init_distributed(prefer_cuda, init_method, timeout_s)
    try:
        yield ctx
    except BaseException as exc:
        if ctx.enabled:
            log.error("DDP rank %d of %d failed (%s: %s); leaving without waiting for the other ranks", ctx.rank,
                      ctx.world_size, type(exc).__name__, exc)
            if isinstance(exc, Exception):
                ErrorHandler().record_exception(exc)
        raise
    cleanup_distributed(ctx)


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
    """Barrier + destroy, once every rank got through (avoids exit hangs on CPU/gloo)."""
    if ctx.enabled and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()
