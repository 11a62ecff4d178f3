"""The training loop: AdamW, ReduceLROnPlateau, gradient clipping, a non-finite-loss guard, atomic
best/last checkpoints, resume, a JSONL log and optional DistributedDataParallel.

Determinism: every epoch re-seeds torch with ``(seed, epoch)`` and shuffles with a generator seeded the
same way, so a run resumed from the last epoch checkpoint replays exactly what an uninterrupted run does.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import Dataset
from torch_geometric.loader import DataLoader
from torch.utils.data.distributed import DistributedSampler

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.losses import RasterSet
from descent_pyg.training.checkpoints import load_checkpoint, save_checkpoint
from descent_pyg.training.distributed import DistContext, all_reduce_mean
from descent_pyg.training.step import forward_losses, loss_scalars

log = logging.getLogger(__name__)

# Loss terms averaged per epoch (``total`` is logged as ``loss``).
_LOSS_KEYS = ("total", "nll", "cls", "reg", "sdf", "min_ade")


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
    """

    def __init__(self, cfg: Config, model: nn.Module, rasters: Optional[RasterSet], airports: Sequence[str],
                 out_dir: Path, ctx: DistContext) -> None:
        self.cfg, self.ctx, self.out_dir = cfg, ctx, Path(out_dir)
        self.model = model.to(ctx.device)
        self.net = DistributedDataParallel(self.model) if ctx.enabled else self.model
        self.rasters, self.airports = rasters, list(airports)
        t = cfg.train
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=t.lr, weight_decay=t.weight_decay)
        self.sched = torch.optim.lr_scheduler.ReduceLROnPlateau(self.opt, mode="min", factor=t.lr_factor, patience=t.lr_patience)
        self.state = TrainState()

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
        for batch in bar:
            batch = batch.to(self.ctx.device)
            with torch.set_grad_enabled(train):
                _, losses = forward_losses(self.net, batch, self.cfg.loss, self.rasters, self.airports)
            if train and not self._optimise(losses["total"]):
                continue
            n = float(losses["num_valid"])
            for key, val in loss_scalars(losses).items():
                sums[key] = sums.get(key, 0.0) + val * n
            count += n
            if train and deadline is not None and time.monotonic() > deadline:
                break
        stats = torch.tensor([sums.get(k, 0.0) for k in _LOSS_KEYS] + [count], dtype=torch.float64)
        stats = all_reduce_mean(stats, self.ctx)
        n = max(float(stats[-1]), 1.0)
        return {("loss" if k == "total" else k): float(v) / n for k, v in zip(_LOSS_KEYS, stats[:-1])}

    def _optimise(self, total: torch.Tensor) -> bool:
        """One optimiser step; skips (and counts) non-finite losses."""
        self.opt.zero_grad(set_to_none=True)
        if not torch.isfinite(total):
            self.state.nonfinite_steps += 1
            log.warning("non-finite loss (%s); step skipped (%d so far)", float(total), self.state.nonfinite_steps)
            if self.state.nonfinite_steps > self.cfg.train.max_nonfinite_steps:
                raise TrainingDiverged(
                    f"{self.state.nonfinite_steps} steps had a non-finite loss (limit train.max_nonfinite_steps="
                    f"{self.cfg.train.max_nonfinite_steps}); lower train.lr or check the data")
            return False
        total.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.train.grad_clip)
        self.opt.step()
        return True

    def fit(self, train_ds: Dataset, val_ds: Dataset) -> Dict[str, float]:
        """Train until the lr falls to ``min_lr``, ``max_epochs`` or ``max_minutes``; returns the last record."""
        t = self.cfg.train
        self.out_dir.mkdir(parents=True, exist_ok=True)
        start = time.monotonic()
        deadline = start + 60.0 * t.max_minutes if t.max_minutes else None
        record: Dict[str, float] = dict(self.state.history[-1]) if self.state.history else {}
        if self._at_lr_floor():  # a resumed run that had already converged stays where it stopped
            return record
        while self.state.epoch < t.max_epochs:
            epoch = self.state.epoch
            torch.manual_seed(epoch_seed(t.seed, epoch))
            t0 = time.monotonic()
            tr = self._run_epoch(train_ds, True, epoch, deadline)
            with torch.no_grad():
                va = self._run_epoch(val_ds, False, epoch, None)
            self.sched.step(va["loss"])
            lr = self.opt.param_groups[0]["lr"]
            self.state.epoch = epoch + 1
            record = {"epoch": epoch + 1, "lr": lr, "seconds": time.monotonic() - t0, "nonfinite_steps": self.state.nonfinite_steps,
                      **{f"train/{k}": v for k, v in tr.items()}, **{f"val/{k}": v for k, v in va.items()}}
            self.state.history.append(record)
            improved = va["loss"] < self.state.best_val
            if improved:
                self.state.best_val = va["loss"]
            if self.ctx.is_main:
                state = self.checkpoint_state(record)
                if improved:
                    save_checkpoint(self.out_dir / "best.pt", state)
                save_checkpoint(self.out_dir / "last.pt", state)
            self._log(record)
            log.info("epoch %d: train %.3f val %.3f (minADE %.1f m) lr %.1e", epoch + 1, tr["loss"], va["loss"], va["min_ade"], lr)
            if self._at_lr_floor() or (deadline is not None and time.monotonic() > deadline):
                break
        return record

    def _at_lr_floor(self) -> bool:
        return self.opt.param_groups[0]["lr"] <= self.cfg.train.min_lr * (1 + 1e-6)


def _progress(iterable, desc: str, enabled: bool):
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm comes with torch-geometric; plain iteration otherwise
        return iterable
    return tqdm(iterable, desc=desc, disable=not enabled, mininterval=5.0, leave=False)
