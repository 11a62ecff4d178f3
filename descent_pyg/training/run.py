"""Build everything a training run needs from a :class:`~descent_pyg.core.config.Config` and run it."""

from __future__ import annotations

import gc
import logging
import random
from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence

import numpy as np
import torch

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.data.scene_cache import CachedScenes
from descent_pyg.losses import RasterSet
from descent_pyg.maps.airfield import Airfield
from descent_pyg.model.descent import Descent
from descent_pyg.training.calibration import calibrate_checkpoint
from descent_pyg.training.distributed import distributed_run
from descent_pyg.training.trainer import Trainer

log = logging.getLogger(__name__)

BASE_HIST_FEATURES = 6  # x, y, z, speed, cos dyaw, sin dyaw (see data.scene_arrays.agent_tensors)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % (2**32))
    torch.manual_seed(seed)


def build_model(cfg: Config) -> Descent:
    """The network described by ``cfg`` (input sizes from the scene schema, not magic numbers)."""
    hist_dim = BASE_HIST_FEATURES + int(cfg.scenes.encode_interp)
    return Descent(cfg.model, hist_dim=hist_dim, fut_len=cfg.scenes.fut_len, num_points=cfg.maps.points_per_segment,
                   hist_len=cfg.scenes.hist_len, routes=cfg.routes)


def raster_set(airfields: Mapping[str, Airfield], airports: Sequence[str]) -> RasterSet:
    """Distance rasters in ``airports`` order for the map-compliance loss."""
    rasters = []
    for icao in airports:
        sdf = airfields[icao].sdf
        rasters.append((torch.from_numpy(np.asarray(sdf.grid, dtype=np.float32)),
                        torch.from_numpy(np.asarray(sdf.origin, dtype=np.float32)), float(sdf.resolution)))
    return RasterSet(rasters)


def cached(ds: AmeliaSceneDataset, cfg: Config):
    """``ds`` behind a :class:`~descent_pyg.data.scene_cache.CachedScenes` of ``train.cache_scenes`` scenes, or
    ``ds`` itself when that is 0 or the loader uses worker processes."""
    n = cfg.train.cache_scenes
    if n < 0:
        raise DescentInputError(f"must be >= 0, got {n}", field="train.cache_scenes")
    if n == 0:
        return ds
    if cfg.train.num_workers > 0:
        log.warning("train.cache_scenes is ignored with train.num_workers > 0 (each worker would drop its cache)")
        return ds
    return CachedScenes(ds, n)


def run_training(cfg: Config, out_dir: Optional[Path] = None, resume: bool = False) -> Dict[str, float]:
    """Train ``cfg`` (single process, or DDP under ``torchrun``); returns the last epoch record."""
    with distributed_run() as ctx:
        seed_everything(cfg.train.seed)
        out = Path(out_dir or cfg.train.out_dir)
        train_ds = AmeliaSceneDataset(cfg, "train")
        val_ds = AmeliaSceneDataset(cfg, "val")
        if len(train_ds) == 0 or len(val_ds) == 0:
            raise ValueError(f"empty split (train {len(train_ds)}, val {len(val_ds)} scenes): simulate more days or "
                             "use data.split_type: random")
        train_ds, val_ds = cached(train_ds, cfg), cached(val_ds, cfg)
        model = build_model(cfg)
        log.info("model: %d parameters; train %d / val %d scenes", model.num_parameters(), len(train_ds), len(val_ds))
        airfields = train_ds.airfields()
        rasters = raster_set(airfields, train_ds.airports) if cfg.loss.sdf_weight else None
        trainer = Trainer(cfg, model, rasters, train_ds.airports, out, ctx)
        try:
            if resume and (out / "last.pt").is_file():
                trainer.resume(out / "last.pt")
            record = trainer.fit(train_ds, val_ds)
        finally:
            trainer.release_ddp()  # before the process group goes (distributed_run's exit)
            del trainer
            gc.collect()
        if model.calibration is not None and ctx.is_main and (out / "best.pt").is_file():
            calibrate_checkpoint(out / "best.pt", model, val_ds, cfg.train.batch_size)
        return record
