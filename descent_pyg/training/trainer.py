"""The training loop: AdamW, ReduceLROnPlateau or a budgeted cosine schedule, gradient clipping, a
non-finite-loss guard, atomic best/last checkpoints, resume, a JSONL log and optional
DistributedDataParallel.

Determinism: every epoch re-seeds torch with ``(seed, epoch)`` and shuffles with a generator seeded the
same way, so a run resumed from the last epoch checkpoint replays exactly what an uninterrupted run does.

Under DDP every decision that changes which collective calls follow (skip a non-finite step, leave the
epoch or the run at the ``max_minutes`` deadline or the lr floor, raise after too many non-finite steps)
is taken by all ranks together, so that one rank's clock or one rank's batch cannot make them part ways.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import Dataset
from torch_geometric.loader import DataLoader
from torch.utils.data.distributed import DistributedSampler

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.losses import RasterSet
from descent_pyg.metrics import min_fde
from descent_pyg.training.checkpoints import load_checkpoint, save_checkpoint
from descent_pyg.training.distributed import DistContext, all_reduce_mean, any_rank, max_over_ranks, same_on_all_ranks
from descent_pyg.training.lr_schedule import budget_fraction, cosine_lr
from descent_pyg.training.step import focal_targets, forward_losses, loss_scalars

log = logging.getLogger(__name__)

# Loss terms averaged per epoch (``total`` is logged as ``loss``).
_LOSS_KEYS = ("total", "nll", "cls", "reg", "sdf", "goal", "min_ade")
# Validation also averages the output modes' minFDE at the last valid step (m), a possible ``train.monitor``.
_VAL_KEYS = _LOSS_KEYS + ("min_fde",)


class TrainingDiverged(RuntimeError):
    """Raised when more than ``train.max_nonfinite_steps`` steps produced a NaN/inf loss."""


@dataclass
class TrainState:
    """Counters that survive a resume."""

    epoch: int = 0
    best_val: float = math.inf
    nonfinite_steps: int = 0
    history: List[Dict[str, float]] = field(default_factory=list)


def epoch_seed(seed: int, epoch: int) -> int:
    return int(seed) * 100_003 + int(epoch)


def make_loader(ds: Dataset, cfg: Config, ctx: DistContext, shuffle: bool, epoch: int) -> DataLoader:
    """PyG loader; distributed sampler under DDP; the shuffle order is a function of (seed, epoch)."""
    gen = torch.Generator().manual_seed(epoch_seed(cfg.train.seed, epoch))
    sampler = None
    if ctx.enabled:
        sampler = DistributedSampler(ds, num_replicas=ctx.world_size, rank=ctx.rank, shuffle=shuffle, seed=cfg.train.seed)
        sampler.set_epoch(epoch)
    return DataLoader(ds, batch_size=cfg.train.batch_size, shuffle=shuffle and sampler is None, sampler=sampler,
                      generator=gen, num_workers=cfg.train.num_workers, drop_last=False)


class Trainer:
    """Fits a model on a training set, validating once per epoch.

    Args:
        cfg: resolved configuration (stored in every checkpoint).
        model: the network (wrapped in DDP here when ``ctx.enabled``).
        rasters: distance rasters per airport for the map-compliance term (``None`` disables it).
        airports: airport order of ``rasters``.
        out_dir: where ``last.pt``, ``best.pt`` and ``log.jsonl`` go.
        ctx: distributed context.
        clock: seconds on a monotonic scale, read for the ``max_minutes`` deadline and the epoch timings
            (a test passes one that runs faster on one rank).
    """

    def __init__(self, cfg: Config, model: nn.Module, rasters: Optional[RasterSet], airports: Sequence[str],
                 out_dir: Path, ctx: DistContext, clock: Callable[[], float] = time.monotonic) -> None:
        self.cfg, self.ctx, self.out_dir, self.clock = cfg, ctx, Path(out_dir), clock
        self.model = model.to(ctx.device)
        self.net = DistributedDataParallel(self.model) if ctx.enabled else self.model
        self.rasters, self.airports = rasters, list(airports)
        t = cfg.train
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=t.lr, weight_decay=t.weight_decay)
        self.sched = torch.optim.lr_scheduler.ReduceLROnPlateau(self.opt, mode="min", factor=t.lr_factor, patience=t.lr_patience)
        self.state = TrainState()
        self._fit_start: Optional[float] = None  # clock at the start of fit (the cosine schedule's time share)

    def release_ddp(self) -> None:
        """Drop the DDP wrapper while the process group is still alive. Freed later, during or after
        ``destroy_process_group``, its reducer can hold the last reference to the gloo group, whose destructor then
        waits for gloo's threads with the GIL held while one of them waits for the GIL (a hang at exit)."""
        self.net = self.model

    # ----------------------------------------------------------------------------------------- I/O
    def checkpoint_state(self, metrics: Dict[str, float]) -> dict:
        return {"model": self.model.state_dict(), "optimizer": self.opt.state_dict(), "scheduler": self.sched.state_dict(),
                "epoch": self.state.epoch, "best_val": self.state.best_val, "nonfinite_steps": self.state.nonfinite_steps,
                "history": self.state.history, "config": self.cfg.to_dict(), "metrics": metrics,
                "airports": self.airports, "model_args": getattr(self.model, "init_args", {})}

    def resume(self, path: Path) -> None:
        ckpt = load_checkpoint(path)
        try:
            self.model.load_state_dict(ckpt["model"])
            self.opt.load_state_dict(ckpt["optimizer"])
            self.sched.load_state_dict(ckpt["scheduler"])
            self.state = TrainState(epoch=int(ckpt["epoch"]), best_val=float(ckpt["best_val"]),
                                    nonfinite_steps=int(ckpt["nonfinite_steps"]), history=list(ckpt["history"]))
        except (KeyError, RuntimeError, ValueError, TypeError) as exc:
            raise DescentInputError(f"checkpoint does not match this model/config ({exc})", file=path) from None
        log.info("resumed from %s at epoch %d", path, self.state.epoch)

    def _log(self, record: Dict[str, float]) -> None:
        if self.ctx.is_main:
            with open(self.out_dir / "log.jsonl", "a") as fh:
                fh.write(json.dumps(record, sort_keys=True) + "\n")

    # ------------------------------------------------------------------------------------ epochs
    def _run_epoch(self, ds: Dataset, train: bool, epoch: int, deadline: Optional[float]) -> Dict[str, float]:
        self.net.train(train)
        loader = make_loader(ds, self.cfg, self.ctx, shuffle=train, epoch=epoch)
        sums: Dict[str, float] = {}
        count = 0
        bar = _progress(loader, f"epoch {epoch} {'train' if train else 'val'}", self.ctx.is_main)
        keys = _LOSS_KEYS if train else _VAL_KEYS
        for step, batch in enumerate(bar):
            if train and self.cfg.train.lr_schedule == "cosine":
                self._set_cosine_lr(epoch, step, len(loader))
            batch = batch.to(self.ctx.device)
            with torch.set_grad_enabled(train):
                out, losses = forward_losses(self.net, batch, self.cfg.loss, self.rasters, self.airports)
            skipped, stop = self._train_step(losses["total"], deadline) if train else (False, False)
            if not skipped:
                n = float(losses["num_valid"])
                for key, val in loss_scalars(losses).items():
                    sums[key] = sums.get(key, 0.0) + val * n
                if not train:  # NaN for samples without a valid step, the ones num_valid leaves out
                    sums["min_fde"] = sums.get("min_fde", 0.0) + float(min_fde(out["loc"].detach(), *focal_targets(batch)).nansum())
                count += n
            if stop:
                break
        stats = torch.tensor([sums.get(k, 0.0) for k in keys] + [count], dtype=torch.float64)
        stats = all_reduce_mean(stats, self.ctx)
        n = max(float(stats[-1]), 1.0)
        return {("loss" if k == "total" else k): float(v) / n for k, v in zip(keys, stats[:-1])}

    def _set_cosine_lr(self, epoch: int, step: int, steps_per_epoch: int) -> None:
        """Set the lr of this step from the share of the budget spent (the largest over ranks, so all agree)."""
        t = self.cfg.train
        elapsed = self.clock() - self._fit_start if self._fit_start is not None else 0.0
        budget = 60.0 * t.max_minutes if t.max_minutes else None
        frac = max_over_ranks(budget_fraction(epoch, step, steps_per_epoch, t.max_epochs, elapsed, budget), self.ctx)
        for group in self.opt.param_groups:
            group["lr"] = cosine_lr(t.lr, t.min_lr, frac, t.lr_decay_from)

    def _train_step(self, total: torch.Tensor, deadline: Optional[float]) -> Tuple[bool, bool]:
        """One optimiser step on ``total``, or a skipped (and counted) one; returns ``(skipped, stop)``.

        The step is skipped on every rank when the loss of any rank is not finite, and ``stop`` (leave the
        epoch after this step) is true on every rank once any rank's clock passes ``deadline``: one vote
        decides both, so all ranks run the same backward passes and leave at the same step.
        """
        skip, stop = any_rank([not bool(torch.isfinite(total)), self._past(deadline)], self.ctx)
        self.opt.zero_grad(set_to_none=True)
        if skip:
            self._count_nonfinite(total)
            return True, stop
        total.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.train.grad_clip)
        self.opt.step()
        return False, stop

    def _count_nonfinite(self, total: torch.Tensor) -> None:
        """Count a skipped step; raise past ``train.max_nonfinite_steps`` (on every rank: the counts agree)."""
        self.state.nonfinite_steps += 1
        log.warning("non-finite loss on some rank (here %s); step skipped (%d so far)", float(total.detach()),
                    self.state.nonfinite_steps)
        if self.state.nonfinite_steps > self.cfg.train.max_nonfinite_steps:
            raise TrainingDiverged(
                f"{self.state.nonfinite_steps} steps had a non-finite loss (limit train.max_nonfinite_steps="
                f"{self.cfg.train.max_nonfinite_steps}); lower train.lr or check the data")

    def fit(self, train_ds: Dataset, val_ds: Dataset) -> Dict[str, float]:
        """Train until the lr falls to ``min_lr``, ``max_epochs`` or ``max_minutes``; returns the last record."""
        t = self.cfg.train
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._fit_start = self.clock()
        deadline = self._fit_start + 60.0 * t.max_minutes if t.max_minutes else None
        record: Dict[str, float] = dict(self.state.history[-1]) if self.state.history else {}
        self._check_ranks_agree()
        if self._at_lr_floor():  # a resumed run that had already converged stays where it stopped
            return record
        while self.state.epoch < t.max_epochs:
            epoch = self.state.epoch
            torch.manual_seed(epoch_seed(t.seed, epoch))
            t0 = self.clock()
            if hasattr(train_ds, "set_epoch"):  # data.focal_redraw: this epoch's focal agents
                train_ds.set_epoch(epoch)
            tr = self._run_epoch(train_ds, True, epoch, deadline)
            train_seconds = self.clock() - t0
            with torch.no_grad():
                va = self._run_epoch(val_ds, False, epoch, None)
            if t.lr_schedule == "plateau":
                self.sched.step(va[t.monitor])
            lr = self.opt.param_groups[0]["lr"]
            self.state.epoch = epoch + 1
            record = {"epoch": epoch + 1, "lr": lr, "seconds": self.clock() - t0, "train_seconds": train_seconds,
                      "train_samples": len(train_ds), "nonfinite_steps": self.state.nonfinite_steps,
                      **{f"train/{k}": v for k, v in tr.items()}, **{f"val/{k}": v for k, v in va.items()}}
            self.state.history.append(record)
            improved = va[t.monitor] < self.state.best_val
            if improved:
                self.state.best_val = va[t.monitor]
            if self.ctx.is_main:
                state = self.checkpoint_state(record)
                if improved:
                    save_checkpoint(self.out_dir / "best.pt", state)
                save_checkpoint(self.out_dir / "last.pt", state)
            self._log(record)
            log.info("epoch %d: train %.3f val %.3f (minADE %.1f m, minFDE %.1f m) lr %.1e", epoch + 1, tr["loss"], va["loss"],
                     va["min_ade"], va["min_fde"], lr)
            if any(any_rank([self._at_lr_floor(), self._past(deadline)], self.ctx)):
                break
        return record

    def _at_lr_floor(self) -> bool:
        return self.opt.param_groups[0]["lr"] <= self.cfg.train.min_lr * (1 + 1e-6)

    def _past(self, deadline: Optional[float]) -> bool:
        """Whether this rank's clock is past ``deadline`` (never when there is none)."""
        return deadline is not None and self.clock() > deadline

    def _check_ranks_agree(self) -> None:
        """Under DDP, every rank must start ``fit`` from the same state (e.g. all resumed from one ``last.pt``).

        Raises:
            RuntimeError: on every rank, when their epoch, non-finite count or lr differ; otherwise the
                ranks would train for different numbers of epochs and wait on each other for ever.
        """
        mine = [self.state.epoch, self.state.nonfinite_steps, self.opt.param_groups[0]["lr"]]
        if not same_on_all_ranks(mine, self.ctx):
            raise RuntimeError(f"DDP ranks start from different training states (rank {self.ctx.rank}: epoch, "
                               f"non-finite steps, lr = {mine}); resume every rank from the same last.pt")


def _progress(iterable, desc: str, enabled: bool):
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm comes with torch-geometric; plain iteration otherwise
        return iterable
    return tqdm(iterable, desc=desc, disable=not enabled, mininterval=5.0, leave=False)
