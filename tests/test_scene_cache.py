"""In-memory scene cache (data/scene_cache.py) on a real simulated root: same graphs, bounded, unchanged by
training on batches of them."""

from __future__ import annotations

import pytest
import torch
from torch_geometric.loader import DataLoader

from conftest import tiny_config_dict
from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.data.scene_cache import CachedScenes
from descent_pyg.training.run import build_model, cached
from descent_pyg.training.step import forward_losses


def _tensors(scene):
    return {(store._key, k): v.clone() for store in scene.stores for k, v in store.items() if torch.is_tensor(v)}


def test_cache_returns_the_built_graphs_bounded_and_untouched_by_training(sim_root_4days, tmp_path):
    cfg = Config.from_dict(tiny_config_dict(sim_root_4days, tmp_path))
    ds = AmeliaSceneDataset(cfg, "train")
    cache = CachedScenes(ds, capacity=5)
    assert len(cache) == len(ds) and cache.airports == ds.airports
    first = [cache[i] for i in range(8)]
    assert cache.cached == 5 and cache[3] is first[3] and cache[6] is not first[6]  # past capacity: rebuilt
    before = [_tensors(s) for s in first[:5]]
    fresh = [_tensors(ds[i]) for i in range(5)]
    for a, b in zip(before, fresh):
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    model = build_model(cfg)
    for _, batch in zip(range(2), DataLoader(cache, batch_size=4)):  # batches of cached graphs, trained on
        _, losses = forward_losses(model, batch, cfg.loss, None, ds.airports)
        losses["total"].backward()
    for i, a in enumerate(before):
        now = _tensors(cache[i])
        assert all(torch.equal(a[k], now[k]) for k in a)


def test_cache_setting_is_checked_and_off_with_workers(sim_root_4days, tmp_path):
    cfg = Config.from_dict(tiny_config_dict(sim_root_4days, tmp_path))
    ds = AmeliaSceneDataset(cfg, "val")
    assert cached(ds, cfg) is ds
    cfg.train.cache_scenes = 100
    assert isinstance(cached(ds, cfg), CachedScenes)
    cfg.train.num_workers = 1
    assert cached(ds, cfg) is ds
    cfg.train.cache_scenes = -1
    with pytest.raises(DescentInputError, match="train.cache_scenes"):
        cached(ds, cfg)
