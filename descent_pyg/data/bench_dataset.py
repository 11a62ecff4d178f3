"""Benchmark of the training input pipeline: scene heterographs per second through PyG's DataLoader.

``python -m descent_pyg.data.bench_dataset --data-root ROOT --airport KMDW --workers 0 1 2`` builds the
train split with the configured sampler (PRS by default), then times ``--batches`` batches of
``--batch-size`` scenes per worker count after ``--warmup`` batches, and prints one JSON object per
worker count with the median samples per second (and the per-item ``ds[i]`` cost without collation).
``--stages`` adds the median cost of each stage of :func:`~descent_pyg.data.dataset.build_item` and of
collation per sample.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np
import torch
from torch_geometric.data import Batch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config, load_config
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.data.heterograph import build_scene_graph
from descent_pyg.data.scene_arrays import agent_tensors
from descent_pyg.sampling.association import current_segments


def item_seconds(ds: AmeliaSceneDataset, n: int = 200) -> float:
    """Median seconds of one ``ds[i]`` over ``n`` items spread across the dataset (5 rounds)."""
    step = max(1, len(ds) // n)
    idx = [(i * step) % len(ds) for i in range(n)]
    rounds = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in idx:
            ds[i]
        rounds.append((time.perf_counter() - t0) / n)
    return statistics.median(rounds)


def stage_us(ds: AmeliaSceneDataset, n: int = 256, batch_size: int = 128) -> Dict[str, float]:
    """Median micro-seconds per sample of each stage of ``build_item`` (``n`` random items) and of collation.

    Returns:
        ``{scene, agent_tensors, current_segments, sample, build_scene_graph, collate}``; ``collate`` is
        ``Batch.from_data_list`` over ``batch_size`` items divided by ``batch_size``.
    """
    idx = np.random.default_rng(0).choice(len(ds), min(n, len(ds)), replace=False)
    times: Dict[str, List[float]] = {k: [] for k in ("scene", "agent_tensors", "current_segments", "sample",
                                                   "build_scene_graph")}
    items = []
    for i in idx:
        part, j = ds.locate(int(i))
        sid, focal, cfg = int(part.scenes[j]), int(part.focal[j]), ds.cfg
        t = [time.perf_counter()]
        scene = part.index.scene(sid)
        t.append(time.perf_counter())
        agents = agent_tensors(scene.seq, scene.mask, scene.agent_types, cfg.scenes)
        pos, yaw = agents["pos"].astype(np.float64), agents["yaw"].astype(np.float64)
        t.append(time.perf_counter())
        cur = current_segments(part.airfield.segments, pos, yaw, cfg.sampler)
        t.append(time.perf_counter())
        seg_ids = part.sampler.sample(pos, yaw, focal, cur=cur)
        t.append(time.perf_counter())
        items.append(build_scene_graph(agents, focal, seg_ids, cur, part.airfield.segments, cfg.scenes))
        t.append(time.perf_counter())
        for key, a, b in zip(times, t[:-1], t[1:]):
            times[key].append(b - a)
    collate = []
    for lo in range(0, len(items) - batch_size + 1, batch_size):
        t0 = time.perf_counter()
        Batch.from_data_list(items[lo : lo + batch_size])
        collate.append((time.perf_counter() - t0) / batch_size)
    out = {k: round(statistics.median(v) * 1e6, 1) for k, v in times.items()}
    out["collate"] = round(statistics.median(collate) * 1e6, 1) if collate else float("nan")
    return out


def loader_rate(ds: AmeliaSceneDataset, workers: int, batch_size: int = 128, batches: int = 8,
                warmup: int = 2) -> Dict[str, float]:
    """Samples per second through ``DataLoader(ds, batch_size, shuffle=True, num_workers=workers)``.

    Returns:
        ``{workers, median_samples_per_s, min_samples_per_s, max_samples_per_s, overall_samples_per_s,
        windows}``: after ``warmup`` batches (which include the workers' start-up), ``batches`` batches are
        timed in windows of ``max(workers, 1)`` consecutive batches (workers deliver in bursts), each
        window's rate being its samples over its wall time; ``overall`` is all timed samples over the
        whole timed span (with workers, the first window can be served from batches prefetched during
        the warm-up, which flatters the per-window rates of short runs).
    """
    loader = DataLoader(ds, batch_size=batch_size, shuffle=True, num_workers=workers,
                        persistent_workers=False, generator=torch.Generator().manual_seed(0))
    rates: List[float] = []
    window = max(workers, 1)
    it = iter(loader)
    for _ in range(warmup):
        next(it)
    start, total = time.perf_counter(), 0
    for _ in range(max(1, batches // window)):
        t0, n = time.perf_counter(), 0
        for batch in itertools.islice(it, window):
            n += batch.num_graphs
        if n:
            rates.append(n / (time.perf_counter() - t0))
            total += n
    span = time.perf_counter() - start
    del it
    if not rates:
        raise ValueError(f"dataset too small for {warmup + 1} batches of {batch_size}")
    return {"workers": workers, "median_samples_per_s": round(statistics.median(rates), 1),
            "min_samples_per_s": round(min(rates), 1), "max_samples_per_s": round(max(rates), 1),
            "overall_samples_per_s": round(total / span, 1), "windows": len(rates)}


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-root", required=True, type=Path)
    parser.add_argument("--airport", default="KMDW")
    parser.add_argument("--sampler", default="prs", choices=("prs", "radius", "topk"))
    parser.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--batches", type=int, default=8)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--config", type=Path, default=None, help="experiment YAML (default: paper settings)")
    parser.add_argument("--stages", action="store_true", help="also print the per-stage cost of one sample")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    overrides = {"data.data_root": str(args.data_root), "data.airports": [args.airport], "sampler.name": args.sampler,
                 "data.scene_stride": 1, "data.max_scenes_per_split": None}
    cfg = load_config(args.config, overrides) if args.config else Config.from_dict(
        {"data": {"data_root": str(args.data_root), "airports": [args.airport]}, "sampler": {"name": args.sampler}})
    ds = AmeliaSceneDataset(cfg, "train")
    print(json.dumps({"airport": args.airport, "sampler": args.sampler, "scenes": len(ds),
                      "item_ms": round(item_seconds(ds) * 1000, 3)}), flush=True)
    if args.stages:
        print(json.dumps({"airport": args.airport, "stage_us_per_sample": stage_us(ds, batch_size=args.batch_size)}),
              flush=True)
    for w in args.workers:
        row = loader_rate(ds, w, args.batch_size, args.batches, args.warmup)
        print(json.dumps({"airport": args.airport, "sampler": args.sampler, "batch_size": args.batch_size, **row}),
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
