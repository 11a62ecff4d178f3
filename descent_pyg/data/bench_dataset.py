"""Benchmark of the training input pipeline: scene heterographs per second through PyG's DataLoader.

``python -m descent_pyg.data.bench_dataset --data-root ROOT --airport KMDW --workers 0 1 2`` builds the
train split with the configured sampler (PRS by default), then times ``--batches`` batches of
``--batch-size`` scenes per worker count after ``--warmup`` batches, and prints one JSON object per
worker count with the median samples per second (and the per-item ``ds[i]`` cost without collation).
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config, load_config
from descent_pyg.data.dataset import AmeliaSceneDataset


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


def loader_rate(ds: AmeliaSceneDataset, workers: int, batch_size: int = 128, batches: int = 8,
                warmup: int = 2) -> Dict[str, float]:
    """Samples per second through ``DataLoader(ds, batch_size, shuffle=True, num_workers=workers)``.

    Returns:
        ``{workers, median_samples_per_s, min_samples_per_s, max_samples_per_s, windows}``: after
        ``warmup`` batches (which include the workers' start-up), ``batches`` batches are timed in windows
        of ``max(workers, 1)`` consecutive batches (workers deliver in bursts), each window's rate being its
        samples over its wall time.
    """
    loader = DataLoader(ds, batch_size=batch_size, shuffle=True, num_workers=workers,
                        persistent_workers=False, generator=torch.Generator().manual_seed(0))
    rates: List[float] = []
    window = max(workers, 1)
    it = iter(loader)
    for _ in range(warmup):
        next(it)
    for _ in range(max(1, batches // window)):
        t0, n = time.perf_counter(), 0
        for batch in itertools.islice(it, window):
            n += batch.num_graphs
        if n:
            rates.append(n / (time.perf_counter() - t0))
    del it
    if not rates:
        raise ValueError(f"dataset too small for {warmup + 1} batches of {batch_size}")
    return {"workers": workers, "median_samples_per_s": round(statistics.median(rates), 1),
            "min_samples_per_s": round(min(rates), 1), "max_samples_per_s": round(max(rates), 1),
            "windows": len(rates)}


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
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    overrides = {"data.data_root": str(args.data_root), "data.airports": [args.airport], "sampler.name": args.sampler,
                 "data.scene_stride": 1, "data.max_scenes_per_split": None}
    cfg = load_config(args.config, overrides) if args.config else Config.from_dict(
        {"data": {"data_root": str(args.data_root), "airports": [args.airport]}, "sampler": {"name": args.sampler}})
    ds = AmeliaSceneDataset(cfg, "train")
    print(json.dumps({"airport": args.airport, "sampler": args.sampler, "scenes": len(ds),
                      "item_ms": round(item_seconds(ds) * 1000, 3)}), flush=True)
    for w in args.workers:
        row = loader_rate(ds, w, args.batch_size, args.batches, args.warmup)
        print(json.dumps({"airport": args.airport, "sampler": args.sampler, "batch_size": args.batch_size, **row}),
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
