"""``descent bench latency``: forward latency of DESCENT for batches of focal agents with PRS context.

Scenes come from a short simulated hour (or a given data root); the model has the paper's architecture
(random weights: latency does not depend on them). The same batches also go through the dense
full-attention scene encoder as the reference ratio.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import torch
from torch_geometric.data import Batch

from descent_pyg.core import keys as K
from descent_pyg.core.config import Config
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.sim.simulate import simulate
from descent_pyg.training.run import build_model


def _median_ms(fn, repeats: int, warmup: int) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1000.0)
    return statistics.median(times)


def bench_latency(agents: Sequence[int] = (32, 64, 128), data_root: Optional[Path] = None, airport: str = "KMDW",
                  repeats: int = 20, warmup: int = 3, device: str = "cpu", cfg: Optional[Config] = None) -> Dict:
    """Median forward latency (ms) per batch size, for the sparse (TransformerConv) and dense encoders."""
    cfg = cfg or Config()
    tmp = None
    if data_root is None:
        tmp = tempfile.TemporaryDirectory()
        data_root = Path(tmp.name)
        simulate([airport], hours=1, days=1, start_date="2023-06-01", seed=0, out_root=data_root)
    cfg.data.data_root, cfg.data.airports, cfg.data.split_type = str(data_root), [airport], "random"
    cfg.data.scene_stride = 7
    ds = AmeliaSceneDataset(cfg, "train")
    n_max = max(agents)
    t = time.perf_counter()
    items = [ds[i % len(ds)] for i in range(n_max)]
    build_ms = (time.perf_counter() - t) * 1000.0 / n_max
    dev = torch.device(device)
    models = {}
    for name in ("transformer_conv", "dense_attention"):
        cfg.model.scene_encoder = name
        models[name] = build_model(cfg).to(dev).eval()
    rows: List[Dict] = []
    for n in agents:
        batch = Batch.from_data_list(items[:n]).to(dev)
        row = {"focal_agents": n, "agents": int(batch[K.AGENT].num_nodes), "segments": int(batch[K.SEGMENT].num_nodes),
               "tokens_per_scene": (int(batch[K.AGENT].num_nodes) + int(batch[K.SEGMENT].num_nodes)) / n}
        for name, model in models.items():
            def run(m=model):
                with torch.no_grad():
                    m(batch)
                if dev.type == "cuda":
                    torch.cuda.synchronize()
            row[f"{name}_ms"] = _median_ms(run, repeats, warmup)
        row["dense_over_sparse"] = row["dense_attention_ms"] / row["transformer_conv_ms"]
        rows.append(row)
    if tmp is not None:
        tmp.cleanup()
    return {"device": str(dev) if dev.type == "cpu" else torch.cuda.get_device_name(dev), "threads": torch.get_num_threads(),
            "parameters": models["transformer_conv"].num_parameters(), "sample_build_ms": build_ms, "sampler": cfg.sampler.name,
            "repeats": repeats, "rows": rows}
