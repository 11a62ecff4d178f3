"""Benchmark the DESCENT network on synthetic scenes: parameters, CPU forward latency, training throughput.

Usage: python tools/bench_model.py [--batch 32] [--agents 10] [--segments 150] [--train-batch 128]
       [--repeats 10] [--train-steps 3 (0 skips training)] [--scene-encoder transformer_conv|dense_attention] [--threads N]
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import torch
from torch_geometric.data import Batch

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from descent_pyg.core.config import LossConfig, ModelConfig  # noqa: E402
from descent_pyg.core.keys import AGENT  # noqa: E402
from descent_pyg.losses import compute_losses  # noqa: E402
from descent_pyg.model import Descent  # noqa: E402
from descent_pyg.model.benchmark import time_calls  # noqa: E402
from scene_fixtures import random_scene  # noqa: E402


def _batch(n: int, agents: int, segments: int, seed: int) -> Batch:
    return Batch.from_data_list([random_scene(agents, segments, seed=seed + i) for i in range(n)])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--agents", type=int, default=10)
    p.add_argument("--segments", type=int, default=150)
    p.add_argument("--train-batch", type=int, default=128)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--train-steps", type=int, default=3)
    p.add_argument("--scene-encoder", default="transformer_conv")
    p.add_argument("--threads", type=int, default=None)
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = dataclasses.replace(ModelConfig(), scene_encoder=args.scene_encoder)
    model = Descent(cfg, hist_dim=6, fut_len=50, num_points=20)
    result = {"parameters": model.num_parameters(), "scene_encoder": cfg.scene_encoder, "threads": torch.get_num_threads()}

    model.eval()
    batch = _batch(args.batch, args.agents, args.segments, seed=0)
    with torch.inference_mode():
        result["forward"] = {"batch": args.batch, **time_calls(lambda: model(batch), repeats=args.repeats)}

    if args.train_steps > 0:
        result["train_step"] = _train_throughput(model, args)
    print(json.dumps(result, indent=1))


def _train_throughput(model: Descent, args: argparse.Namespace) -> dict:
    model.train()
    train = _batch(args.train_batch, args.agents, args.segments, seed=1000)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    loss_cfg = LossConfig()

    def step() -> None:
        out = model(train)
        idx = out["focal_index"]
        losses = compute_losses(out, train[AGENT].fut[idx], train[AGENT].fut_mask[idx], loss_cfg)
        opt.zero_grad(set_to_none=True)
        losses["total"].backward()
        opt.step()

    stats = time_calls(step, repeats=args.train_steps, warmup=1)
    return {"batch": args.train_batch, **stats, "samples_per_s": args.train_batch / (stats["median_ms"] / 1e3)}


if __name__ == "__main__":
    main()
