"""``descent bench latency|train``: forward latency of DESCENT for batches of focal agents with PRS context.

Scenes come from a short simulated hour (or a given data root); the model has the paper's architecture
(random weights: latency does not depend on them). The same batches also go through the dense
full-attention scene encoder as the reference ratio.
"""

from __future__ import annotations

import copy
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
from descent_pyg.losses import compute_losses
from descent_pyg.training.run import build_model
from descent_pyg.training.step import focal_targets


def _median_ms(fn, repeats: int, warmup: int) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1000.0)
    return statistics.median(times)


def _scenes(cfg: Config, data_root: Optional[Path], airport: str, n: int, tmp: tempfile.TemporaryDirectory) -> tuple:
    """``n`` scene graphs (from ``data_root`` or one simulated hour) and the build cost per scene (ms)."""
    if data_root is None:
        data_root = Path(tmp.name)
        simulate([airport], hours=1, days=1, start_date="2023-06-01", seed=0, out_root=data_root)
    cfg.data.data_root, cfg.data.airports, cfg.data.split_type = str(data_root), [airport], "random"
    cfg.data.scene_stride, cfg.data.max_scenes_per_split = 7, None
    ds = AmeliaSceneDataset(cfg, "test")  # one simulated file: the random split puts it in test
    if len(ds) == 0:
        raise ValueError(f"no scenes for {airport} under {data_root}")
    t = time.perf_counter()
    items = [ds[i % len(ds)] for i in range(n)]
    return items, (time.perf_counter() - t) * 1000.0 / n


def bench_train(batch_size: int = 128, steps: int = 3, data_root: Optional[Path] = None, airport: str = "KMDW",
                cfg: Optional[Config] = None) -> Dict:
    """Training samples per second (forward + loss + backward + AdamW step) on real scene batches."""
    cfg = copy.deepcopy(cfg) if cfg is not None else Config()  # the caller's config is left as it was
    tmp = tempfile.TemporaryDirectory()
    items, build_ms = _scenes(cfg, data_root, airport, batch_size, tmp)
    batch = Batch.from_data_list(items)
    model = build_model(cfg).train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.train.lr)

    def step() -> None:
        opt.zero_grad()
        target, mask = focal_targets(batch)
        compute_losses(model(batch), target, mask, cfg.loss)["total"].backward()
        opt.step()

    ms = _median_ms(step, steps, warmup=1)
    tmp.cleanup()
    return {"threads": torch.get_num_threads(), "parameters": model.num_parameters(), "batch_size": batch_size,
            "step_ms": ms, "samples_per_s": batch_size * 1000.0 / ms, "sample_build_ms": build_ms,
            "segments_per_scene": int(batch[K.SEGMENT].num_nodes) / batch_size}


def bench_latency(agents: Sequence[int] = (32, 64, 128), data_root: Optional[Path] = None, airport: str = "KMDW",
                  repeats: int = 20, warmup: int = 3, device: str = "cpu", cfg: Optional[Config] = None) -> Dict:
    """Median forward latency (ms) per batch size, for the sparse (TransformerConv) and dense encoders."""
    cfg = copy.deepcopy(cfg) if cfg is not None else Config()  # the caller's config is left as it was
    tmp = tempfile.TemporaryDirectory()
    items, build_ms = _scenes(cfg, data_root, airport, max(agents), tmp)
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
    tmp.cleanup()
    return {"device": str(dev) if dev.type == "cpu" else torch.cuda.get_device_name(dev), "threads": torch.get_num_threads(),
            "parameters": models["transformer_conv"].num_parameters(), "sample_build_ms": build_ms, "sampler": cfg.sampler.name,
            "repeats": repeats, "rows": rows}
